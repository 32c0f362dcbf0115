"""Read MJCF (MuJoCo's XML format) as a :class:`~pus3sp.closedchain.chain.ClosedChain`: :func:`load_closed_chain_mjcf`.

The tree is built by Pinocchio's parser (``pin.buildModelAndLegacyConstraintsFromMJCF``); the loops
are read from ``<equality>``: ``connect`` and ``weld``, with sites or with bodies and an anchor,
with MuJoCo's semantics (for bodies, the second body's point, or the weld's relative pose, is the
one at the model's reference pose ``qpos0``). Pinocchio 4.1's parser is wrong in two cases that the
reader guards (see :func:`parser_constraint_mismatches`): a ``connect`` anchored on a body without a
joint is placed at the parent joint's origin, and a site on the root body is dropped; the loops are
therefore built from the parsed model's body and site frames, which are right. What the parser
cannot represent is refused with a :class:`~pus3sp.errors.ModelError` naming it: several root
bodies, a root body not at the origin (Pinocchio ignores its pose), a malformed number (Pinocchio
reads it as 0), equality types other than connect/weld/joint locks, actuators on anything but a
joint. ``<joint>`` equalities that hold a joint at a constant are locks: a :class:`ClosedChain` has
no place for them (pus3sp's dynamics lock a joint by its configuration), :func:`mjcf_joint_locks`
lists them. Actuated joints are those named by an ``<actuator>`` element's ``joint`` (any nonzero
``gear``: pus3sp reports the joint's generalized force). Bodies take their inertia from their geoms where
MuJoCo does, computed as MuJoCo does (:mod:`pus3sp.closedchain.formats.mjcf_geom`, written into the copy
Pinocchio reads); negative masses are refused; gravity is ``<option gravity>``, zero under
``<flag gravity="disable">``.

The writer is :mod:`pus3sp.closedchain.formats.mjcf_write`.
"""

from __future__ import annotations

import copy
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.assembly import ClosureGap, check_assembled
from pus3sp.closedchain.chain import (
    CLOSURE_TOLERANCE_M,
    ClosedChain,
    CutSide,
    LoopJoint,
    check_branch_ends,
    check_inertias,
)
from pus3sp.closedchain.formats.mjcf_common import CONTACT_OF_EQUALITY, LOOP_TYPE_OF_CONTACT
from pus3sp.closedchain.formats.mjcf_geom import (
    default_classes,
    element_pose,
    floats_of,
    resolved,
    write_geom_inertias,
)
from pus3sp.closedchain.formats.sniff import parse_root, xml_root_tag
from pus3sp.closedchain.numbers import PLAIN_NUMBER, plain_number
from pus3sp.errors import ModelError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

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
    "settotalmass": (1,),
    "inertiagrouprange": (2,),
    "group": (1,),
}


def is_mjcf_text(text: str) -> bool:
    """True when ``text`` is an XML document whose root element is ``<mujoco>``."""
    return xml_root_tag(text) == "mujoco"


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
            if e.tag == "flag":  # <option><flag gravity="enable|disable"/>
                continue
            tokens = value.split()
            numbers = [plain_number(t) for t in tokens]
            if not numbers or any(x is None for x in numbers):
                raise ModelError(
                    f"{source}: {_element_label(e)} {attr}={value!r} is not a list of numbers, each {PLAIN_NUMBER}"
                )
            if counts is not None and len(numbers) not in counts:
                raise ModelError(
                    f"{source}: {_element_label(e)} {attr}={value!r} has {len(numbers)} numbers, expected "
                    + " or ".join(str(c) for c in counts)
                )


def _parse_root(text: str, source: str) -> ET.Element:
    return parse_root(text, "mujoco", ModelError, source)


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
                rp = floats_of(e, "relpose", ())
                if any(x != 0.0 for x in rp[3:]):
                    relpose = rp
            body2 = e.get("body2")
            anchor = floats_of(e, "anchor", (0.0, 0.0, 0.0))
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
    poly = floats_of(e, "polycoef", (0.0, 1.0, 0.0, 0.0, 0.0))
    if e.get("joint2") is not None or not e.get("joint1") or any(c != 0.0 for c in poly[1:]):
        which = f"joint {e.get('joint1')!r}" + (f" to joint {e.get('joint2')!r}" if e.get("joint2") else "")
        raise ModelError(
            f"{source}: {_element_label(e)} couples {which} (polycoef={e.get('polycoef', '0 1 0 0 0')!r}): joint "
            "couplings are not supported; only joint equalities that hold one joint at a constant (joint1 only, "
            'polycoef="c 0 0 0 0") are'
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

    A motor's ``gear`` g (its first number; MuJoCo uses no other for a joint) scales its force onto the
    joint: MuJoCo's joint force is g times the actuator's force. pus3sp reports the joint's generalized
    force [N or N m]; the actuator's own force is that divided by g.

    Raises:
        ModelError: an actuator with a tendon, site or body transmission (not a joint), or a gear of 0
            (the actuator drives nothing).
    """
    root = _parse_root(text, source)
    classes = default_classes(root)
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
            gear = floats_of(resolved(e, "main", classes), "gear", (1.0,))
            if gear[0] == 0.0:
                raise ModelError(
                    f"{source}: actuator {_element_label(e)} on joint {joint!r} has gear {gear[0]!r}: it drives "
                    "nothing (give a nonzero gear, or leave the joint unactuated)"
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
    for e in wb.iter() if wb is not None else ():
        if e.tag in ("frame", "replicate", "attach"):
            raise ModelError(
                f"{source}: {_element_label(e)} in <worldbody> is not supported (Pinocchio's parser and pus3sp's "
                "inertias from geoms read bodies, joints, geoms and sites only): write its bodies out"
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
    """``<option gravity>`` [m/s^2] in world axes (MuJoCo's default 0 0 -9.81), zero where
    ``<option><flag gravity="disable"/>`` turns it off."""
    opt = root.find("option")
    if opt is None:
        return np.array((0.0, 0.0, -9.81))
    flag = opt.find("flag")
    if flag is not None and flag.get("gravity") == "disable":
        return np.zeros(3)
    return np.array(floats_of(opt, "gravity", (0.0, 0.0, -9.81)))


def _check_masses(root: ET.Element, source: str) -> None:
    """No negative mass, density or principal moment (Pinocchio's parser would take the absolute value or
    0), and no compiler setting that rescales or bounds the inertias."""
    for e in root.iter():
        if e.tag not in ("inertial", "geom"):
            continue
        for attr in ("mass", "density", "diaginertia"):
            if any(v < 0.0 for v in floats_of(e, attr, ())):
                raise ModelError(
                    f"{source}: {_element_label(e)} {attr}={e.get(attr)!r} is negative: a mass, density or "
                    "principal moment of inertia must be >= 0"
                )
    comp = root.find("compiler")
    if comp is None:
        return
    for attr in ("settotalmass", "boundmass", "boundinertia"):
        value = floats_of(comp, attr, ())
        if value and value[0] > 0.0:
            raise ModelError(
                f"{source}: <compiler {attr}={comp.get(attr)!r}> rescales or bounds the inertias: not supported "
                "(write the inertias themselves)"
            )
    if comp.get("balanceinertia") == "true":
        raise ModelError(f"{source}: <compiler balanceinertia='true'> changes the inertias: not supported")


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
    write_geom_inertias(doc, source)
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
            return element_pose(s, root.find("compiler"))
    return None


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

    The constraints follow :mod:`pus3sp.closedchain.chain`'s convention: ``RigidConstraintModel``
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
    _check_masses(root, source)
    equalities = read_mjcf_equalities(text, source)
    actuated = read_mjcf_actuated_joints(text, source)
    model, _, visual = _parse_with_pinocchio(root, path, source)
    model.gravity = pin.Motion(_gravity(root), np.zeros(3))
    if not model.check(model.createData()):
        raise ModelError(f"{source}: Pinocchio's model.check failed (joint order is not depth-first)")
    check_inertias(model)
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

    def describe(gap: ClosureGap, tol: float) -> str:
        return (
            f"{source}: equality {gap.loop.name!r}: its two frames are {gap.distance:.3e} m (and {gap.turn:.3e} rad) "
            f"apart at the reference configuration (tolerance {tol:.1e})"
        )

    check_assembled(model, loops, constraints, q_ref, tolerance, describe=describe)
    try:
        check_branch_ends(model, constraints, actuated)
    except ModelError as exc:
        raise ModelError(f"{source}: {exc}") from None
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
