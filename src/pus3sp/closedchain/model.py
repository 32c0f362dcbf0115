"""A closed-chain multibody model: a Pinocchio tree plus its loop-closure constraints.

Generic: nothing here knows about the 3PUS-S(P). The loops and actuators are discovered from the
URDF itself (``<loop_joint>``, ``<transmission>``, see :mod:`pus3sp.closedchain.loops`).

Each spherical cut becomes one ``pin.RigidConstraintModel(CONTACT_3D, ..., LOCAL_WORLD_ALIGNED)``
between the cut point on ``link1`` (constraint side 1) and on ``link2`` (side 2), each ``fixed`` cut
(a weld) one ``CONTACT_6D``. With LOCAL_WORLD_ALIGNED the constraint rows are along the axes of
{world}: J = d(p1 - p2)/dq exactly, and the multiplier lambda [N] is the force that body 2 exerts on
body 1 at the cut, in {world} axes (body 1 receives +lambda, body 2 receives -lambda).

:func:`constraint_models` builds the same loops for either of Pinocchio 4's constraint APIs: the
legacy ``RigidConstraintModel`` or the anchor constraints (``PointAnchorConstraintModel``,
``FrameAnchorConstraintModel``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.loops import LoopJoint, read_actuated_joints, read_loop_joints
from pus3sp.errors import InputError, URDFError

CLOSURE_TOLERANCE_M = 1e-9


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
    """

    model: pin.Model
    visual_model: pin.GeometryModel
    loops: tuple[LoopJoint, ...]
    constraints: tuple[pin.RigidConstraintModel, ...]
    actuated: tuple[str, ...]
    urdf_text: str

    @property
    def nc(self) -> int:
        """Number of constraint rows (3 per spherical cut, 6 per weld)."""
        return sum(int(c.residualSize()) for c in self.constraints)

    def joint_id(self, name: str) -> int:
        """Pinocchio joint id of a joint, with a clear error for an unknown name."""
        if not self.model.existJointName(name):
            names = [str(n) for n in self.model.names[1:]]
            raise URDFError(f"no joint named {name!r}; joints are {names}")
        return int(self.model.getJointId(name))

    def v_index(self, name: str) -> int:
        """Index in v of a one-dof joint."""
        jid = self.joint_id(name)
        if self.model.nvs[jid] != 1:
            raise URDFError(f"joint {name!r} has {self.model.nvs[jid]} dofs, expected 1")
        return int(self.model.idx_vs[jid])

    def v_indices(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        """Indices in v of several one-dof joints, shape (len(names),)."""
        return np.array([self.v_index(n) for n in names], dtype=int)

    def constraint_list(self) -> list[pin.RigidConstraintModel]:
        """The constraints as the list Pinocchio's algorithms accept."""
        return list(self.constraints)

    def create_constraint_datas(self) -> list[pin.RigidConstraintData]:
        return [c.createData() for c in self.constraints]


def _cut_placement(model: pin.Model, side, loop_name: str) -> tuple[int, pin.SE3]:
    if not model.existFrame(side.link, pin.BODY):
        raise URDFError(f"<loop_joint name={loop_name!r}>: link {side.link!r} has no frame in the model")
    frame = model.frames[model.getFrameId(side.link, pin.BODY)]
    offset = pin.SE3(pin.rpy.rpyToMatrix(*side.rpy), np.array(side.xyz))
    return int(frame.parentJoint), frame.placement * offset


def load_closed_chain(
    urdf: str | Path, *, reference_q: np.ndarray | None = None, tolerance: float = CLOSURE_TOLERANCE_M
) -> ClosedChain:
    """Load a URDF (a path, or the URDF text itself) with its loop closures.

    An MJCF document (root element ``<mujoco>``, a path or the text) is read by
    :func:`pus3sp.closedchain.mjcf.load_closed_chain_mjcf` instead (connect/weld equalities as loops).

    Args:
        urdf: path to a ``.urdf`` file, or URDF XML text.
        reference_q: configuration at which the cut frames must coincide, shape (nq,);
            default ``pin.neutral(model)`` (the URDF's zero: an assembled pose by convention).
        tolerance: largest accepted gap between the two sides of a cut at ``reference_q`` [m].

    Raises:
        URDFError: malformed URDF, a closure naming a missing link, an unsupported loop type,
            cut frames that do not coincide at the reference configuration, or no closure.
    """
    text = _read_text(urdf)
    source = None if not isinstance(urdf, Path) and "<" in str(urdf) else str(urdf)
    try:
        return _load(urdf, text, reference_q, tolerance)
    except URDFError as exc:
        if source is None or source in str(exc):
            raise
        raise URDFError(f"{source}: {exc}") from None


def _load(urdf: str | Path, text: str, reference_q: np.ndarray | None, tolerance: float) -> ClosedChain:
    # --- MJCF dispatch (issue 13): a <mujoco> document is read by pus3sp.closedchain.mjcf. ---
    from pus3sp.closedchain.mjcf import is_mjcf_text, load_closed_chain_mjcf

    if is_mjcf_text(text):
        return load_closed_chain_mjcf(urdf, reference_q=reference_q, tolerance=tolerance)
    # --- end of the MJCF dispatch ---
    loops = read_loop_joints(text)
    actuated = read_actuated_joints(text)
    try:
        model = pin.buildModelFromXML(text)
    except (ValueError, RuntimeError) as exc:
        raise URDFError(f"Pinocchio cannot build a model from this URDF: {exc}") from None
    data = model.createData()
    if not model.check(data):
        raise URDFError("Pinocchio's model.check failed (joint order is not depth-first)")
    try:
        visual = pin.buildGeomFromUrdfString(model, text, pin.VISUAL)
    except (ValueError, RuntimeError) as exc:
        raise URDFError(f"cannot read the visual geometry: {exc}") from None
    if not loops:
        raise URDFError("the URDF declares no <loop_joint>: it is a plain tree, not a closed chain")
    _check_inertias(model)

    constraints = [_rigid(model, lj, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED) for lj in loops]

    q_ref = pin.neutral(model) if reference_q is None else np.asarray(reference_q, dtype=float)
    if q_ref.shape != (model.nq,):
        raise InputError(f"reference_q has shape {q_ref.shape}, expected ({model.nq},)")
    pin.forwardKinematics(model, data, q_ref)
    for lj, cm in zip(loops, constraints):
        M1 = data.oMi[cm.joint1_id] * cm.joint1_placement
        M2 = data.oMi[cm.joint2_id] * cm.joint2_placement
        gap = M1.translation - M2.translation
        if np.linalg.norm(gap) > tolerance:
            raise URDFError(
                f"<loop_joint name={lj.name!r}>: the cut frames on {lj.side1.link!r} and {lj.side2.link!r} "
                f"are {np.linalg.norm(gap):.3e} m apart at the reference configuration "
                f"(gap {gap.tolist()} m in world axes, tolerance {tolerance:.1e} m)"
            )
        if lj.type == "fixed":
            turn = float(np.linalg.norm(pin.log3(M1.rotation @ M2.rotation.T)))
            if turn > tolerance:
                raise URDFError(
                    f"<loop_joint name={lj.name!r} type='fixed'>: the cut frames on {lj.side1.link!r} and "
                    f"{lj.side2.link!r} are turned {turn:.3e} rad from each other at the reference configuration "
                    f"(a weld needs the frames to coincide; tolerance {tolerance:.1e} rad)"
                )
    for name in actuated:
        jid = model.getJointId(name) if model.existJointName(name) else 0
        if jid == 0:  # a fixed joint: merged away by Pinocchio
            raise URDFError(f"<transmission> names joint {name!r}, which is fixed: an actuated joint must move")
    return ClosedChain(model, visual, loops, tuple(constraints), actuated, text)


def _rigid(model: pin.Model, lj: LoopJoint, frame: pin.ReferenceFrame) -> pin.RigidConstraintModel:
    j1, m1 = _cut_placement(model, lj.side1, lj.name)
    j2, m2 = _cut_placement(model, lj.side2, lj.name)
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
        ValueError: an unknown ``api`` or ``frame``.
    """
    model = chain.model
    if api == "legacy":
        frames = {"local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED, "local": pin.ReferenceFrame.LOCAL}
        if frame not in frames:
            raise InputError(f"frame={frame!r}: expected one of {sorted(frames)}")
        return [_rigid(model, lj, frames[frame]) for lj in chain.loops]
    if api != "anchor":
        raise InputError(f"api={api!r}: expected 'legacy' or 'anchor'")
    out = []
    for lj in chain.loops:
        j1, m1 = _cut_placement(model, lj.side1, lj.name)
        j2, m2 = _cut_placement(model, lj.side2, lj.name)
        cls = pin.FrameAnchorConstraintModel if lj.type == "fixed" else pin.PointAnchorConstraintModel
        out.append(cls(model, j1, m1, j2, m2))
    return out


def _check_inertias(model: pin.Model) -> None:
    """Every body's mass must be finite and >= 0 and its inertia about the centre of mass symmetric positive
    semi-definite (a physical rigid body); names the link otherwise."""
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


def _read_text(urdf: str | Path) -> str:
    if isinstance(urdf, Path) or (isinstance(urdf, str) and "<" not in urdf):
        path = Path(urdf)
        try:
            return path.read_text(encoding="utf-8")
        except OSError as exc:
            raise URDFError(f"cannot read URDF file {str(path)!r}: {exc.strerror}") from None
    return urdf
