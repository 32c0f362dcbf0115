"""A small URDF writer for the closed chains of the library (trees with ``<loop_joint>`` cuts).

The document is built as an ``xml.etree`` tree and serialised once; numbers are written with their
shortest round-trip representation, so a URDF read back gives the very same model.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

Vec3 = Sequence[float]


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v: Vec3) -> str:
    return " ".join(_num(x) for x in v)


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation matrix (Pinocchio's ``matrixToRpy``)."""
    r = pin.rpy.matrixToRpy(np.asarray(R, dtype=float))
    return float(r[0]), float(r[1]), float(r[2])


@dataclass(frozen=True)
class Visual:
    """A box or cylinder drawn with a link: ``size`` (x, y, z) [m] for a box, (radius, length) for a
    cylinder (along the visual's z), placed at ``xyz`` with rotation ``R`` in the link frame."""

    kind: str
    size: tuple[float, ...]
    xyz: Vec3 = (0.0, 0.0, 0.0)
    R: np.ndarray | None = None
    rgba: tuple[float, float, float, float] = (0.6, 0.6, 0.65, 1.0)


class UrdfWriter:
    """Collects links, joints, loop joints and transmissions; :meth:`text` gives the URDF."""

    def __init__(self, name: str) -> None:
        self.root = ET.Element("robot", {"name": name})
        self._materials: dict[tuple[float, ...], str] = {}

    def _material(self, rgba: tuple[float, float, float, float]) -> str:
        if rgba not in self._materials:
            name = f"colour{len(self._materials)}"
            self._materials[rgba] = name
            mat = ET.Element("material", {"name": name})
            ET.SubElement(mat, "color", {"rgba": _vec(rgba)})
            self.root.insert(len(self._materials) - 1, mat)
        return self._materials[rgba]

    def link(
        self,
        name: str,
        mass: float = 0.0,
        com: Vec3 = (0.0, 0.0, 0.0),
        inertia: np.ndarray | None = None,
        visuals: Sequence[Visual] = (),
    ) -> None:
        """A link; ``inertia`` (3, 3) [kg m^2] about the centre of mass ``com`` [m], link axes."""
        link = ET.SubElement(self.root, "link", {"name": name})
        if mass > 0.0:
            m3 = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, dtype=float)
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", {"xyz": _vec(com), "rpy": "0 0 0"})
            ET.SubElement(inertial, "mass", {"value": _num(mass)})
            ET.SubElement(
                inertial,
                "inertia",
                {
                    "ixx": _num(m3[0, 0]),
                    "ixy": _num(m3[0, 1]),
                    "ixz": _num(m3[0, 2]),
                    "iyy": _num(m3[1, 1]),
                    "iyz": _num(m3[1, 2]),
                    "izz": _num(m3[2, 2]),
                },
            )
        for i, vis in enumerate(visuals):
            el = ET.SubElement(link, "visual", {"name": f"{name}_visual{i}"})
            rpy = (0.0, 0.0, 0.0) if vis.R is None else rpy_of(vis.R)
            ET.SubElement(el, "origin", {"xyz": _vec(vis.xyz), "rpy": _vec(rpy)})
            geom = ET.SubElement(el, "geometry")
            if vis.kind == "box":
                ET.SubElement(geom, "box", {"size": _vec(vis.size)})
            elif vis.kind == "cylinder":
                ET.SubElement(geom, "cylinder", {"radius": _num(vis.size[0]), "length": _num(vis.size[1])})
            else:
                ET.SubElement(geom, "sphere", {"radius": _num(vis.size[0])})
            ET.SubElement(el, "material", {"name": self._material(vis.rgba)})

    def joint(
        self,
        name: str,
        kind: str,
        parent: str,
        child: str,
        xyz: Vec3 = (0.0, 0.0, 0.0),
        R: np.ndarray | None = None,
        axis: Vec3 | None = None,
        limit: tuple[float, float] | None = None,
    ) -> None:
        """A tree joint: the child frame sits at ``xyz`` with rotation ``R`` in the parent frame (at zero
        joint value); ``axis`` in the joint (child) frame."""
        j = ET.SubElement(self.root, "joint", {"name": name, "type": kind})
        ET.SubElement(j, "parent", {"link": parent})
        ET.SubElement(j, "child", {"link": child})
        rpy = (0.0, 0.0, 0.0) if R is None else rpy_of(R)
        ET.SubElement(j, "origin", {"xyz": _vec(xyz), "rpy": _vec(rpy)})
        if axis is not None:
            ET.SubElement(j, "axis", {"xyz": _vec(axis)})
        if kind in ("revolute", "prismatic"):
            lo, hi = limit if limit is not None else (-1e3, 1e3)
            ET.SubElement(j, "limit", {"lower": _num(lo), "upper": _num(hi), "effort": "1e6", "velocity": "1e3"})

    def loop_joint(
        self,
        name: str,
        kind: str,
        link1: str,
        xyz1: Vec3,
        link2: str,
        xyz2: Vec3,
        rpy1: Vec3 = (0.0, 0.0, 0.0),
        rpy2: Vec3 = (0.0, 0.0, 0.0),
    ) -> None:
        """A cut joint: the frame (``xyz1``, ``rpy1``) of link1 and (``xyz2``, ``rpy2``) of link2, each in its
        link's frame, coincide (their origins for a spherical cut, the whole frames for a fixed one)."""
        lj = ET.SubElement(self.root, "loop_joint", {"name": name, "type": kind})
        ET.SubElement(lj, "link1", {"link": link1, "xyz": _vec(xyz1), "rpy": _vec(rpy1)})
        ET.SubElement(lj, "link2", {"link": link2, "xyz": _vec(xyz2), "rpy": _vec(rpy2)})

    def transmission(self, joint: str) -> None:
        """Mark a joint as actuated."""
        tr = ET.SubElement(self.root, "transmission", {"name": f"{joint}_transmission"})
        ET.SubElement(tr, "type").text = "transmission_interface/SimpleTransmission"
        ET.SubElement(tr, "joint", {"name": joint})

    def text(self) -> str:
        ET.indent(self.root)
        return '<?xml version="1.0"?>\n' + ET.tostring(self.root, encoding="unicode") + "\n"


def bar_inertia(mass: float, length: float, width: float, centroidal: float) -> np.ndarray:
    """Inertia about the centre of mass of a flat bar along x in the x-z plane, (3, 3) [kg m^2]:
    ``centroidal`` about y (the plane's normal, the axis the planar dynamics sees), m w^2 / 12 about x,
    the rest about z (a lamina: Iyy = Ixx + Izz)."""
    ixx = mass * width**2 / 12.0
    return np.diag([ixx, centroidal, max(centroidal - ixx, 0.0)])


def rot_y(angle: float) -> np.ndarray:
    """Rotation about +y by ``angle`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
