"""A chain's base: fixed to the world (as read), or a free body (Pinocchio's free-flyer at the root link).

:func:`with_free_base` rebuilds a chain's model with a free-flyer joint ``root`` carrying the root link (the
body the file fixes to the world, with its inertia: Pinocchio keeps it on the universe for a fixed base), so the
base's motion enters the dynamics and its generalized force is the wrench the world must apply to the root
link: ``root_fx .. root_mz`` [N, N m], in the root link's frame about its origin (Pinocchio's free-flyer
generalized force is that spatial force). The joint sits at the root link's frame, so the file's pose is the
free-flyer configuration :func:`file_pose` returns (the root link's world placement), not Pinocchio's neutral.
A link named ``world`` (a URDF's world link) stays fixed to the world: a cut to it (a foot held on the ground)
is a closure of the free chain.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import ClosedChain, rigid_constraint
from pus3sp.closedchain.lie import rotation_vector_of
from pus3sp.errors import ModelError

#: The free-flyer joint's name, and its coordinates' suffixes: the origin [m] then the rotation vector [rad].
ROOT = "root"
ROOT_COORDINATES = ("x", "y", "z", "rx", "ry", "rz")


def root_frame(model: pin.Model) -> int:
    """The frame of the root link: the first body frame on the universe other than a ``world`` link."""
    for f, frame in enumerate(model.frames):
        if (
            frame.type == pin.FrameType.BODY
            and int(frame.parentJoint) == 0
            and str(frame.name) not in ("world", "universe")
        ):
            return f
    raise ModelError("the chain has no root link fixed to the world: nothing to set free")


@dataclass(frozen=True)
class FreeBase:
    """A chain whose root link is free, and where its file puts that link.

    Attributes:
        chain: the chain with the free-flyer joint ``root``.
        pose: the root's coordinates (6,) at the file's pose: origin [m] and rotation vector [rad] in {world}.
        coordinates: the names of the root's six coordinates (``root_x`` .. ``root_rz``), as motions and
            ``unknown=`` name them.
    """

    chain: ClosedChain
    pose: np.ndarray
    coordinates: tuple[str, ...]


def with_free_base(chain: ClosedChain) -> FreeBase:
    """The same chain with its root link on a free-flyer joint named ``root`` (module docstring).

    Raises:
        ModelError: the chain has a free base already, or no root link.
    """
    src = chain.model
    if src.existJointName(ROOT):
        raise ModelError(f"the chain has a joint named {ROOT!r} already")
    M0 = src.frames[root_frame(src)].placement
    inv = M0.inverse()
    model = pin.Model()
    model.name = src.name
    model.gravity = src.gravity
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), ROOT)
    model.appendBodyToJoint(root, src.inertias[0].se3Action(inv), pin.SE3.Identity())
    ids = {0: root}
    for j in range(1, src.njoints):
        placement = inv * src.jointPlacements[j] if src.parents[j] == 0 else src.jointPlacements[j]
        ids[j] = model.addJoint(
            ids[src.parents[j]],
            src.joints[j],
            placement,
            str(src.names[j]),
            src.effortLimit[src.idx_vs[j] : src.idx_vs[j] + src.nvs[j]],
            src.velocityLimit[src.idx_vs[j] : src.idx_vs[j] + src.nvs[j]],
            src.lowerPositionLimit[src.idx_qs[j] : src.idx_qs[j] + src.nqs[j]],
            src.upperPositionLimit[src.idx_qs[j] : src.idx_qs[j] + src.nqs[j]],
        )
        model.appendBodyToJoint(ids[j], src.inertias[j], pin.SE3.Identity())
    for frame in src.frames:
        if frame.type != pin.FrameType.BODY:
            continue
        j = int(frame.parentJoint)
        if j == 0 and str(frame.name) == "world":  # the world link stays the world's (a cut to it: a contact)
            model.addBodyFrame("world", 0, frame.placement, 0)
            continue
        placement = inv * frame.placement if j == 0 else frame.placement
        model.addBodyFrame(str(frame.name), ids[j], placement, 0)
    visual = pin.GeometryModel()
    for g in chain.visual_model.geometryObjects:
        g = g.copy()
        if g.parentJoint == 0:
            g.placement = inv * g.placement
        g.parentJoint = ids[int(g.parentJoint)]
        visual.addGeometryObject(g)
    constraints = tuple(rigid_constraint(model, lj, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED) for lj in chain.loops)
    free = ClosedChain(
        model, visual, chain.loops, constraints, chain.actuated, chain.urdf_text, chain.passive, chain.missing_meshes
    )
    quat = np.asarray(pin.Quaternion(M0.rotation).coeffs())  # [x, y, z, w]
    pose = np.concatenate([M0.translation, rotation_vector_of(quat[None])[0]])
    return FreeBase(free, pose, tuple(f"{ROOT}_{c}" for c in ROOT_COORDINATES))
