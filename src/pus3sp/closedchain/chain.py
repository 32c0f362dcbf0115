"""A closed-chain multibody model: a Pinocchio tree plus its loop-closure constraints.

Generic and format-free: nothing here knows about the 3PUS-S(P) or about a file format. The readers
of :mod:`pus3sp.closedchain.formats` (URDF, MJCF) build a :class:`ClosedChain` from a file.

A loop closure is a cut joint (:class:`LoopJoint`) between two links, each side a :class:`CutSide`
(the link and the cut frame's placement in it). Each spherical cut becomes one
``pin.RigidConstraintModel(CONTACT_3D, ..., LOCAL_WORLD_ALIGNED)`` between the cut point on ``link1``
(constraint side 1) and on ``link2`` (side 2), each ``fixed`` cut (a weld) one ``CONTACT_6D``. With
LOCAL_WORLD_ALIGNED the constraint rows are along the axes of {world}: J = d(p1 - p2)/dq exactly,
and the multiplier lambda [N] is the force that body 2 exerts on body 1 at the cut, in {world} axes
(body 1 receives +lambda, body 2 receives -lambda).

:func:`constraint_models` builds the same loops for either of Pinocchio 4's constraint APIs: the
legacy ``RigidConstraintModel`` or the anchor constraints (``PointAnchorConstraintModel``,
``FrameAnchorConstraintModel``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.errors import InputError, URDFError

CLOSURE_TOLERANCE_M = 1e-9
SUPPORTED_LOOP_TYPES = ("spherical", "fixed", "revolute", "prismatic")
#: Constraint rows of each supported cut type: a point (3), a weld (6), a hinge (5: the point and the two
#: rotations across its axis), a slider (5: the two translations across its axis and the rotation).
LOOP_ROWS = {"spherical": 3, "fixed": 6, "revolute": 5, "prismatic": 5}
#: The cut types whose rows are along an axis (``LoopJoint.axis``).
AXIAL_LOOP_TYPES = ("revolute", "prismatic")


@dataclass(frozen=True)
class CutSide:
    """One side of a cut joint: a link and the cut point's placement in it."""

    link: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]


@dataclass(frozen=True)
class LoopJoint:
    """A cut joint closing a loop of the tree: ``link1`` and ``link2`` must meet at the cut point."""

    name: str
    type: str
    side1: CutSide
    side2: CutSide
    #: a ``revolute`` or ``prismatic`` cut's axis (unit) in link1's cut frame, else None
    axis: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class JointDynamics:
    """The passive elements a model file declares on one joint (SDF ``<axis><dynamics>``).

    :mod:`pus3sp.closedchain.passive` turns them into generalized forces (``pus3sp closed-chain`` applies
    them unless ``--no-passive``; from Python, pass ``passive_forces`` as ``tau_known``). The damping and
    friction of a tree joint are also on the Pinocchio model (``model.damping``, ``model.friction``); the
    MJCF writer carries them to MuJoCo's joints.

    Attributes:
        joint: the joint's name (a tree joint, or a cut: a loop's name).
        damping: viscous damping [N m s/rad or N s/m].
        friction: static (Coulomb) friction [N m or N].
        spring_stiffness: spring stiffness [N m/rad or N/m].
        spring_reference: the joint value at which the spring exerts no force [rad or m].
    """

    joint: str
    damping: float = 0.0
    friction: float = 0.0
    spring_stiffness: float = 0.0
    spring_reference: float = 0.0


@dataclass(frozen=True)
class ClosedChain:
    """A Pinocchio model with its loop closures. Treat the Pinocchio objects as read-only.

    Attributes:
        model: the spanning-tree model (fixed base).
        visual_model: visual geometry of the URDF (may be empty).
        loops: the declared cut joints, in URDF order.
        constraints: one CONTACT_3D RigidConstraintModel per loop, same order.
        actuated: names of the actuated joints (from ``<transmission>``), in URDF order.
        urdf_text: the URDF this was built from.
        passive: the joints' passive elements the file declares (:class:`JointDynamics`; recorded, not
            applied), in file order; empty for a format that has none (URDF).
        missing_meshes: the meshes the file names that were not found (their visuals are left out), as
            written in the file.
    """

    model: pin.Model
    visual_model: pin.GeometryModel
    loops: tuple[LoopJoint, ...]
    constraints: tuple[pin.RigidConstraintModel, ...]
    actuated: tuple[str, ...]
    urdf_text: str
    passive: tuple[JointDynamics, ...] = ()
    missing_meshes: tuple[str, ...] = ()

    @property
    def nc(self) -> int:
        """Number of constraint rows (3 per spherical cut, 6 per weld, 5 per revolute or prismatic cut)."""
        return sum(LOOP_ROWS[lj.type] for lj in self.loops)

    def joint_id(self, name: str) -> int:
        """Pinocchio joint id of a joint, with a clear error for an unknown name."""
        if not self.model.existJointName(name):
            names = [str(n) for n in self.model.names[1:]]
            raise URDFError(f"no joint named {name!r}; joints are {names}")
        return int(self.model.getJointId(name))

    def v_index(self, name: str) -> int:
        """Index in v of a one-dof joint, or of one coordinate of a ball or a free body named
        ``<joint>_rx``, ``_ry``, ``_rz`` (its rotation vector) or ``<joint>_x``, ``_y``, ``_z`` (a free body's
        origin), as the tables name them."""
        joint, _, suffix = name.rpartition("_")
        if not self.model.existJointName(name) and joint and self.model.existJointName(joint):
            jid = int(self.model.getJointId(joint))
            suffixes = {3: ("rx", "ry", "rz"), 6: ("x", "y", "z", "rx", "ry", "rz")}.get(int(self.model.nvs[jid]), ())
            if suffix in suffixes:
                return int(self.model.idx_vs[jid]) + suffixes.index(suffix)
        jid = self.joint_id(name)
        if self.model.nvs[jid] != 1:
            raise URDFError(
                f"joint {name!r} has {self.model.nvs[jid]} dofs, expected 1 (name one coordinate: {name}_rx, ...)"
            )
        return int(self.model.idx_vs[jid])

    def v_indices(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        """Indices in v of several one-dof joints, shape (len(names),)."""
        return np.array([self.v_index(n) for n in names], dtype=int)

    def constraint_list(self) -> list[pin.RigidConstraintModel]:
        """The constraints as the list Pinocchio's algorithms accept.

        Raises:
            InputError: a revolute or prismatic cut (Pinocchio has no such constraint: :func:`constraint_models`).
        """
        axial = [lj.name for lj in self.loops if lj.type in AXIAL_LOOP_TYPES]
        if axial:
            raise InputError(
                f"the cuts {axial} are revolute or prismatic: Pinocchio's constraint algorithms hold points and "
                "welds only"
            )
        return list(self.constraints)

    def create_constraint_datas(self) -> list[pin.RigidConstraintData]:
        return [c.createData() for c in self.constraints]


def cut_placement(model: pin.Model, side: CutSide, loop_name: str) -> tuple[int, pin.SE3]:
    """Where one side of a cut is on the tree: (its parent joint id, the cut frame's placement in that joint's frame).

    The cut frame is ``side.xyz``/``side.rpy`` (metres; fixed-axis roll-pitch-yaw) in the BODY frame of
    ``side.link``.

    Raises:
        URDFError: ``side.link`` has no BODY frame in ``model`` (the message names the loop ``loop_name``).
    """
    if not model.existFrame(side.link, pin.BODY):
        raise URDFError(f"<loop_joint name={loop_name!r}>: link {side.link!r} has no frame in the model")
    frame = model.frames[model.getFrameId(side.link, pin.BODY)]
    offset = pin.SE3(pin.rpy.rpyToMatrix(*side.rpy), np.array(side.xyz))
    return int(frame.parentJoint), frame.placement * offset


def rigid_constraint(model: pin.Model, lj: LoopJoint, frame: pin.ReferenceFrame) -> pin.RigidConstraintModel:
    """The legacy ``pin.RigidConstraintModel`` of one loop, named after it.

    CONTACT_6D for a ``fixed`` cut (a weld), CONTACT_3D otherwise; side 1 is ``lj.side1``, side 2
    ``lj.side2``; ``frame`` is the rows' reference frame (the chain's own is LOCAL_WORLD_ALIGNED). Pinocchio
    has no revolute or prismatic constraint: for those cuts the model only carries the two cut frames (its
    CONTACT_3D rows are not the cut's); the engine's rows are :mod:`pus3sp.closedchain.cuts`'.

    Raises:
        URDFError: a side's link has no BODY frame in ``model`` (see :func:`cut_placement`).
    """
    j1, m1 = cut_placement(model, lj.side1, lj.name)
    j2, m2 = cut_placement(model, lj.side2, lj.name)
    kind = pin.ContactType.CONTACT_6D if lj.type == "fixed" else pin.ContactType.CONTACT_3D
    cm = pin.RigidConstraintModel(kind, model, j1, m1, j2, m2, frame)
    cm.name = lj.name
    return cm


def constraint_models(chain: ClosedChain, api: str = "legacy", frame: str = "local_world_aligned") -> list:
    """The chain's loops as constraints of one of Pinocchio 4's two APIs, in loop order.

    Args:
        api: ``"legacy"``: ``pin.RigidConstraintModel`` (CONTACT_3D / CONTACT_6D; what
            ``pin.constraintDynamics`` takes); ``"anchor"``: ``pin.PointAnchorConstraintModel`` /
            ``pin.FrameAnchorConstraintModel`` (the new API of the Delassus/ADMM solvers).
        frame: for ``"legacy"``, the rows' frame: ``"local_world_aligned"`` (world axes, J = d(p1 - p2)/dq;
            the chain's own) or ``"local"`` (axes of link1's cut frame). The anchor constraints are
            always in link1's cut frame, with the opposite sign: J_anchor = -J_legacy(local) on the
            closure and their multipliers are the opposite of the legacy ones.

    Raises:
        ValueError: an unknown ``api`` or ``frame``, or a revolute or prismatic cut (Pinocchio has none).
    """
    model = chain.model
    axial = [lj.name for lj in chain.loops if lj.type in AXIAL_LOOP_TYPES]
    if axial:
        raise InputError(
            f"the cuts {axial} are revolute or prismatic: Pinocchio's constraints are points (CONTACT_3D) and "
            "welds (CONTACT_6D) only; the engine's own rows (pus3sp.closedchain.cuts) hold them"
        )
    if api == "legacy":
        frames = {"local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED, "local": pin.ReferenceFrame.LOCAL}
        if frame not in frames:
            raise InputError(f"frame={frame!r}: expected one of {sorted(frames)}")
        return [rigid_constraint(model, lj, frames[frame]) for lj in chain.loops]
    if api != "anchor":
        raise InputError(f"api={api!r}: expected 'legacy' or 'anchor'")
    out = []
    for lj in chain.loops:
        j1, m1 = cut_placement(model, lj.side1, lj.name)
        j2, m2 = cut_placement(model, lj.side2, lj.name)
        cls = pin.FrameAnchorConstraintModel if lj.type == "fixed" else pin.PointAnchorConstraintModel
        out.append(cls(model, j1, m1, j2, m2))
    return out


def check_inertias(model: pin.Model) -> None:
    """Check that every body is a physical rigid body.

    Each joint's body must have a finite mass >= 0 [kg] and an inertia about its centre of mass that
    is symmetric positive semi-definite [kg m^2].

    Raises:
        URDFError: a body that is not, named by its joint.
    """
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        name = str(model.names[j])
        m = float(inertia.mass)
        inertia_c = np.asarray(inertia.inertia)
        if not (np.isfinite(m) and m >= 0.0) or not np.all(np.isfinite(inertia_c)):
            raise URDFError(f"the body moved by joint {name!r} has mass {m!r} kg: a mass must be finite and >= 0")
        eig = np.linalg.eigvalsh(0.5 * (inertia_c + inertia_c.T))
        if eig.min() < -1e-12 * max(1.0, abs(eig).max()):
            raise URDFError(
                f"the body moved by joint {name!r} has an inertia with a negative principal moment "
                f"({eig.tolist()} kg m^2): no rigid body has it"
            )


def check_branch_ends(
    model: pin.Model, constraints: Sequence[pin.RigidConstraintModel], actuated: Sequence[str]
) -> None:
    """Check that every link ending a branch of the tree carries mass, or is held by a loop or an actuator.

    A body that ends a branch (its joint has no child joint), has neither mass nor inertia, is on no
    side of a cut and is not actuated is moved by nothing and moves nothing: its joint's motion is not
    determined by the balance (the paper's massless rods end at a cut, and are fine).

    Raises:
        URDFError: such a body, named by its link (its first body frame) and its joint.
    """
    has_child = {int(model.parents[j]) for j in range(1, model.njoints)}
    cut = {int(c.joint1_id) for c in constraints} | {int(c.joint2_id) for c in constraints}
    for j in range(1, model.njoints):
        name = str(model.names[j])
        if j in has_child or j in cut or name in actuated:
            continue
        Y = model.inertias[j]
        if float(Y.mass) > 0.0 or np.any(np.asarray(Y.inertia) != 0.0):
            continue
        links = [str(f.name) for f in model.frames if f.type == pin.FrameType.BODY and int(f.parentJoint) == j]
        link = links[0] if links else name
        raise URDFError(
            f"link {link!r} ends a branch (moved by joint {name!r}) and carries no mass, no loop closes on it and "
            "no actuator drives it: nothing determines its motion. Give it a mass, close a loop on it, actuate "
            "the joint, or make the joint fixed"
        )
