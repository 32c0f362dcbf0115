"""Known external loads on a closed chain's links, as Pinocchio's per-joint external forces.

An :class:`ExternalWrench` acts on the body that carries a named frame: a force [N] and a moment [N m]
about the frame's origin, both in {world} axes. RNEA takes external forces per joint in the joint's
local frame, about the joint's origin: for a frame placed at t_f in its parent joint j (world rotation
R_j), f_j = R_j^T f and n_j = t_f x f_j + R_j^T m, independent of the joint's world position.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.errors import ModelError


@dataclass(frozen=True)
class ExternalWrench:
    """A wrench applied to the body carrying a frame: force [N] and moment [N m] about the frame's
    origin, both in {world} axes."""

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class FrameLoad:
    """An external wrench resolved onto its frame's parent joint: the joint id, the frame's origin in the
    joint's frame t (3,) [m], and the wrench's force and moment (3,) in {world} axes."""

    joint: int
    t: np.ndarray
    force: np.ndarray
    moment: np.ndarray


def frame_loads(chain: ClosedChain, wrenches: Mapping[str, ExternalWrench] | None) -> tuple[FrameLoad, ...]:
    """The wrenches on named frames, each resolved onto its parent joint.

    Raises:
        ModelError: a frame that the model does not have, or a force or moment that is not three finite numbers.
    """
    model = chain.model
    out = []
    for name, w in (wrenches or {}).items():
        if not model.existFrame(name):
            raise ModelError(f"external wrench on unknown frame {name!r}")
        force, moment = np.asarray(w.force, dtype=float), np.asarray(w.moment, dtype=float)
        if (
            force.shape != (3,)
            or moment.shape != (3,)
            or not (np.all(np.isfinite(force)) and np.all(np.isfinite(moment)))
        ):
            raise ModelError(f"external wrench on frame {name!r}: force and moment must be three finite numbers each")
        frame = model.frames[model.getFrameId(name)]
        out.append(FrameLoad(int(frame.parentJoint), np.array(frame.placement.translation), force, moment))
    return tuple(out)


def joint_external_forces(
    njoints: int, loads: tuple[FrameLoad, ...], rotations: Mapping[int, np.ndarray]
) -> np.ndarray:
    """Per sample and joint, the external wrench [force; moment] in the joint's local frame about its origin,
    (N, njoints, 6), from the loads and the world rotations (N, 3, 3) of their joints."""
    N = next(iter(rotations.values())).shape[0] if rotations else 1
    F = np.zeros((N, njoints, 6))
    for load in loads:
        Rt = np.swapaxes(rotations[load.joint], 1, 2)
        f_local = Rt @ load.force
        F[:, load.joint, :3] += f_local
        F[:, load.joint, 3:] += np.cross(load.t, f_local) + Rt @ load.moment
    return F


def pinocchio_forces(F: np.ndarray) -> list[pin.StdVec_Force]:
    """Pinocchio's external-force vectors, one per sample, from F (N, njoints, 6) [force; moment]."""
    out = []
    for Fn in F:
        fext = pin.StdVec_Force()
        for row in Fn:
            fext.append(pin.Force(row[:3], row[3:]))
        out.append(fext)
    return out
