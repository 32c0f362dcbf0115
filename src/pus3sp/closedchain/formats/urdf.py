"""Read a closed chain from a URDF: the tree by Pinocchio, the loop closures and actuators from the URDF itself.

Loop closures follow the ``<loop_joint>`` convention (Isaac Sim's URDF importer)::

    <loop_joint name="S_A1" type="spherical">
      <link1 link="rod1_tip" xyz="0 0 0" rpy="0 0 0"/>
      <link2 link="platform_A1" xyz="0 0 0" rpy="0 0 0"/>
    </loop_joint>

``xyz``/``rpy`` place the cut point in the link's frame (URDF conventions: metres, fixed-axis
roll-pitch-yaw). ``type`` is ``spherical`` (the two points coincide), ``fixed`` (the two frames
coincide: a weld), ``revolute`` (a hinge: the points coincide and the two frames may turn about the
axis only) or ``prismatic`` (a slider: the frames keep their orientation and may move along the axis
only); these two need ``<axis xyz="..."/>``, the axis in link1's cut frame (normalized on reading); at the
reference configuration a hinge's two cut frames may differ by a turn about the axis, a slider's by a shift
along it. Actuated joints are those named by ``<transmission><joint name=.../>``.
Pinocchio and yourdfpy ignore both elements; :func:`read_loop_joints` and :func:`read_actuated_joints`
read them with ``xml.etree``. :func:`chain_from_urdf_text` builds the :class:`ClosedChain`
(:func:`pus3sp.closedchain.formats.load_closed_chain` is the entry point for a path or a text).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.assembly import ClosureGap, check_assembled
from pus3sp.closedchain.chain import (
    AXIAL_LOOP_TYPES,
    CLOSURE_TOLERANCE_M,
    SUPPORTED_LOOP_TYPES,
    ClosedChain,
    CutSide,
    LoopJoint,
    check_branch_ends,
    check_inertias,
    rigid_constraint,
)
from pus3sp.closedchain.formats.sniff import parse_root, parse_with_lines
from pus3sp.closedchain.numbers import PLAIN_NUMBER, parse_numbers, plain_number
from pus3sp.errors import InputError, URDFError


def read_text(urdf: str | Path) -> str:
    """The URDF text: ``urdf`` itself when it is XML text (holds a ``<``), else the file it names.

    Raises:
        URDFError: the file cannot be read.
    """
    if isinstance(urdf, Path) or (isinstance(urdf, str) and "<" not in urdf):
        path = Path(urdf)
        try:
            return path.read_text(encoding="utf-8")
        except OSError as exc:
            raise URDFError(f"cannot read URDF file {str(path)!r}: {exc.strerror}") from None
    return urdf


def _triple(elem: ET.Element, attr: str, where: str) -> tuple[float, float, float]:
    vals = parse_numbers(elem.get(attr, "0 0 0"), f"{where}: {attr}", (3,), URDFError)
    return vals[0], vals[1], vals[2]


def _parse_root(urdf_text: str) -> ET.Element:
    return parse_root(urdf_text, "robot", URDFError)


def read_loop_joints(urdf_text: str) -> tuple[LoopJoint, ...]:
    """All ``<loop_joint>`` elements of a URDF, in document order.

    Raises:
        URDFError: unsupported type, missing ``link1``/``link2``, a link not in the URDF, or a
            duplicated name.
    """
    root = _parse_root(urdf_text)
    links = {e.get("name") for e in root.findall("link")}
    loops: list[LoopJoint] = []
    for elem in root.findall("loop_joint"):
        name = elem.get("name")
        where = f"<loop_joint name={name!r}>"
        if not name:
            raise URDFError("a <loop_joint> has no name")
        kind = elem.get("type")
        if kind not in SUPPORTED_LOOP_TYPES:
            raise URDFError(
                f"{where}: type={kind!r} is not supported; supported: {list(SUPPORTED_LOOP_TYPES)} (cut a loop at a "
                "spherical joint, a revolute or prismatic joint as such with an <axis xyz>, or a rigid body as fixed)"
            )
        axis = _loop_axis(elem, kind, where)
        sides = []
        for tag in ("link1", "link2"):
            side = elem.find(tag)
            if side is None or not side.get("link"):
                raise URDFError(f"{where}: missing <{tag} link=...>")
            link = str(side.get("link"))
            if link not in links:
                raise URDFError(f"{where}: <{tag}> names link {link!r}, which is not in the URDF")
            sides.append(CutSide(link, _triple(side, "xyz", where), _triple(side, "rpy", where)))
        if sides[0].link == sides[1].link:
            raise URDFError(f"{where}: link1 and link2 are the same link {sides[0].link!r}")
        if any(lj.name == name for lj in loops):
            raise URDFError(f"{where}: duplicated loop_joint name")
        loops.append(LoopJoint(name, kind, sides[0], sides[1], axis))
    return tuple(loops)


def _loop_axis(elem: ET.Element, kind: str, where: str) -> tuple[float, float, float] | None:
    """The unit axis of a revolute or prismatic ``<loop_joint>`` (its ``<axis xyz>``), None for the others."""
    found = elem.find("axis")
    if kind not in AXIAL_LOOP_TYPES:
        if found is not None:
            raise URDFError(f"{where}: type={kind!r} takes no <axis> (only revolute and prismatic cuts have one)")
        return None
    if found is None or found.get("xyz") is None:
        raise URDFError(f"{where}: a {kind} cut needs <axis xyz='...'/>, its axis in link1's cut frame")
    xyz = np.array(_triple(found, "xyz", where))
    norm = float(np.linalg.norm(xyz))
    if norm < 1e-9:
        raise URDFError(f"{where}: <axis xyz={found.get('xyz')!r}> is not a direction (give a nonzero vector)")
    a = xyz / norm
    return float(a[0]), float(a[1]), float(a[2])


def read_actuated_joints(urdf_text: str) -> tuple[str, ...]:
    """Names of the joints driven by a ``<transmission>``, in document order."""
    root = _parse_root(urdf_text)
    joints = {e.get("name") for e in root.findall("joint")}
    names: list[str] = []
    for tr in root.findall("transmission"):
        for j in tr.findall("joint"):
            name = str(j.get("name"))
            if name not in joints:
                raise URDFError(f"<transmission name={tr.get('name')!r}> names joint {name!r}, not in the URDF")
            if name not in names:
                names.append(name)
    return tuple(names)


def _gap_message(gap: ClosureGap, tolerance: float) -> str:
    lj = gap.loop
    if gap.distance > tolerance:
        return (
            f"<loop_joint name={lj.name!r}>: the cut frames on {lj.side1.link!r} and {lj.side2.link!r} "
            f"are {gap.distance:.3e} m apart at the reference configuration "
            f"(gap {gap.gap.tolist()} m in world axes, tolerance {tolerance:.1e} m)"
        )
    if lj.type == "revolute":
        return (
            f"<loop_joint name={lj.name!r} type='revolute'>: the axes on {lj.side1.link!r} and {lj.side2.link!r} "
            f"are {gap.turn:.3e} rad apart at the reference configuration (a hinge needs them aligned; "
            f"tolerance {tolerance:.1e} rad)"
        )
    return (
        f"<loop_joint name={lj.name!r} type={lj.type!r}>: the cut frames on {lj.side1.link!r} and "
        f"{lj.side2.link!r} are turned {gap.turn:.3e} rad from each other at the reference configuration "
        f"(a {'weld' if lj.type == 'fixed' else 'slider'} needs the frames to coincide in orientation; "
        f"tolerance {tolerance:.1e} rad)"
    )


#: The numeric attributes of a URDF that carry model data: element path under <robot> -> attributes, and how
#: many numbers each holds.
URDF_NUMBERS: dict[str, dict[str, int]] = {
    "link/inertial/mass": {"value": 1},
    "link/inertial/origin": {"xyz": 3, "rpy": 3},
    "link/inertial/inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "joint/origin": {"xyz": 3, "rpy": 3},
    "joint/axis": {"xyz": 3},
    "joint/limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "joint/dynamics": {"damping": 1, "friction": 1},
}


def check_urdf_numbers(text: str, source: str = "URDF") -> None:
    """Read every number of the inertials, joints and limits in Python before Pinocchio sees the file: urdfdom
    drops an inertial it cannot parse (``<mass value="0,6"/>``) with a line on stderr and leaves the link
    massless, and a wrong torque would follow.

    Raises:
        URDFError: a value that is not a plain finite number (or not the count the attribute holds), naming
            the element, the attribute, the value and the line (a negative mass is refused once loaded, naming
            its body).
    """
    root, lines = parse_with_lines(text, source)
    if root.tag != "robot":
        return  # the caller reports the root element
    for path, attrs in URDF_NUMBERS.items():
        for el in root.iterfind(path):
            owner = path.split("/")[0]
            for attr, count in attrs.items():
                value = el.get(attr)
                if value is None:
                    continue
                tokens = value.split()
                if len(tokens) != count or not all(plain_number(t) is not None for t in tokens):
                    raise URDFError(
                        f"{source}, line {lines.get(id(el), '?')}: <{el.tag} {attr}={value!r}> (in a <{owner}>): "
                        f"expected {count} number(s), each {PLAIN_NUMBER}"
                    )


def check_no_mimic(text: str, source: str = "URDF") -> None:
    """Refuse a ``<mimic>`` joint: Pinocchio's URDF parser would make it an independent joint (the coupling
    q = multiplier q_other + offset is not a closed-chain cut), so the coupling would be dropped.

    Raises:
        URDFError: naming the joint, the joint it mimics, the file and the line.
    """
    root, lines = parse_with_lines(text, source)
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None:
            raise URDFError(
                f"{source}, line {lines.get(id(mimic), '?')}: joint {joint.get('name')!r} mimics joint "
                f"{mimic.get('joint')!r}: joint couplings (<mimic>) are not supported (pus3sp would treat the joint "
                "as independent); model the coupling as a mechanism, or remove the <mimic> and drive both joints"
            )


def chain_from_urdf_text(
    text: str, *, reference_q: np.ndarray | None = None, tolerance: float = CLOSURE_TOLERANCE_M
) -> ClosedChain:
    """The closed chain a URDF text describes (its tree, ``<loop_joint>`` cuts and ``<transmission>`` actuators).

    Args:
        text: the URDF XML text.
        reference_q: configuration at which the cut frames must coincide, shape (nq,);
            default ``pin.neutral(model)`` (the URDF's zero: an assembled pose by convention).
        tolerance: largest accepted gap between the two sides of a cut at ``reference_q`` [m]
            (and angle [rad] for a weld).

    Raises:
        URDFError: malformed URDF, a closure naming a missing link, an unsupported loop type,
            cut frames that do not coincide at the reference configuration, or no closure.
        InputError: ``reference_q`` of the wrong shape.
    """
    loops = read_loop_joints(text)
    actuated = read_actuated_joints(text)
    check_urdf_numbers(text)
    check_no_mimic(text)
    try:
        model = pin.buildModelFromXML(text)
    except (ValueError, RuntimeError) as exc:
        raise URDFError(f"Pinocchio cannot build a model from this URDF: {exc}") from None
    if not model.check(model.createData()):
        raise URDFError("Pinocchio's model.check failed (joint order is not depth-first)")
    try:
        visual = pin.buildGeomFromUrdfString(model, text, pin.VISUAL)
    except (ValueError, RuntimeError) as exc:
        raise URDFError(f"cannot read the visual geometry: {exc}") from None
    if not loops:
        raise URDFError("the URDF declares no <loop_joint>: it is a plain tree, not a closed chain")
    check_inertias(model)

    constraints = [rigid_constraint(model, lj, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED) for lj in loops]

    q_ref = pin.neutral(model) if reference_q is None else np.asarray(reference_q, dtype=float)
    if q_ref.shape != (model.nq,):
        raise InputError(f"reference_q has shape {q_ref.shape}, expected ({model.nq},)")
    check_assembled(model, loops, constraints, q_ref, tolerance, describe=_gap_message)
    for name in actuated:
        jid = model.getJointId(name) if model.existJointName(name) else 0
        if jid == 0:  # a fixed joint: merged away by Pinocchio
            raise URDFError(f"<transmission> names joint {name!r}, which is fixed: an actuated joint must move")
    check_branch_ends(model, constraints, actuated)
    return ClosedChain(model, visual, loops, tuple(constraints), actuated, text)
