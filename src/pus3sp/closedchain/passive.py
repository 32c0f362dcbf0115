"""Passive elements of a model file acting on the chain: springs, dampers and Coulomb friction.

Each element is the file's (``ClosedChain.passive``: an SDF's ``<axis><dynamics>``; for a URDF, the
``<dynamics damping friction>`` Pinocchio holds in ``model.damping`` and ``model.friction``). Their
generalized force, in v's space, enters the balance as a known force (``tau_known``):

* a one-dof tree joint: tau = -k (x - x_ref) - c v - f sign(v) [N m or N], with x the joint value, v its
  rate; at v = 0 exactly the friction force is taken as 0 (static friction is then anything in [-f, f]:
  no motion determines it);
* a cut joint (an SDF ``ball`` closing a loop, or a ``revolute`` one: on the closure omega1 - omega2 is along
  its axis): its damping acts on the relative angular velocity of the two bodies, -c (omega1 - omega2) on
  link1's body and the opposite on link2's: the generalized force -c (J_w1 - J_w2)^T (omega1 - omega2), J_wk
  the angular Jacobian of side k's body ({world} axes). A prismatic cut's elements are not applied (its
  damper acts on the slide, which this rule does not see).

Elements of multi-dof tree joints, and a cut's spring or friction, are not applied: :func:`passive_elements`
lists them as such, and the command reports them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pus3sp.closedchain.chain import ClosedChain, JointDynamics
from pus3sp.closedchain.states import ChainStates
from pus3sp.closedchain.workspace import chain_layout, position_pass


@dataclass(frozen=True)
class PassiveElements:
    """What of a chain's passive elements acts.

    Attributes:
        tree: (v index, damping, friction, stiffness, reference) of each one-dof tree joint's element.
        cuts: (loop index, damping) of each cut's damper.
        applied: the names of the joints (and cuts) whose elements act.
        not_applied: the names whose elements do not (multi-dof joints; a cut's spring or friction).
    """

    tree: tuple[tuple[int, float, float, float, float], ...]
    cuts: tuple[tuple[int, float], ...]
    applied: tuple[str, ...]
    not_applied: tuple[str, ...]


def passive_elements(chain: ClosedChain) -> PassiveElements:
    """The chain's passive elements (module docstring), from the file's record or Pinocchio's damping and friction."""
    model = chain.model
    declared = list(chain.passive)
    if not declared:  # a URDF: what Pinocchio read of <dynamics>
        for j in range(1, model.njoints):
            iv = int(model.idx_vs[j])
            if model.nvs[j] == 1 and (model.damping[iv] or model.friction[iv]):
                declared.append(
                    JointDynamics(str(model.names[j]), float(model.damping[iv]), float(model.friction[iv]), 0.0, 0.0)
                )
    loops = [lj.name for lj in chain.loops]
    tree, cuts, applied, not_applied = [], [], [], []
    for d in declared:
        if not (d.damping or d.friction or d.spring_stiffness):
            continue
        if d.joint in loops:
            if chain.loops[loops.index(d.joint)].type == "prismatic":  # a slider's damper acts on its slide
                not_applied.append(d.joint)
                continue
            if d.damping:
                cuts.append((loops.index(d.joint), float(d.damping)))
                applied.append(d.joint)
            if d.friction or d.spring_stiffness:
                not_applied.append(d.joint)
            continue
        if not model.existJointName(d.joint) or model.nvs[model.getJointId(d.joint)] != 1:
            not_applied.append(d.joint)
            continue
        iv = int(model.idx_vs[model.getJointId(d.joint)])
        tree.append((iv, float(d.damping), float(d.friction), float(d.spring_stiffness), float(d.spring_reference)))
        applied.append(d.joint)
    return PassiveElements(tuple(tree), tuple(cuts), tuple(applied), tuple(not_applied))


def passive_forces(chain: ClosedChain, states: ChainStates, elements: PassiveElements | None = None) -> np.ndarray:
    """The passive elements' generalized forces (N, nv) at the states [N m or N] (module docstring)."""
    elements = passive_elements(chain) if elements is None else elements
    N, nv = states.v.shape
    tau = np.zeros((N, nv))
    for iv, c, f, k, ref in elements.tree:
        x, v = states.x[:, iv], states.v[:, iv]
        tau[:, iv] += -k * (x - ref) - c * v - f * np.sign(v)
    if elements.cuts:
        L = chain_layout(chain)
        Jw = position_pass(chain, L, states.q)[0]
        for k, c in elements.cuts:
            rel = Jw[:, 3:] * (L.side_mask[2 * k] - L.side_mask[2 * k + 1])  # (N, 3, nv): J_w1 - J_w2
            omega = np.einsum("nij,nj->ni", rel, states.v)
            tau += -c * np.einsum("nij,ni->nj", rel, omega)
    return tau


def passive_known_forces(
    chain: ClosedChain, elements: PassiveElements | None
) -> Callable[[ChainStates], np.ndarray] | None:
    """The passive elements as the engine's known generalized forces (``tau_known``: states -> (N, nv) [N m or
    N]), or None where there are none (``elements`` None: left out, as ``--no-passive`` asks)."""
    if elements is None or not (elements.tree or elements.cuts):
        return None
    return lambda states: passive_forces(chain, states, elements)
