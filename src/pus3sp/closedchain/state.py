"""The kinematic state of a closed chain at one (q, v), computed once and held explicitly.

Pinocchio's algorithms write their results into a ``pin.Data``. Here that data is never implicit:
a :class:`Workspace` owns one ``pin.Data`` (and the constraint datas), and :func:`chain_state`
runs the passes a closed-chain computation needs at a configuration q (and a velocity v) exactly
once, copying out what later steps read:

* pass 1, ``computeJointJacobians(q)``: joint placements and Jacobians; from them the cut points
  p1, p2 of every loop, the loop-closure Jacobian J = d(p1 - p2)/dq and any requested frame
  Jacobian;
* pass 2 (when v is given), ``forwardKinematics(q, v, 0)``: the drift gamma = a1 - a2 of the cut
  points at zero joint acceleration (so that the closure at acceleration level reads
  J a + gamma = 0) and the drift of any requested frame.

A state stays bound to its workspace: :meth:`ChainState.data` refuses once the workspace has
computed another state, so nothing can read what ``data`` happens to hold from an earlier sample.
All arrays are in {world} axes, SI units.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.model import ClosedChain
from pus3sp.errors import Pus3spError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Workspace:
    """One ``pin.Data`` and the constraint datas of a chain (not thread-safe: one per thread/process).

    ``stamp`` counts the states computed into it; a :class:`ChainState` remembers its stamp.
    """

    def __init__(self, chain: ClosedChain) -> None:
        self.chain = chain
        self.data = chain.model.createData()
        self.cdatas = chain.create_constraint_datas()
        self.stamp = 0

    @classmethod
    def for_chain(cls, chain: ClosedChain) -> Workspace:
        return cls(chain)


@dataclass(frozen=True)
class ChainState:
    """Kinematics of a closed chain at (q, v), as arrays (see the module docstring).

    Attributes:
        q: configuration, shape (nq,); v: velocity, shape (nv,), or None (position level only).
        p1, p2: cut points of side 1 and side 2 of every loop, shape (n_loops, 3) [m].
        J: loop-closure Jacobian d(p1 - p2)/dq, shape (nc, nv).
        gamma: drift a1 - a2 at a = 0, shape (nc,) [m/s^2], or None without v.
        frame_jacobians: frame id -> 6 x nv Jacobian of the frame, LOCAL_WORLD_ALIGNED (linear rows
            first).
        frame_drifts: frame id -> classical acceleration [linear; angular] of the frame at a = 0,
            LOCAL_WORLD_ALIGNED, shape (6,) (only with v).
    """

    chain: ClosedChain
    q: np.ndarray
    v: np.ndarray | None
    p1: np.ndarray
    p2: np.ndarray
    J: np.ndarray
    gamma: np.ndarray | None
    frame_jacobians: Mapping[int, np.ndarray]
    frame_drifts: Mapping[int, np.ndarray]
    workspace: Workspace = field(repr=False, compare=False)
    stamp: int = field(repr=False, compare=False)

    @property
    def loop_residual(self) -> np.ndarray:
        """phi(q) = p1 - p2 of every loop, stacked, shape (nc,) [m]."""
        return (self.p1 - self.p2).reshape(-1)

    def data(self) -> pin.Data:
        """The workspace's ``pin.Data``, which holds this state's joint placements.

        Raises:
            Pus3spError: the workspace has computed another state since (this one is stale).
        """
        if self.workspace.stamp != self.stamp:
            raise Pus3spError("stale ChainState: its workspace has computed another state since")
        return self.workspace.data

    def with_velocity(self, v: np.ndarray, frames: Iterable[int] = ()) -> ChainState:
        """The same configuration with velocity v: one ``forwardKinematics(q, v, 0)`` pass.

        Frame Jacobians of this state are kept; ``frames`` adds frames whose drift is wanted
        (those of this state's Jacobians are always included).
        """
        return chain_state(
            self.chain, self.workspace, self.q, v, frames=(*self.frame_jacobians, *frames), _position=self
        )


def cut_points(chain: ClosedChain, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
    """World positions of both sides of every cut, each shape (n_loops, 3) [m], read from the joint
    placements of ``data``: call it right after the pass that computed them."""
    p1 = np.array([(data.oMi[c.joint1_id] * c.joint1_placement).translation for c in chain.constraints])
    p2 = np.array([(data.oMi[c.joint2_id] * c.joint2_placement).translation for c in chain.constraints])
    return p1, p2


def chain_state(
    chain: ClosedChain,
    ws: Workspace,
    q: np.ndarray,
    v: np.ndarray | None = None,
    frames: Iterable[int] = (),
    *,
    _position: ChainState | None = None,
) -> ChainState:
    """Compute the state of ``chain`` at (q, v) into ``ws`` (see the module docstring).

    Args:
        q: configuration, shape (nq,); v: velocity, shape (nv,), or None.
        frames: ids of frames whose Jacobian (and, with v, drift) the caller needs.
    """
    model, data = chain.model, ws.data
    cms = chain.constraint_list()
    frames = tuple(dict.fromkeys(int(f) for f in frames))
    q = np.asarray(q, dtype=float)
    ws.stamp += 1
    if _position is None:
        pin.computeJointJacobians(model, data, q)
        p1, p2 = cut_points(chain, data)
        for cm, cd in zip(cms, ws.cdatas):
            cm.calc(model, data, cd)  # required: getConstraintsJacobian does not call calc
        J = pin.getConstraintsJacobian(model, data, cms, ws.cdatas).copy()
        fj = {f: pin.getFrameJacobian(model, data, f, LWA).copy() for f in frames}
    else:
        p1, p2, J = _position.p1, _position.p2, _position.J
        fj = {f: _position.frame_jacobians[f] for f in frames if f in _position.frame_jacobians}
        if len(fj) < len(frames):  # a frame asked for only now: one more position pass
            pin.computeJointJacobians(model, data, q)
            fj.update({f: pin.getFrameJacobian(model, data, f, LWA).copy() for f in frames if f not in fj})
    gamma = None
    drifts: dict[int, np.ndarray] = {}
    if v is not None:
        v = np.asarray(v, dtype=float)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        gamma = np.empty(chain.nc)
        for k, c in enumerate(chain.constraints):
            a1 = pin.getFrameClassicalAcceleration(model, data, c.joint1_id, c.joint1_placement, LWA).linear
            a2 = pin.getFrameClassicalAcceleration(model, data, c.joint2_id, c.joint2_placement, LWA).linear
            gamma[3 * k : 3 * k + 3] = a1 - a2
        for f in frames:
            fr = model.frames[f]
            drifts[f] = pin.getFrameClassicalAcceleration(model, data, fr.parentJoint, fr.placement, LWA).vector.copy()
    return ChainState(chain, q, v, p1, p2, J, gamma, fj, drifts, ws, ws.stamp)
