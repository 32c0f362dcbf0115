"""MJCF (MuJoCo's XML format) in and out, for any :class:`~pus3sp.closedchain.model.ClosedChain`.

**Out** (:func:`chain_to_mjcf`). The spanning tree becomes a tree of MJCF bodies, one per link (the
links keep their names; a link named ``world``, which MuJoCo reserves, becomes ``world_link``), with
the tree's joints (``hinge``/``slide``/``ball``) at the neutral configuration q = 0, so MuJoCo's
``qpos`` is Pinocchio's ``q`` joint by joint (quaternions reordered to MuJoCo's w, x, y, z). Each
joint's body carries the joint's inertia (the link's and its fixed children's, as Pinocchio merges
them); the fixed children are massless jointless bodies. Each loop closure becomes an equality
between two sites placed on the two cut frames: a 3-D cut (CONTACT_3D, ``<loop_joint
type="spherical">``) a ``<connect site1 site2>``, a 6-D cut (CONTACT_6D, a fixed cut) a ``<weld site1
site2>``; with sites MuJoCo needs no assembled reference pose. Actuated joints get a ``<motor>``
(gear 1: the control is the generalized force, N or N m). Locked joints (``locked``) get a
``<joint>`` equality holding them at the reference value, springs (``springs``) a joint
``stiffness``/``springref``. The reference (assembled) configuration is the keyframe ``reference``.

**Massless bodies.** MuJoCo refuses a moving body with mass or a principal moment of inertia below
1e-15 ("mass and inertia of moving bodies must be larger than mjMINVAL"), even with armature; the
paper's rods are massless. :func:`regularise_inertias` gives every joint's body at least
``min_mass`` (default :data:`MIN_BODY_MASS` = 1e-6 kg, added at the body's origin) and principal
moments of at least ``min_inertia`` (default :data:`MIN_BODY_INERTIA` = 1e-9 kg m^2); the file lists
what it changed in its header. Compute with the same regularised chain on the pus3sp side when you
compare with MuJoCo; with ``min_mass = min_inertia = 0`` the file is exact (Pinocchio reads it,
MuJoCo refuses the massless bodies).

**In** (:func:`load_closed_chain_mjcf`). The tree is built by Pinocchio's parser
(``pin.buildModelAndLegacyConstraintsFromMJCF``); the loops are read from ``<equality>``: ``connect``
and ``weld``, with sites or with bodies and an anchor, with MuJoCo's semantics (for bodies, the
second body's point, or the weld's relative pose, is the one at the model's reference pose
``qpos0``). Pinocchio 4.1's parser is wrong in two cases that the reader guards (see
:func:`parser_constraint_mismatches`): a ``connect`` anchored on a body without a joint is placed at
the parent joint's origin, and a site on the root body is dropped; the loops are therefore built
from the parsed model's body and site frames, which are right. What the parser cannot represent is
refused with a :class:`~pus3sp.errors.ModelError` naming it: several root bodies, a root body not at
the origin (Pinocchio ignores its pose), a malformed number (Pinocchio reads it as 0), equality
types other than connect/weld/joint locks, actuators on anything but a joint. ``<joint>``
equalities that hold a joint at a constant are locks: a :class:`ClosedChain` has no place for them
(pus3sp's dynamics lock a joint by its configuration), :func:`mjcf_joint_locks` lists them.
Actuated joints are those named by an ``<actuator>`` element's ``joint``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.loops import CutSide, LoopJoint
from pus3sp.closedchain.model import CLOSURE_TOLERANCE_M, ClosedChain
from pus3sp.errors import ModelError

MIN_BODY_MASS = 1e-6  # kg: the least mass of a moving body in an exported file (MuJoCo needs > 1e-15)
MIN_BODY_INERTIA = 1e-9  # kg m^2: the least principal moment of inertia of a moving body
MJ_MINVAL = 1e-15  # MuJoCo's mjMINVAL: the compiler's bound on the mass and inertia of moving bodies
RESERVED_BODY_NAMES = {"world": "world_link"}
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LOOP_TYPE_OF_CONTACT = {pin.ContactType.CONTACT_3D: "spherical", pin.ContactType.CONTACT_6D: "fixed"}
EQUALITY_OF_CONTACT = {pin.ContactType.CONTACT_3D: "connect", pin.ContactType.CONTACT_6D: "weld"}
CONTACT_OF_EQUALITY = {"connect": pin.ContactType.CONTACT_3D, "weld": pin.ContactType.CONTACT_6D}

# Attributes whose value is a list of numbers, with the counts MJCF allows (None: any count >= 1).
NUMERIC_ATTRIBUTES: dict[str, tuple[int, ...] | None] = {
    "pos": (3,),
    "quat": (4,),
    "axisangle": (4,),
    "euler": (3,),
    "xyaxes": (6,),
    "zaxis": (3,),
    "axis": (3,),
    "range": (2,),
    "mass": (1,),
    "diaginertia": (3,),
    "fullinertia": (6,),
    "anchor": (3,),
    "relpose": (7,),
    "ref": (1,),
    "armature": (1,),
    "damping": (1,),
    "stiffness": (1,),
    "springref": (1,),
    "frictionloss": (1,),
    "gear": (1, 6),
    "polycoef": (1, 2, 3, 4, 5),
    "size": (1, 2, 3),
    "rgba": (4,),
    "gravity": (3,),
    "timestep": (1,),
    "solref": (2,),
    "solimp": (3, 5),
    "fromto": (6,),
    "qpos": None,
    "ctrlrange": (2,),
    "forcerange": (2,),
    "actuatorfrcrange": (2,),
    "density": (1,),
    "scale": (3,),
    "boundmass": (1,),
    "boundinertia": (1,),
}


# ---------------------------------------------------------------------------------------------------
# Helpers shared by both directions
# ---------------------------------------------------------------------------------------------------


def _num(x: float) -> str:
    """A float in MJCF, exactly (shortest repr that round-trips)."""
    x = float(x)
    if x == 0.0:
        return "0"
    return repr(x)


def _nums(values: Sequence[float] | np.ndarray) -> str:
    return " ".join(_num(v) for v in values)


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    """MuJoCo's quaternion (w, x, y, z) of a rotation matrix."""
    x, y, z, w = pin.Quaternion(np.asarray(R, dtype=float)).coeffs()
    return np.array([w, x, y, z])


def _pose_attributes(M: pin.SE3) -> str:
    """`` pos=".." quat=".."`` of a placement, each omitted when it is the identity."""
    out = ""
    if np.any(M.translation != 0.0):
        out += f' pos="{_nums(M.translation)}"'
    if np.any(M.rotation != np.eye(3)):
        out += f' quat="{_nums(_quat_wxyz(M.rotation))}"'
    return out


def is_mjcf_text(text: str) -> bool:
    """True when ``text`` is an XML document whose root element is ``<mujoco>``."""
    head = re.sub(r"<\?.*?\?>|<!--.*?-->|<!DOCTYPE[^>]*>", "", text[:4096], flags=re.S).lstrip()
    return re.match(r"<\s*mujoco[\s>/]", head) is not None


# ---------------------------------------------------------------------------------------------------
# Out: ClosedChain -> MJCF
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class JointSpring:
    """A linear spring on a one-dof joint: generalized force -stiffness (q - rest).

    Attributes:
        stiffness: [N/m] or [N m/rad]; rest: the joint value at which the force vanishes [m or rad]
            (MJCF ``springref``).
    """

    stiffness: float
    rest: float


@dataclass(frozen=True)
class Regularised:
    """One body whose inertia :func:`regularise_inertias` changed.

    Attributes:
        joint: the joint whose body it is; mass_before, mass_after: [kg];
        min_moment_before, min_moment_after: its smallest principal moment of inertia about its
            centre of mass [kg m^2].
    """

    joint: str
    mass_before: float
    mass_after: float
    min_moment_before: float
    min_moment_after: float


def regularise_inertias(
    chain: ClosedChain, min_mass: float = MIN_BODY_MASS, min_inertia: float = MIN_BODY_INERTIA
) -> tuple[ClosedChain, tuple[Regularised, ...]]:
    """The chain with every joint's body given at least ``min_mass`` and principal moments ``min_inertia``.

    A body lighter than ``min_mass`` [kg] receives the missing mass as a point mass at its joint's
    origin; then every principal moment of inertia about the centre of mass below ``min_inertia``
    [kg m^2] is raised to it (principal axes kept). Bodies already above both bounds are untouched,
    bit for bit. This is the model :func:`chain_to_mjcf` writes, so that pus3sp and MuJoCo compute
    with the same inertias.

    Returns:
        (the regularised chain, a copy of ``chain`` when anything changed, else ``chain`` itself;
        the bodies changed).
    """
    if min_mass < 0.0 or min_inertia < 0.0 or not (math.isfinite(min_mass) and math.isfinite(min_inertia)):
        raise ModelError(f"min_mass = {min_mass!r} kg and min_inertia = {min_inertia!r} kg m^2 must be >= 0")
    model = chain.model
    changed: list[Regularised] = []
    new_inertias = {}
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        mass, com, Ic = float(Y.mass), np.array(Y.lever), np.array(Y.inertia)
        moments, axes = np.linalg.eigh(0.5 * (Ic + Ic.T))
        if mass >= min_mass and float(moments[0]) >= min_inertia:
            continue
        if mass < min_mass:
            Y = Y + pin.Inertia(min_mass - mass, np.zeros(3), np.zeros((3, 3)))
            com, Ic = np.array(Y.lever), np.array(Y.inertia)
            moments, axes = np.linalg.eigh(0.5 * (Ic + Ic.T))
        raised = np.maximum(moments, min_inertia)
        if np.any(raised != moments):
            Ic = axes @ np.diag(raised) @ axes.T
        Y = pin.Inertia(float(Y.mass), com, 0.5 * (Ic + Ic.T))
        new_inertias[j] = Y
        changed.append(Regularised(str(model.names[j]), mass, float(Y.mass), float(moments[0]), float(np.min(raised))))
    if not changed:
        return chain, ()
    new_model = pin.Model(model)
    for j, Y in new_inertias.items():
        new_model.inertias[j] = Y
    return dataclasses.replace(chain, model=new_model), tuple(changed)


@dataclass
class _Body:
    """An MJCF body being written: a BODY frame of the model (or a synthetic one)."""

    name: str
    frame: int | None  # Pinocchio frame id, None for a synthetic body
    parent: _Body | None
    placement: pin.SE3  # in the parent body's frame (world for a root)
    joint: int = 0  # Pinocchio joint id connecting it to its parent, 0 when fixed
    children: list[_Body] = dataclasses.field(default_factory=list)
    sites: list[str] = dataclasses.field(default_factory=list)
    geoms: list[str] = dataclasses.field(default_factory=list)
    inertia: pin.Inertia | None = None  # in the body's frame

    def subtree_min_joint(self) -> float:
        own = [self.joint] if self.joint else []
        return min([*own, *(c.subtree_min_joint() for c in self.children)], default=math.inf)


def _frame_path(model: pin.Model, f: int) -> tuple[int, list[int]]:
    """The parent BODY frame of frame f (0: the universe) and the frames in between."""
    path = []
    p = int(model.frames[f].parentFrame)
    while p != 0 and model.frames[p].type != pin.FrameType.BODY:
        path.append(p)
        p = int(model.frames[p].parentFrame)
    return p, path


def _relative_placement(model: pin.Model, parent_f: int, f: int, joints: list[int]) -> pin.SE3:
    """Placement of BODY frame f in its parent BODY frame ``parent_f`` (0: the world) at q = 0, composed
    from the model's placements (no forward kinematics, so identities stay exact)."""
    fr = model.frames[f]
    parent = model.frames[parent_f] if parent_f != 0 else None
    if joints:  # across joint j: parent frame -> joint placement -> (joint at q = 0: identity) -> f
        j = joints[0]
        left = model.jointPlacements[j] * fr.placement
        if parent is None:
            return _world_of_joint(model, int(model.parents[j])) * left
        return (
            parent.placement.actInv(left)
            if parent.parentJoint == model.parents[j]
            else _fk_relative(model, parent_f, f)
        )
    if parent is None:
        return _world_of_joint(model, int(fr.parentJoint)) * fr.placement
    if parent.parentJoint == fr.parentJoint:
        return parent.placement.actInv(fr.placement)
    return _fk_relative(model, parent_f, f)


def _world_of_joint(model: pin.Model, j: int) -> pin.SE3:
    M = pin.SE3.Identity()
    while j != 0:
        M = model.jointPlacements[j] * M
        j = int(model.parents[j])
    return M


def _fk_relative(model: pin.Model, parent_f: int, f: int) -> pin.SE3:
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return data.oMf[parent_f].actInv(data.oMf[f])


def _unique(name: str, taken: set[str]) -> str:
    out = RESERVED_BODY_NAMES.get(name, name)
    k = 1
    while out in taken:
        out = f"{name}_{k}"
        k += 1
    taken.add(out)
    return out


def _joint_element(model: pin.Model, j: int, body_in_joint: pin.SE3) -> tuple[str, list[str]]:
    """(``type``, extra attributes) of joint j in MJCF, in its body's frame."""
    jm = model.joints[j]
    kind = jm.shortname()
    name = str(model.names[j])
    Rt = body_in_joint.rotation.T
    where = body_in_joint.actInv(np.zeros(3))  # the joint's origin in the body frame
    attrs = [f"name={quoteattr(name)}"]
    if np.any(where != 0.0):
        attrs.append(f'pos="{_nums(where)}"')
    if kind == "JointModelSpherical":
        if np.any(body_in_joint.rotation != np.eye(3)):
            raise ModelError(f"ball joint {name!r}: its body is rotated in the joint frame (not expressible in MJCF)")
        return "ball", attrs
    if kind == "JointModelFreeFlyer":
        return "free", attrs
    if jm.nv != 1:
        raise ModelError(
            f"joint {name!r} is a {kind} ({jm.nv} dofs): MJCF export supports one-dof revolute and prismatic "
            "joints, spherical (ball) and free-flyer joints"
        )
    jd = jm.createData()
    jm.calc(jd, pin.neutral(model)[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]])
    S = np.array(jd.S).reshape(6)
    if np.allclose(S[3:], 0.0) and np.isclose(np.linalg.norm(S[:3]), 1.0):
        mtype, axis = "slide", S[:3]
    elif np.allclose(S[:3], 0.0) and np.isclose(np.linalg.norm(S[3:]), 1.0):
        mtype, axis = "hinge", S[3:]
    else:
        raise ModelError(f"joint {name!r} ({kind}) is neither a pure rotation nor a pure translation")
    attrs.append(f'axis="{_nums(Rt @ axis)}"')
    iq, nq = int(model.idx_qs[j]), int(model.nqs[j])
    if nq == 1:
        lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        if math.isfinite(lo) and math.isfinite(hi) and lo < hi and max(abs(lo), abs(hi)) < 1e300:
            attrs.append(f'range="{_num(lo)} {_num(hi)}"')
    iv = int(model.idx_vs[j])
    for attr, values in (("armature", model.armature), ("damping", model.damping), ("frictionloss", model.friction)):
        if float(values[iv]) != 0.0:
            attrs.append(f'{attr}="{_num(values[iv])}"')
    return mtype, attrs


def _qpos_mujoco(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's q in MuJoCo's qpos layout: quaternions (x, y, z, w) -> (w, x, y, z); a continuous
    joint's (cos, sin) -> its angle."""
    out: list[float] = []
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        qj = np.asarray(q[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]], dtype=float)
        if kind == "JointModelSpherical":
            out += [qj[3], qj[0], qj[1], qj[2]]
        elif kind == "JointModelFreeFlyer":
            out += [*qj[:3], qj[6], qj[3], qj[4], qj[5]]
        elif qj.size == 2:  # unbounded revolute: (cos, sin)
            out.append(math.atan2(qj[1], qj[0]))
        else:
            out += list(qj)
    return np.array(out)


def _geom_element(g: pin.GeometryObject, where: pin.SE3) -> str | None:
    """A visual ``<geom>`` for a primitive shape (None for meshes and other shapes)."""
    geo = g.geometry
    kind = type(geo).__name__
    if kind == "Box":
        shape = f'type="box" size="{_nums(np.asarray(geo.halfSide))}"'
    elif kind == "Cylinder":
        shape = f'type="cylinder" size="{_num(geo.radius)} {_num(geo.halfLength)}"'
    elif kind == "Capsule":
        shape = f'type="capsule" size="{_num(geo.radius)} {_num(geo.halfLength)}"'
    elif kind == "Sphere":
        shape = f'type="sphere" size="{_num(geo.radius)}"'
    elif kind == "Ellipsoid":
        shape = f'type="ellipsoid" size="{_nums(np.asarray(geo.radii))}"'
    else:
        return None
    rgba = np.clip(np.asarray(g.meshColor, dtype=float), 0.0, 1.0)
    return (
        f'<geom name={{name}} {shape}{_pose_attributes(where)} rgba="{_nums(rgba)}" '
        'contype="0" conaffinity="0" group="1"/>'
    )


def _inertial_element(Y: pin.Inertia) -> str:
    Ic = np.array(Y.inertia)
    com = f' pos="{_nums(Y.lever)}"'  # MuJoCo requires pos
    if np.all(Ic == np.diag(np.diag(Ic))):
        inertia = f'diaginertia="{_nums(np.diag(Ic))}"'
    else:
        inertia = f'fullinertia="{_nums([Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]])}"'
    return f'<inertial{com} mass="{_num(Y.mass)}" {inertia}/>'


def chain_to_mjcf(
    chain: ClosedChain,
    *,
    name: str | None = None,
    reference_q: np.ndarray | None = None,
    locked: Sequence[str] = (),
    springs: Mapping[str, JointSpring] | None = None,
    min_mass: float = MIN_BODY_MASS,
    min_inertia: float = MIN_BODY_INERTIA,
    timestep: float | None = None,
    solref: tuple[float, float] | None = None,
    solimp: tuple[float, ...] | None = None,
    comment: str = "",
) -> str:
    """The chain as an MJCF document (see the module docstring for the mapping).

    Args:
        chain: any closed chain (from a URDF with ``<loop_joint>``, or from an MJCF file).
        name: the MJCF model name (default: Pinocchio's model name, or ``closed_chain``).
        reference_q: an assembled configuration, shape (nq,), written as the keyframe
            ``reference`` (default ``pin.neutral``); locked joints are held at their value in it.
        locked: one-dof joints held at their reference value by a ``<joint>`` equality.
        springs: linear springs on one-dof joints (``stiffness``, ``springref``).
        min_mass, min_inertia: the regularisation of massless bodies (:func:`regularise_inertias`);
            0 writes the chain's inertias exactly (MuJoCo then refuses massless moving bodies).
        timestep: ``<option timestep>`` [s] (default: MuJoCo's, 2 ms).
        solref, solimp: defaults of every equality's ``solref``/``solimp`` (default: MuJoCo's).
        comment: a line for the file's header.

    Raises:
        ModelError: a joint MJCF cannot express, a locked/sprung/actuated joint that is not a
            one-dof joint of the chain, a reference configuration of the wrong size.
    """
    chain_r, changed = regularise_inertias(chain, min_mass, min_inertia)
    model = chain_r.model
    data = model.createData()
    q0 = pin.neutral(model)
    q_ref = q0 if reference_q is None else np.asarray(reference_q, dtype=float)
    if q_ref.shape != (model.nq,):
        raise ModelError(f"reference_q has shape {q_ref.shape}, expected ({model.nq},)")
    pin.framesForwardKinematics(model, data, q0)
    springs = dict(springs or {})
    for what, names in (("locked", locked), ("spring", springs), ("actuated", chain.actuated)):
        for jn in names:
            if not model.existJointName(jn) or model.nvs[model.getJointId(jn)] != 1:
                raise ModelError(f"{what} joint {jn!r} is not a one-dof joint of the chain")

    # The body tree, from the BODY frames.
    taken: set[str] = set()
    bodies: dict[int, _Body] = {}
    roots: list[_Body] = []
    joint_body: dict[int, _Body] = {}
    for f in range(len(model.frames)):
        fr = model.frames[f]
        if fr.type != pin.FrameType.BODY:
            continue
        parent_f, path = _frame_path(model, f)
        joints = [int(model.frames[p].parentJoint) for p in path if model.frames[p].type == pin.FrameType.JOINT]
        if len(joints) > 1:
            raise ModelError(f"link {fr.name!r} hangs from several joints in a row (no body between them)")
        parent = bodies.get(parent_f) if parent_f != 0 else None
        if parent_f != 0 and parent is None:
            raise ModelError(f"link {fr.name!r}: its parent frame comes after it (frames are not in tree order)")
        body = _Body(_unique(str(fr.name), taken), f, parent, _relative_placement(model, parent_f, f, joints))
        body.joint = joints[0] if joints else 0
        if body.joint:
            if body.joint in joint_body:
                raise ModelError(f"joint {model.names[body.joint]!r} carries two links")
            joint_body[body.joint] = body
            body.inertia = fr.placement.actInv(model.inertias[body.joint])
        bodies[f] = body
        (parent.children if parent is not None else roots).append(body)
    missing = [str(model.names[j]) for j in range(1, model.njoints) if j not in joint_body]
    if missing:
        raise ModelError(f"joints {missing} carry no link (no BODY frame): cannot write them as MJCF bodies")
    if len(roots) == 1 and roots[0].joint == 0 and roots[0].placement.isIdentity(0.0):
        root = roots[0]
    else:  # Pinocchio's MJCF parser needs one jointless root body at the origin
        root = _Body(_unique("root", taken), None, None, pin.SE3.Identity())
        for b in roots:
            b.parent = root
        root.children = roots
    universe_bodies = {f: b for f, b in bodies.items() if model.frames[f].parentJoint == 0}

    def host(joint: int) -> _Body:
        """The body a frame on ``joint`` is written in: the joint's own body, whose centre of mass MuJoCo
        uses to scale the softness of an equality on one of its sites (``body_invweight0``); on a massless
        jointless child body the scale would be taken at that child's origin (for a light rod's tip: the
        inverse of its tiny rotational inertia, making the connect some 1e5 times too soft)."""
        if joint:
            return joint_body[joint]
        return root if not universe_bodies else next(iter(universe_bodies.values()))

    def in_body(b: _Body, joint: int, M: pin.SE3) -> pin.SE3:
        """A placement M in joint ``joint``'s frame, expressed in body b's frame (exactly when b is on that joint)."""
        if b.frame is not None and model.frames[b.frame].parentJoint == joint:
            return model.frames[b.frame].placement.actInv(M)
        oMb = pin.SE3.Identity()
        node: _Body | None = b
        while node is not None:
            oMb = node.placement * oMb
            node = node.parent
        return oMb.actInv(data.oMi[joint] * M)

    # Cut sites (never on the root body: Pinocchio 4.1's parser drops those).
    site_names: set[str] = set()
    equalities: list[str] = []
    for k, (lj, cm) in enumerate(zip(chain.loops, chain.constraints)):
        if cm.type not in EQUALITY_OF_CONTACT:
            raise ModelError(f"loop {lj.name!r}: constraint type {cm.type} has no MJCF equality")
        pair = []
        for side, jid, Mj in ((1, int(cm.joint1_id), cm.joint1_placement), (2, int(cm.joint2_id), cm.joint2_placement)):
            site = _unique(f"{lj.name or f'loop{k}'}_{side}", site_names)
            b = host(jid)
            if b is root:
                extra = _Body(_unique(f"{site}_frame", taken), None, root, in_body(root, jid, Mj))
                root.children.append(extra)
                b, where = extra, pin.SE3.Identity()
            else:
                where = in_body(b, jid, Mj)
            b.sites.append(f'<site name={quoteattr(site)}{_pose_attributes(where)} size="0.005"/>')
            pair.append(site)
        tag = EQUALITY_OF_CONTACT[cm.type]
        equalities.append(
            f"<{tag} name={quoteattr(lj.name or f'loop{k}')} site1={quoteattr(pair[0])} site2={quoteattr(pair[1])}/>"
        )
    for jn in locked:  # MuJoCo holds qpos - qpos0 = polycoef[0]; qpos0 = 0 here (no joint ref)
        value = _qpos_mujoco(model, q_ref)[_qpos_index(model, model.getJointId(jn))]
        equalities.append(
            f'<joint name={quoteattr(jn + "_lock")} joint1={quoteattr(jn)} polycoef="{_num(value)} 0 0 0 0"/>'
        )

    # Visual geometry (primitive shapes; meshes are left out).
    geom_names: set[str] = set()
    skipped = 0
    for g in chain.visual_model.geometryObjects:
        on_link = int(g.parentFrame) in bodies and model.frames[g.parentFrame].parentJoint == g.parentJoint
        b = bodies[int(g.parentFrame)] if on_link else host(int(g.parentJoint))
        element = _geom_element(g, in_body(b, int(g.parentJoint), g.placement))
        if element is None:
            skipped += 1
            continue
        b.geoms.append(element.replace("{name}", quoteattr(_unique(str(g.name), geom_names))))

    # Write.
    model_name = name or str(model.name) or "closed_chain"
    lines = ['<?xml version="1.0"?>', f"<mujoco model={quoteattr(model_name)}>"]
    header = [
        "Written by pus3sp from a closed chain: the spanning tree as bodies and joints (q = 0 here),",
        "each loop closure as a connect (3-D cut) or weld (6-D cut) between two sites, motors on the actuated joints.",
    ]
    if comment:
        header.append(comment)
    if changed:
        header.append(
            f"Regularised (MuJoCo needs mass and inertia > {MJ_MINVAL:g} on moving bodies): mass >= {min_mass:g} kg, "
            f"principal moments >= {min_inertia:g} kg m^2 on the bodies of joints "
            + ", ".join(r.joint for r in changed)
            + "."
        )
    if skipped:
        header.append(f"{skipped} visual mesh(es) left out (only primitive shapes are written).")
    lines += ["  <!--", *(f"    {h.replace('--', '- -')}" for h in header), "  -->"]
    lines.append('  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>')
    g = np.asarray(model.gravity.linear, dtype=float)
    option = f'  <option gravity="{_nums(g)}"'
    if timestep is not None:
        option += f' timestep="{_num(timestep)}"'
    lines.append(option + "/>")
    if solref is not None or solimp is not None:
        eq_default = "<equality"
        if solref is not None:
            eq_default += f' solref="{_nums(solref)}"'
        if solimp is not None:
            eq_default += f' solimp="{_nums(solimp)}"'
        lines.append(f"  <default>{eq_default}/></default>")
    lines.append("  <worldbody>")
    _write_body(lines, root, model, springs, depth=2)
    lines.append("  </worldbody>")
    if equalities:
        lines += ["  <equality>", *(f"    {e}" for e in equalities), "  </equality>"]
    if chain.actuated:
        lines.append("  <actuator>")
        for jn in chain.actuated:
            lines.append(f'    <motor name={quoteattr(jn + "_motor")} joint={quoteattr(jn)} gear="1"/>')
        lines.append("  </actuator>")
    lines += [
        "  <keyframe>",
        f'    <key name="reference" qpos="{_nums(_qpos_mujoco(model, q_ref))}"/>',
        "  </keyframe>",
        "</mujoco>",
    ]
    return "\n".join(lines) + "\n"


def _qpos_index(model: pin.Model, j: int) -> int:
    """Index in MuJoCo's qpos of the first coordinate of joint j."""
    return int(sum(1 if model.nqs[i] == 2 else model.nqs[i] for i in range(1, j)))


def _write_body(lines: list[str], b: _Body, model: pin.Model, springs: Mapping[str, JointSpring], depth: int) -> None:
    pad = "  " * depth
    lines.append(f"{pad}<body name={quoteattr(b.name)}{_pose_attributes(b.placement)}>")
    inner = pad + "  "
    if b.joint:
        fr = model.frames[b.frame] if b.frame is not None else None
        body_in_joint = fr.placement if fr is not None else pin.SE3.Identity()
        mtype, attrs = _joint_element(model, b.joint, body_in_joint)
        jn = str(model.names[b.joint])
        if jn in springs:
            attrs += [f'stiffness="{_num(springs[jn].stiffness)}"', f'springref="{_num(springs[jn].rest)}"']
        if mtype == "free":
            lines.append(f"{inner}<freejoint name={attrs[0].split('=', 1)[1]}/>")
        else:
            lines.append(f'{inner}<joint type="{mtype}" ' + " ".join(attrs) + "/>")
    Y = b.inertia if b.inertia is not None else pin.Inertia.Zero()
    lines.append(f"{inner}{_inertial_element(Y)}")
    lines += [f"{inner}{s}" for s in b.sites]
    lines += [f"{inner}{g}" for g in b.geoms]
    for child in sorted(b.children, key=lambda c: c.subtree_min_joint()):
        _write_body(lines, child, model, springs, depth + 1)
    lines.append(f"{pad}</body>")


# ---------------------------------------------------------------------------------------------------
# In: MJCF -> ClosedChain
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MjcfEquality:
    """A loop-closing equality read from an MJCF file (``connect`` or ``weld``), MuJoCo's semantics.

    Attributes:
        name: its ``name`` (generated ``connect0``, ``weld1``, ... when absent).
        tag: ``"connect"`` or ``"weld"``.
        site1, site2: the site names, or None (body semantics).
        body1, body2: the body names (body2 None: the world), or None (site semantics).
        anchor: the ``anchor`` attribute [m] (connect: in body1's frame; weld: in body2's).
        relpose: the weld's ``relpose`` (x, y, z, qw, qx, qy, qz) when given with a nonzero quaternion.
    """

    name: str
    tag: str
    site1: str | None
    site2: str | None
    body1: str | None
    body2: str | None
    anchor: tuple[float, float, float]
    relpose: tuple[float, ...] | None


def _element_label(e: ET.Element) -> str:
    return f"<{e.tag}" + (f" name={e.get('name')!r}" if e.get("name") else "") + ">"


def _check_numbers(root: ET.Element, source: str) -> None:
    """Every numeric attribute holds finite numbers in an allowed count (Pinocchio reads a malformed
    number as 0 without a word)."""
    for e in root.iter():
        for attr, value in e.attrib.items():
            counts = NUMERIC_ATTRIBUTES.get(attr)
            if attr not in NUMERIC_ATTRIBUTES:
                continue
            if e.tag in ("texture", "hfield", "mesh", "skin", "flexcomp", "composite") and attr != "scale":
                continue
            tokens = value.split()
            try:
                numbers = [float(t) for t in tokens]
            except ValueError:
                raise ModelError(f"{source}: {_element_label(e)} {attr}={value!r} is not a list of numbers") from None
            if not all(math.isfinite(x) for x in numbers) or not numbers:
                raise ModelError(f"{source}: {_element_label(e)} {attr}={value!r} must be finite numbers")
            if counts is not None and len(numbers) not in counts:
                raise ModelError(
                    f"{source}: {_element_label(e)} {attr}={value!r} has {len(numbers)} numbers, expected "
                    + " or ".join(str(c) for c in counts)
                )


def _floats(e: ET.Element, attr: str, default: Sequence[float]) -> tuple[float, ...]:
    value = e.get(attr)
    return tuple(float(x) for x in value.split()) if value is not None else tuple(default)


def _parse_root(text: str, source: str) -> ET.Element:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"{source}: not well-formed XML: {exc}") from None
    if root.tag != "mujoco":
        raise ModelError(f"{source}: root element is <{root.tag}>, expected <mujoco>")
    return root


def read_mjcf_equalities(text: str, source: str = "MJCF") -> tuple[MjcfEquality, ...]:
    """The active ``connect`` and ``weld`` equalities of an MJCF document, in document order.

    Raises:
        ModelError: an equality type pus3sp cannot represent (``tendon``, ``distance``, ``flex``, a
            ``joint`` equality coupling two joints or with a non-constant polynomial), a connect/weld
            with neither both sites nor body1, a duplicated name.
    """
    root = _parse_root(text, source)
    out: list[MjcfEquality] = []
    counts: dict[str, int] = {}
    for eq in root.findall("equality"):
        for e in eq:
            if not isinstance(e.tag, str):
                continue
            if e.get("active", "true") == "false":
                continue
            if e.tag == "joint":
                _joint_lock(e, source)
                continue
            if e.tag not in CONTACT_OF_EQUALITY:
                raise ModelError(
                    f"{source}: {_element_label(e)} equality is not supported: a closed chain takes connect and "
                    "weld (loop closures) and joint equalities that hold one joint at a constant (locks)"
                )
            k = counts.get(e.tag, 0)
            counts[e.tag] = k + 1
            name = e.get("name") or f"{e.tag}{k}"
            site1, site2 = e.get("site1"), e.get("site2")
            if (site1 is None) != (site2 is None):
                raise ModelError(f"{source}: {_element_label(e)}: give both site1 and site2, or body1 (and body2)")
            if site1 is None and not e.get("body1"):
                raise ModelError(f"{source}: {_element_label(e)}: needs site1 and site2, or body1")
            relpose = None
            if e.tag == "weld" and e.get("relpose") is not None:
                rp = _floats(e, "relpose", ())
                if any(x != 0.0 for x in rp[3:]):
                    relpose = rp
            body2 = e.get("body2")
            anchor = _floats(e, "anchor", (0.0, 0.0, 0.0))
            out.append(
                MjcfEquality(
                    name,
                    e.tag,
                    site1,
                    site2,
                    None if site1 is not None else e.get("body1"),
                    None if site1 is not None or body2 in (None, "world") else body2,
                    (anchor[0], anchor[1], anchor[2]),
                    relpose,
                )
            )
    names = [q.name for q in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ModelError(f"{source}: equality names {dup} are used twice")
    return tuple(out)


def _joint_lock(e: ET.Element, source: str) -> tuple[str, float]:
    """(joint, value) of a ``<joint>`` equality that holds one joint at a constant."""
    poly = _floats(e, "polycoef", (0.0, 1.0, 0.0, 0.0, 0.0))
    if e.get("joint2") is not None or not e.get("joint1") or any(c != 0.0 for c in poly[1:]):
        raise ModelError(
            f"{source}: {_element_label(e)} couples joints: only joint equalities that hold one joint at a constant "
            '(joint1 only, polycoef="c 0 0 0 0") are supported'
        )
    return str(e.get("joint1")), float(poly[0])


def mjcf_joint_locks(text: str, source: str = "MJCF") -> dict[str, float]:
    """The joints an MJCF document holds at a constant by an active ``<joint>`` equality: name -> the
    offset from its reference value ``qpos0`` [m or rad]."""
    root = _parse_root(text, source)
    locks: dict[str, float] = {}
    for eq in root.findall("equality"):
        for e in eq.findall("joint"):
            if e.get("active", "true") != "false":
                j, value = _joint_lock(e, source)
                locks[j] = value
    return locks


def read_mjcf_actuated_joints(text: str, source: str = "MJCF") -> tuple[str, ...]:
    """Names of the joints driven by an ``<actuator>`` element, in document order, each once.

    Raises:
        ModelError: an actuator with a tendon, site or body transmission (not a joint).
    """
    root = _parse_root(text, source)
    names: list[str] = []
    for act in root.findall("actuator"):
        for e in act:
            if not isinstance(e.tag, str):
                continue
            joint = e.get("joint") or e.get("jointinparent")
            if joint is None:
                raise ModelError(
                    f"{source}: actuator {_element_label(e)} does not act on a joint (tendon, site and body "
                    "transmissions are not supported)"
                )
            if joint not in names:
                names.append(joint)
    return tuple(names)


def _check_parser_limits(root: ET.Element, source: str) -> None:
    """Refuse what Pinocchio 4.1's MJCF parser reads differently from MuJoCo."""
    wb = root.find("worldbody")
    bodies = [] if wb is None else wb.findall("body")
    if len(bodies) != 1:
        names = [b.get("name") for b in bodies]
        raise ModelError(
            f"{source}: <worldbody> holds {len(bodies)} bodies {names}: Pinocchio's parser needs exactly one root "
            "body (put them under one jointless body at the origin)"
        )
    rb = bodies[0]
    if rb.find("joint") is not None or rb.find("freejoint") is not None:
        return
    pose = {k: v for k, v in rb.attrib.items() if k in ("pos", "quat", "axisangle", "euler", "xyaxes", "zaxis")}
    identity = {"pos": (0.0, 0.0, 0.0), "quat": (1.0, 0.0, 0.0, 0.0), "euler": (0.0, 0.0, 0.0)}
    for k, v in pose.items():
        vals = tuple(float(x) for x in v.split())
        if k not in identity or vals != identity[k]:
            raise ModelError(
                f"{source}: the root body {rb.get('name')!r} has {k}={v!r}: Pinocchio's parser ignores the pose of a "
                "jointless root body; put it at the origin (and move the offset into its children)"
            )
    comp = root.find("compiler")
    if comp is not None and comp.get("autolimits") == "false":
        for j in root.iter("joint"):
            if j.get("range") is not None and j.get("limited") is None:
                raise ModelError(
                    f"{source}: <compiler autolimits=\"false\"> and {_element_label(j)} has a range without 'limited'"
                )


def _check_references(root: ET.Element, source: str) -> None:
    """Every body, site and joint an equality or actuator names exists (Pinocchio 4.1's parser crashes
    the process on an equality naming a missing site, and reads garbage for a missing body)."""
    wb = root.find("worldbody")
    names = {
        kind: {e.get("name") for e in (wb.iter(kind) if wb is not None else ()) if e.get("name")}
        for kind in ("body", "site", "joint")
    }
    names["body"].add("world")
    refs = [(eq, attr) for block in root.findall("equality") for eq in block for attr in eq.attrib]
    refs += [(act, attr) for block in root.findall("actuator") for act in block for attr in act.attrib]
    for e, attr in refs:
        kind = {"body1": "body", "body2": "body", "site1": "site", "site2": "site", "joint1": "joint"}.get(attr)
        if e.tag not in CONTACT_OF_EQUALITY and e.tag != "joint" and attr == "joint":
            kind = "joint"
        if kind is not None and e.get(attr) not in names[kind]:
            what = "names" if e.tag in CONTACT_OF_EQUALITY or e.tag == "joint" else "(an actuator) names"
            raise ModelError(f"{source}: {_element_label(e)} {what} {attr}={e.get(attr)!r}, which is not in the model")


def _read_source(mjcf: str | Path) -> tuple[str, Path | None]:
    if isinstance(mjcf, Path) or "<" not in mjcf:
        path = Path(mjcf)
        try:
            return path.read_text(encoding="utf-8"), path
        except OSError as exc:
            raise ModelError(f"cannot read MJCF file {str(path)!r}: {exc.strerror}") from None
    return mjcf, None


def _gravity(root: ET.Element) -> np.ndarray:
    opt = root.find("option")
    return np.array(_floats(opt, "gravity", (0.0, 0.0, -9.81)) if opt is not None else (0.0, 0.0, -9.81))


def _root_site_names(root: ET.Element) -> set[str]:
    rb = root.find("worldbody/body")
    return {str(e.get("name")) for e in (rb.findall("site") if rb is not None else ()) if e.get("name")}


def _parse_with_pinocchio(
    root: ET.Element, path: Path | None, source: str, keep: Sequence[str] = ()
) -> tuple[pin.Model, list, pin.GeometryModel]:
    """Pinocchio's model, its own (legacy) constraints and the visual geometry of an MJCF document.

    The parser reads a copy of the document holding only the equalities named in ``keep`` (none by
    default: the tree does not depend on them, and an equality on a site of the root body makes
    Pinocchio 4.1's parser corrupt memory), with the asset folders made absolute.
    """
    doc = copy.deepcopy(root)
    for block in doc.findall("equality"):
        for e in list(block):
            if e.get("name") not in keep:
                block.remove(e)
    if path is not None:
        comp = doc.find("compiler")
        if comp is None:
            comp = ET.Element("compiler")
            doc.insert(0, comp)
        base = path.resolve().parent
        assets = comp.get("assetdir")
        for attr in ("meshdir", "texturedir"):
            folder = comp.get(attr, assets if assets is not None else "")
            comp.set(attr, os.fspath(base / folder))
    with tempfile.TemporaryDirectory(prefix="pus3sp-mjcf-") as tmp:
        copy_path = Path(tmp) / (path.name if path is not None else "model.xml")
        copy_path.write_text(ET.tostring(doc, encoding="unicode"), encoding="utf-8")
        try:
            model, cms = pin.buildModelAndLegacyConstraintsFromMJCF(os.fspath(copy_path))
            visual = pin.buildGeomFromMJCF(model, os.fspath(copy_path), pin.GeometryType.VISUAL)
        except (ValueError, RuntimeError, IndexError, KeyError) as exc:
            raise ModelError(f"{source}: Pinocchio cannot build a model from this MJCF: {exc}") from None
    return model, list(cms), visual


def _frame(model: pin.Model, name: str, kinds: tuple[pin.FrameType, ...], what: str, source: str) -> pin.Frame:
    for kind in kinds:
        if model.existFrame(name, kind):
            return model.frames[model.getFrameId(name, kind)]
    raise ModelError(f"{source}: {what} {name!r} is not in the model")


def _site_pose(root: ET.Element, site: str) -> pin.SE3 | None:
    """The pose of a site of the root body, in that body's frame (Pinocchio 4.1 drops those sites)."""
    wb = root.find("worldbody")
    rb = wb.find("body") if wb is not None else None
    if rb is None:
        return None
    for s in rb.findall("site"):
        if s.get("name") == site:
            return _element_pose(s, root)
    return None


def _element_pose(e: ET.Element, root: ET.Element) -> pin.SE3:
    """pos and orientation (quat, axisangle, euler, xyaxes, zaxis) of an MJCF element."""
    comp = root.find("compiler")
    degrees = comp is None or comp.get("angle", "degree") != "radian"
    scale = math.pi / 180.0 if degrees else 1.0
    seq = (comp.get("eulerseq", "xyz") if comp is not None else "xyz") or "xyz"
    p = np.array(_floats(e, "pos", (0.0, 0.0, 0.0)))
    R = np.eye(3)
    if e.get("quat") is not None:
        w, x, y, z = _floats(e, "quat", ())
        R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    elif e.get("axisangle") is not None:
        ax = _floats(e, "axisangle", ())
        axis = np.array(ax[:3]) / np.linalg.norm(ax[:3])
        R = pin.AngleAxis(ax[3] * scale, axis).toRotationMatrix()
    elif e.get("euler") is not None:
        angles = _floats(e, "euler", ())
        unit = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
        for axis_name, angle in zip(seq, angles):
            Ri = pin.AngleAxis(angle * scale, unit[axis_name.lower()]).toRotationMatrix()
            R = R @ Ri if axis_name.islower() else Ri @ R
    elif e.get("xyaxes") is not None:
        xy = np.array(_floats(e, "xyaxes", ()))
        xa = xy[:3] / np.linalg.norm(xy[:3])
        ya = xy[3:] - xa * (xa @ xy[3:])
        ya /= np.linalg.norm(ya)
        R = np.column_stack([xa, ya, np.cross(xa, ya)])
    elif e.get("zaxis") is not None:
        za = np.array(_floats(e, "zaxis", ()))
        R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), za / np.linalg.norm(za)).toRotationMatrix()
    return pin.SE3(R, p)


def _cut_side(model: pin.Model, joint: int, placement: pin.SE3, link: str | None) -> CutSide:
    """A LoopJoint side for a cut frame on ``joint``: placed in the body frame ``link`` when it is on that
    joint (the site's or the equality's body), else in the joint's first body frame."""
    body = None
    if link is not None and model.existFrame(link, pin.FrameType.BODY):
        fr = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
        body = fr if fr.parentJoint == joint else None
    for fr in model.frames if body is None else ():
        if fr.type == pin.FrameType.BODY and fr.parentJoint == joint:
            body = fr
            break
    if body is None:
        return CutSide("universe", tuple(placement.translation), tuple(pin.rpy.matrixToRpy(placement.rotation)))
    M = body.placement.actInv(placement)
    t, r = M.translation, pin.rpy.matrixToRpy(M.rotation)
    return CutSide(str(body.name), (float(t[0]), float(t[1]), float(t[2])), (float(r[0]), float(r[1]), float(r[2])))


Side = tuple[int, pin.SE3, str | None]  # (joint, placement in the joint frame, the body it is read from)


def _equality_frames(
    model: pin.Model, data0: pin.Data, root: ET.Element, eq: MjcfEquality, source: str
) -> tuple[Side, Side]:
    """The two constraint frames of an equality, MuJoCo's semantics: (joint, placement, body) each.

    ``data0`` holds the frame placements at the reference pose qpos0.
    """
    where = f"<{eq.tag} name={eq.name!r}>"
    root_name = root.find("worldbody/body")
    root_body = root_name.get("name") if root_name is not None else None
    if eq.site1 is not None and eq.site2 is not None:
        out: list[Side] = []
        for site in (eq.site1, eq.site2):
            if model.existFrame(site, pin.FrameType.OP_FRAME):
                fr = model.frames[model.getFrameId(site, pin.FrameType.OP_FRAME)]
                out.append((int(fr.parentJoint), pin.SE3(fr.placement), str(model.frames[fr.parentFrame].name)))
                continue
            pose = _site_pose(root, site)  # a site of the root body (dropped by Pinocchio 4.1's parser)
            if pose is None:
                raise ModelError(f"{source}: {where}: site {site!r} is not in the model")
            out.append((0, pose, root_body))
        return out[0], out[1]
    assert eq.body1 is not None
    b1 = _frame(model, eq.body1, (pin.FrameType.BODY,), f"{where} body1", source)
    oMb1 = data0.oMf[model.getFrameId(eq.body1, pin.FrameType.BODY)]
    if eq.body2 is None:
        j2, oMb2, b2_in_joint = 0, pin.SE3.Identity(), pin.SE3.Identity()
    else:
        b2 = _frame(model, eq.body2, (pin.FrameType.BODY,), f"{where} body2", source)
        j2, oMb2, b2_in_joint = (
            int(b2.parentJoint),
            data0.oMf[model.getFrameId(eq.body2, pin.FrameType.BODY)],
            pin.SE3(b2.placement),
        )
    anchor = pin.SE3(np.eye(3), np.array(eq.anchor))
    body2 = eq.body2 if eq.body2 is not None else root_body
    if eq.tag == "connect":  # anchor in body1; body2's point where it is at qpos0
        M1 = b1.placement * anchor
        M2 = pin.SE3(np.eye(3), (b2_in_joint * oMb2.actInv(oMb1 * anchor)).translation)  # a point: no orientation
        return (int(b1.parentJoint), M1, eq.body1), (j2, M2, body2)
    # weld: frame at the anchor of body2; body1's frame from relpose or from qpos0
    M2 = b2_in_joint * anchor
    if eq.relpose is not None:
        x, y, z, qw, qx, qy, qz = eq.relpose
        rel = pin.SE3(pin.Quaternion(qw, qx, qy, qz).normalized().toRotationMatrix(), np.array([x, y, z]))
        M1 = b1.placement * rel * anchor
    else:
        M1 = b1.placement * oMb1.actInv(oMb2 * anchor)
    return (int(b1.parentJoint), M1, eq.body1), (j2, M2, body2)


def load_closed_chain_mjcf(
    mjcf: str | Path, *, reference_q: np.ndarray | None = None, tolerance: float = CLOSURE_TOLERANCE_M
) -> ClosedChain:
    """Load an MJCF file (a path, or the XML text) with its loop closures as a :class:`ClosedChain`.

    The constraints follow :mod:`pus3sp.closedchain.model`'s convention: ``RigidConstraintModel``
    CONTACT_3D (``connect``) or CONTACT_6D (``weld``), LOCAL_WORLD_ALIGNED, side 1 = ``site1``/
    ``body1``. ``ClosedChain.urdf_text`` holds the MJCF text. Gravity is ``<option gravity>``.

    Args:
        mjcf: path to an MJCF file, or MJCF text (meshes are then not found).
        reference_q: configuration at which the cut frames must coincide, shape (nq,); default the
            keyframe ``reference`` (which :func:`chain_to_mjcf` writes) when the file has one, else the
            model's ``qpos0`` (the pose the file describes).
        tolerance: largest accepted gap between the two frames of a cut at ``reference_q`` [m]
            (and angle [rad] for a weld).

    Raises:
        ModelError: see the module docstring; no loop closure; cut frames that do not coincide at
            the reference configuration.
    """
    text, path = _read_source(mjcf)
    source = f"MJCF file {str(path)!r}" if path is not None else "MJCF"
    root = _parse_root(text, source)
    _check_numbers(root, source)
    _check_parser_limits(root, source)
    _check_references(root, source)
    equalities = read_mjcf_equalities(text, source)
    actuated = read_mjcf_actuated_joints(text, source)
    model, _, visual = _parse_with_pinocchio(root, path, source)
    model.gravity = pin.Motion(_gravity(root), np.zeros(3))
    if not model.check(model.createData()):
        raise ModelError(f"{source}: Pinocchio's model.check failed (joint order is not depth-first)")
    for jn in actuated:
        if not model.existJointName(jn):
            raise ModelError(f"{source}: an actuator names joint {jn!r}, which is not in the model")
        if model.nvs[model.getJointId(jn)] != 1:
            raise ModelError(
                f"{source}: an actuator drives joint {jn!r}, which has {model.nvs[model.getJointId(jn)]} dofs: "
                "pus3sp's actuated joints are one-dof joints"
            )
    if not equalities:
        raise ModelError(f"{source}: no <connect> or <weld> equality: it is a plain tree, not a closed chain")

    qpos0 = _qpos0(model)
    data0 = model.createData()
    pin.framesForwardKinematics(model, data0, qpos0)
    loops, constraints = [], []
    for eq in equalities:
        (j1, M1, body1), (j2, M2, body2) = _equality_frames(model, data0, root, eq, source)
        if j1 == j2:
            raise ModelError(f"{source}: <{eq.tag} name={eq.name!r}> joins two frames of the same body")
        cm = pin.RigidConstraintModel(CONTACT_OF_EQUALITY[eq.tag], model, j1, M1, j2, M2, LWA)
        cm.name = eq.name
        constraints.append(cm)
        loops.append(
            LoopJoint(
                eq.name, LOOP_TYPE_OF_CONTACT[cm.type], _cut_side(model, j1, M1, body1), _cut_side(model, j2, M2, body2)
            )
        )

    default_ref = model.referenceConfigurations["reference"] if "reference" in model.referenceConfigurations else qpos0
    q_ref = np.array(default_ref, dtype=float) if reference_q is None else np.asarray(reference_q, dtype=float)
    if q_ref.shape != (model.nq,):
        raise ModelError(f"reference_q has shape {q_ref.shape}, expected ({model.nq},)")
    data = model.createData()
    pin.forwardKinematics(model, data, q_ref)
    for lj, cm in zip(loops, constraints):
        oM1 = data.oMi[cm.joint1_id] * cm.joint1_placement
        oM2 = data.oMi[cm.joint2_id] * cm.joint2_placement
        gap = float(np.linalg.norm(oM1.translation - oM2.translation))
        angle = (
            float(np.linalg.norm(pin.log3(oM1.rotation.T @ oM2.rotation)))
            if cm.type == pin.ContactType.CONTACT_6D
            else 0.0
        )
        if gap > tolerance or angle > tolerance:
            raise ModelError(
                f"{source}: equality {lj.name!r}: its two frames are {gap:.3e} m (and {angle:.3e} rad) apart at the "
                f"reference configuration (tolerance {tolerance:.1e})"
            )
    return ClosedChain(model, visual, tuple(loops), tuple(constraints), actuated, text)


def _qpos0(model: pin.Model) -> np.ndarray:
    """The MJCF reference pose qpos0 in Pinocchio's coordinates (neutral when the file has no ``ref``)."""
    refs = model.referenceConfigurations
    if "qpos0" in refs:
        return np.array(refs["qpos0"], dtype=float)
    return pin.neutral(model)


def parser_constraint_mismatches(mjcf: str | Path, tol: float = 1e-12) -> list[str]:
    """Equalities whose constraint from Pinocchio's own parser differs from MuJoCo's semantics.

    Compares, for each ``connect``/``weld`` of the file, the world positions at qpos0 of the two
    frames of the constraint that ``pin.buildModelAndLegacyConstraintsFromMJCF`` returns (matched by
    joints; its order is by name and its names are empty) with those :func:`load_closed_chain_mjcf`
    builds. Returns the names that have no matching parser constraint within ``tol`` [m] (an empty
    list when the parser agrees): in Pinocchio 4.1, connects anchored on jointless bodies, and
    equalities on sites of the root body (which the parser drops, then corrupts memory: those are
    not given to it and are reported as they are).
    """
    text, path = _read_source(mjcf)
    root = _parse_root(text, "MJCF")
    chain = load_closed_chain_mjcf(mjcf)
    root_sites = _root_site_names(root)
    equalities = read_mjcf_equalities(text)
    safe = [q.name for q in equalities if not ({q.site1, q.site2} & root_sites)]
    _, parsed, _ = _parse_with_pinocchio(root, path, "MJCF", keep=safe)
    model = chain.model
    data = model.createData()
    pin.forwardKinematics(model, data, _qpos0(model))

    def points(cm) -> tuple[int, int, np.ndarray, np.ndarray]:
        p1 = (data.oMi[cm.joint1_id] * cm.joint1_placement).translation
        p2 = (data.oMi[cm.joint2_id] * cm.joint2_placement).translation
        return int(cm.joint1_id), int(cm.joint2_id), p1, p2

    theirs = [points(cm) for cm in parsed]
    bad = []
    for lj, cm in zip(chain.loops, chain.constraints):
        j1, j2, p1, p2 = points(cm)
        match = lj.name in safe and any(
            a == j1 and b == j2 and np.max(np.abs(q1 - p1)) <= tol and np.max(np.abs(q2 - p2)) <= tol
            for a, b, q1, q2 in theirs
        )
        if not match:
            bad.append(lj.name)
    return bad
