"""Read the loop closures and the actuators declared in a URDF.

Loop closures follow the ``<loop_joint>`` convention (Isaac Sim's URDF importer)::

    <loop_joint name="S_A1" type="spherical">
      <link1 link="rod1_tip" xyz="0 0 0" rpy="0 0 0"/>
      <link2 link="platform_A1" xyz="0 0 0" rpy="0 0 0"/>
    </loop_joint>

``xyz``/``rpy`` place the cut point in the link's frame (URDF conventions: metres, fixed-axis
roll-pitch-yaw). ``type`` is ``spherical`` (the two points coincide) or ``fixed`` (the two frames
coincide: a weld). Actuated joints are those named by ``<transmission><joint name=.../>``.
Pinocchio and yourdfpy ignore both elements; this module reads them with ``xml.etree``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from pus3sp.errors import URDFError

SUPPORTED_LOOP_TYPES = ("spherical", "fixed")
#: Constraint rows of each supported cut type: a point (3) or a weld (6).
LOOP_ROWS = {"spherical": 3, "fixed": 6}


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


def _triple(elem: ET.Element, attr: str, where: str) -> tuple[float, float, float]:
    text = elem.get(attr, "0 0 0")
    try:
        vals = tuple(float(x) for x in text.split())
    except ValueError:
        raise URDFError(f"{where}: {attr}={text!r} is not three numbers") from None
    if len(vals) != 3 or not np.all(np.isfinite(vals)):
        raise URDFError(f"{where}: {attr}={text!r} must be three finite numbers")
    return vals[0], vals[1], vals[2]


def _parse_root(urdf_text: str) -> ET.Element:
    try:
        root = ET.fromstring(urdf_text)
    except ET.ParseError as exc:
        raise URDFError(f"not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise URDFError(f"root element is <{root.tag}>, expected <robot>")
    return root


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
                "spherical joint, a planar loop's revolute joint as spherical, or a rigid body as fixed)"
            )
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
        loops.append(LoopJoint(name, kind, sides[0], sides[1]))
    return tuple(loops)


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
