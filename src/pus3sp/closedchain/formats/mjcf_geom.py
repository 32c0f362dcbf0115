"""MJCF geometry as MuJoCo compiles it: element poses, default classes, and body inertias taken from the geoms.

MuJoCo gives a body the mass and inertia of its geoms where ``<compiler inertiafromgeom>`` says so
(``auto``, the default: bodies without ``<inertial>``; ``true``: every body, its ``<inertial>`` ignored;
``false``: never). Pinocchio 4.1's parser does it too, but gives a mesh geom 1 kg and a unit inertia and
ignores ``inertiagrouprange``; :func:`geom_inertias` computes the inertias as MuJoCo does, so that the
reader can write them into the document as ``<inertial>`` elements before Pinocchio reads it.

Each geom's mass is its ``mass`` attribute, else ``density`` (default 1000 kg/m^3) times its volume;
its inertia about its centre (MuJoCo's formulas, half sizes ``a, b, c``, radius ``r``, half length
``h``, H = 2 h): box m (b² + c²)/3 ...; sphere 2/5 m r²; ellipsoid m (b² + c²)/5 ...; cylinder
m (3 r² + H²)/12 across and m r²/2 along its axis; capsule its cylinder plus two hemispheres (mass
fraction 4 r / (4 r + 3 H)), each m_s (2 r²/5 + H²/4 + 3 H r/8) across and 2/5 m_s r² along. A geom
with ``fromto`` lies along the segment (centre at its middle, half length half of it, z axis along it
by the shortest rotation from z, MuJoCo's ``mjuu_z2quat``; a box's or an ellipsoid's half sizes across it
are both its first size). The body's inertia is the sum of its geoms'
(those whose ``group`` is in ``inertiagrouprange``, default 0..5) about the body frame. Geoms of other
types (mesh, height field, SDF, plane) and shell inertias are refused, naming the body and the geom.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.errors import ModelError

#: MuJoCo's default geom density [kg/m^3].
DEFAULT_DENSITY = 1000.0
#: MuJoCo's default ``inertiagrouprange``.
DEFAULT_GROUP_RANGE = (0, 5)
#: The geom types whose inertia MuJoCo computes from their size, and pus3sp with it.
PRIMITIVE_GEOMS = ("sphere", "capsule", "ellipsoid", "cylinder", "box")


def floats_of(e: ET.Element | dict[str, str], attr: str, default: Sequence[float]) -> tuple[float, ...]:
    """The numbers of attribute ``attr`` (already checked as numbers by the reader), or ``default``."""
    value = e.get(attr)
    return tuple(float(x) for x in value.split()) if value is not None else tuple(default)


def element_pose(e: ET.Element | dict[str, str], compiler: ET.Element | None) -> pin.SE3:
    """``pos`` and orientation (``quat``, ``axisangle``, ``euler``, ``xyaxes``, ``zaxis``) of an MJCF element,
    in its parent's frame, with the compiler's ``angle`` unit (default degrees) and ``eulerseq``."""
    degrees = compiler is None or compiler.get("angle", "degree") != "radian"
    scale = math.pi / 180.0 if degrees else 1.0
    seq = (compiler.get("eulerseq", "xyz") if compiler is not None else "xyz") or "xyz"
    p = np.array(floats_of(e, "pos", (0.0, 0.0, 0.0)))
    R = np.eye(3)
    if e.get("quat") is not None:
        w, x, y, z = floats_of(e, "quat", ())
        R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    elif e.get("axisangle") is not None:
        ax = floats_of(e, "axisangle", ())
        axis = np.array(ax[:3]) / np.linalg.norm(ax[:3])
        R = pin.AngleAxis(ax[3] * scale, axis).toRotationMatrix()
    elif e.get("euler") is not None:
        angles = floats_of(e, "euler", ())
        unit = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
        for axis_name, angle in zip(seq, angles):
            Ri = pin.AngleAxis(angle * scale, unit[axis_name.lower()]).toRotationMatrix()
            R = R @ Ri if axis_name.islower() else Ri @ R
    elif e.get("xyaxes") is not None:
        xy = np.array(floats_of(e, "xyaxes", ()))
        xa = xy[:3] / np.linalg.norm(xy[:3])
        ya = xy[3:] - xa * (xa @ xy[3:])
        ya /= np.linalg.norm(ya)
        R = np.column_stack([xa, ya, np.cross(xa, ya)])
    elif e.get("zaxis") is not None:
        za = np.array(floats_of(e, "zaxis", ()))
        R = z_to(za)
    return pin.SE3(R, p)


def z_to(v: np.ndarray) -> np.ndarray:
    """The shortest rotation taking +z to the direction of ``v`` (MuJoCo's ``mjuu_z2quat``: about x for -z)."""
    axis = np.cross([0.0, 0.0, 1.0], v)
    s = float(np.linalg.norm(axis))
    angle = math.atan2(s, float(v[2]))
    axis = np.array([1.0, 0.0, 0.0]) if s < 1e-10 else axis / s
    return np.asarray(pin.AngleAxis(angle, axis).toRotationMatrix())


def default_classes(root: ET.Element) -> dict[str, dict[str, dict[str, str]]]:
    """Each default class's resolved attributes, by element tag: class -> tag -> attributes (``main`` is the
    top-level ``<default>``; a nested class inherits from its parent)."""
    out: dict[str, dict[str, dict[str, str]]] = {}

    def walk(d: ET.Element, inherited: dict[str, dict[str, str]]) -> None:
        mine = {tag: dict(attrs) for tag, attrs in inherited.items()}
        for child in d:
            if isinstance(child.tag, str) and child.tag != "default":
                mine[child.tag] = {**mine.get(child.tag, {}), **child.attrib}
        out[d.get("class", "main")] = mine
        for child in d.findall("default"):
            walk(child, mine)

    for d in root.findall("default"):
        walk(d, {})
    return out


def resolved(e: ET.Element, cls: str, classes: dict[str, dict[str, dict[str, str]]]) -> dict[str, str]:
    """The attributes of element ``e`` with its class's defaults (its ``class``, else ``cls``, the body's
    ``childclass``)."""
    name = e.get("class", cls)
    return {**classes.get(name, {}).get(str(e.tag), {}), **e.attrib}


@dataclass(frozen=True)
class GeomInertia:
    """The inertia MuJoCo gives a body from its geoms.

    Attributes:
        body: the ``<body>`` element; mass [kg]; com: its centre of mass in the body frame [m];
        inertia: its inertia about the centre of mass in body axes [kg m^2] (3, 3).
    """

    body: ET.Element
    mass: float
    com: np.ndarray
    inertia: np.ndarray


def _label(e: ET.Element | dict[str, str], tag: str) -> str:
    return f"<{tag}" + (f" name={e.get('name')!r}" if e.get("name") else "") + ">"


def _geom_inertia(g: dict[str, str], body: str, source: str) -> tuple[float, np.ndarray, pin.SE3 | None]:
    """(mass, inertia about its centre in its own axes, its pose when ``fromto`` sets it) of one geom."""
    kind = g.get("type", "sphere")
    where = f"{source}: body {body!r} takes its inertia from its geoms (<compiler inertiafromgeom>), and its geom"
    if kind not in PRIMITIVE_GEOMS:
        raise ModelError(
            f"{where} {_label(g, 'geom')} is of type {kind!r}: pus3sp computes the inertia of {list(PRIMITIVE_GEOMS)} "
            "geoms only; give the body an <inertial> (and inertiafromgeom='auto' or 'false')"
        )
    if g.get("mesh") is not None or g.get("shellinertia", "false") == "true":
        what = "is fitted to a mesh" if g.get("mesh") is not None else "has shellinertia='true'"
        raise ModelError(f"{where} {_label(g, 'geom')} {what}: not supported; give the body an <inertial>")
    size = [*floats_of(g, "size", (0.0, 0.0, 0.0)), 0.0, 0.0, 0.0]
    pose = None
    if g.get("fromto") is not None:
        ft = np.array(floats_of(g, "fromto", ()))
        v = ft[3:] - ft[:3]
        half = 0.5 * float(np.linalg.norm(v))
        pose = pin.SE3(z_to(v), 0.5 * (ft[:3] + ft[3:]))
        if kind in ("box", "ellipsoid"):  # MuJoCo: size[0] is both half sizes across the segment
            size[1], size[2] = size[0], half
        else:
            size[1] = half
    a, b, c = size[0], size[1], size[2]
    r, h = size[0], size[1]
    H = 2.0 * h
    volume = {
        "sphere": 4.0 / 3.0 * math.pi * r**3,
        "capsule": math.pi * r**2 * H + 4.0 / 3.0 * math.pi * r**3,
        "cylinder": math.pi * r**2 * H,
        "ellipsoid": 4.0 / 3.0 * math.pi * a * b * c,
        "box": 8.0 * a * b * c,
    }[kind]
    mass = float(g["mass"]) if g.get("mass") is not None else float(g.get("density", DEFAULT_DENSITY)) * volume
    if kind == "sphere":
        moments = [0.4 * mass * r**2] * 3
    elif kind == "box":
        moments = [mass * (b**2 + c**2) / 3.0, mass * (a**2 + c**2) / 3.0, mass * (a**2 + b**2) / 3.0]
    elif kind == "ellipsoid":
        moments = [mass * (b**2 + c**2) / 5.0, mass * (a**2 + c**2) / 5.0, mass * (a**2 + b**2) / 5.0]
    elif kind == "cylinder":
        across = mass * (3.0 * r**2 + H**2) / 12.0
        moments = [across, across, mass * r**2 / 2.0]
    else:  # capsule
        sphere = mass * 4.0 * r / (4.0 * r + 3.0 * H)
        cyl = mass - sphere
        across = cyl * (3.0 * r**2 + H**2) / 12.0 + sphere * (2.0 * r**2 / 5.0 + H**2 / 4.0 + 3.0 * H * r / 8.0)
        moments = [across, across, cyl * r**2 / 2.0 + sphere * r**2 * 2.0 / 5.0]
    return mass, np.diag(moments), pose


def geom_inertias(root: ET.Element, source: str = "MJCF") -> list[GeomInertia]:
    """The bodies whose inertia MuJoCo takes from their geoms, with that inertia (module docstring), and
    (with ``inertiafromgeom="false"``) the bodies without ``<inertial>``, massless.

    Raises:
        ModelError: a geom of a type whose inertia is not computed here, or an unknown ``inertiafromgeom``.
    """
    comp = root.find("compiler")
    mode = comp.get("inertiafromgeom", "auto") if comp is not None else "auto"
    if mode not in ("auto", "true", "false"):
        raise ModelError(f"{source}: <compiler inertiafromgeom={mode!r}>: expected 'auto', 'true' or 'false'")
    lo, hi = (int(x) for x in floats_of(comp if comp is not None else {}, "inertiagrouprange", DEFAULT_GROUP_RANGE))
    classes = default_classes(root)
    out: list[GeomInertia] = []

    def walk(body: ET.Element, cls: str) -> None:
        cls = body.get("childclass", cls)
        mass, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
        if mode == "true" or (mode == "auto" and body.find("inertial") is None):
            parts = []
            for ge in body.findall("geom"):
                g = resolved(ge, cls, classes)
                if not lo <= int(float(g.get("group", "0"))) <= hi:
                    continue
                m, Ic, fromto_pose = _geom_inertia(g, str(body.get("name")), source)
                M = fromto_pose if fromto_pose is not None else element_pose(g, comp)
                parts.append((m, M.translation, M.rotation @ Ic @ M.rotation.T))
                mass += m
                first += m * M.translation
            com = first / mass if mass > 0.0 else np.zeros(3)
            for m, p, Ib in parts:
                d = p - com
                second += Ib + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
            out.append(GeomInertia(body, mass, com, 0.5 * (second + second.T)))
        elif body.find("inertial") is None:  # inertiafromgeom="false": massless
            out.append(GeomInertia(body, 0.0, np.zeros(3), np.zeros((3, 3))))
        for child in body.findall("body"):
            walk(child, cls)

    wb = root.find("worldbody")
    for b in wb.findall("body") if wb is not None else ():
        walk(b, "main")
    return out


def write_geom_inertias(doc: ET.Element, source: str = "MJCF") -> None:
    """Give every body whose inertia MuJoCo takes from its geoms (or, with ``inertiafromgeom="false"``, leaves
    massless) that inertia as an ``<inertial>`` element: every body then has one, and Pinocchio's parser reads
    the inertias MuJoCo computes (it would give a mesh 1 kg, and refuses a body without ``<inertial>`` under
    ``inertiafromgeom="false"``)."""
    for gi in geom_inertias(doc, source):
        for old in gi.body.findall("inertial"):
            gi.body.remove(old)
        Ic = gi.inertia
        full = [Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]]
        attrs = {
            "pos": " ".join(repr(float(x)) for x in gi.com),
            "mass": repr(float(gi.mass)),
            "fullinertia": " ".join(repr(float(x)) for x in full),
        }
        gi.body.insert(0, ET.Element("inertial", attrs))
    comp = doc.find("compiler")
    if comp is None:
        comp = ET.Element("compiler")
        doc.insert(0, comp)
    comp.set("inertiafromgeom", "auto")
