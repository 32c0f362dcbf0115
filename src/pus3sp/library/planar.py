"""Planar linkages as closed chains: the four-bar (one actuated crank) and the five-bar (two cranks).

Both move in the vertical x-z plane of {world} (gravity along -z acts in the plane). A planar angle
is measured from +x towards +z; every joint axis is (0, -1, 0), so a positive joint value turns its
child counterclockwise in that view and a positive joint torque [N m] is counterclockwise. Link
frames have x along the link and y normal to the plane. Every loop is cut at a revolute joint by a
``spherical`` ``<loop_joint>``: a point constraint, exact for a planar mechanism, whose out-of-plane
force component (along y) no motion determines (it is reported as undetermined).

At zero joint values every linkage is in its *assembly pose* (the pose its parameters give); a joint
value is the change of its relative angle from that pose [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.errors import ParameterError
from pus3sp.library.urdf import UrdfWriter, Visual, bar_inertia, rot_y

AXIS = (0.0, -1.0, 0.0)
GROUND_RGBA = (0.35, 0.35, 0.38, 1.0)
LINK_RGBA = ((0.85, 0.35, 0.1, 1.0), (0.15, 0.45, 0.85, 1.0), (0.2, 0.65, 0.3, 1.0), (0.75, 0.2, 0.6, 1.0))


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f"{name} = {value!r} must be a positive finite number")


def _check_common(ground: float, width: float, branch: int, g: float) -> None:
    """The parameters every planar linkage has."""
    _positive("ground", ground)
    _positive("width", width)
    if branch not in (1, -1):
        raise ParameterError(f"branch = {branch!r} must be +1 or -1")
    if not (math.isfinite(g) and g >= 0.0):
        raise ParameterError(f"g = {g!r} must be a finite number >= 0")


def _circle_intersection(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float, branch: int, what: str) -> np.ndarray:
    """The intersection of circles (c1, r1), (c2, r2) in the plane lying to the left of c1 -> c2 for
    branch = +1 (to the right for -1)."""
    d = c2 - c1
    dist = float(np.hypot(*d))
    if not abs(r1 - r2) < dist < r1 + r2:
        raise ParameterError(
            f"{what}: no assembly (circles of radii {r1} and {r2} m whose centres are {dist:.6g} m apart do not cross)"
        )
    along = (dist**2 + r1**2 - r2**2) / (2.0 * dist)
    h = math.sqrt(max(r1**2 - along**2, 0.0))
    u = d / dist
    normal = np.array([-u[1], u[0]])
    return c1 + along * u + branch * h * normal


def _angle(v: np.ndarray) -> float:
    return float(math.atan2(v[1], v[0]))


@dataclass(frozen=True)
class Link:
    """A planar link: ``length`` [m] between its joints, ``mass`` [kg], its centre of mass ``com`` [m]
    from the proximal joint along the link, and its centroidal moment of inertia about the plane's
    normal ``inertia`` [kg m^2] (default: a uniform slender bar, m L^2 / 12, centre of mass mid-way)."""

    length: float
    mass: float
    com: float | None = None
    inertia: float | None = None

    def __post_init__(self) -> None:
        _positive("length", self.length)
        _positive("mass", self.mass)
        if self.com is None:
            object.__setattr__(self, "com", 0.5 * self.length)
        if self.inertia is None:
            object.__setattr__(self, "inertia", self.mass * self.length**2 / 12.0)
        _positive("inertia", float(self.inertia))  # type: ignore[arg-type]

    @property
    def r(self) -> float:
        return float(self.com)  # type: ignore[arg-type]

    @property
    def I(self) -> float:  # noqa: E743 - the usual symbol
        return float(self.inertia)  # type: ignore[arg-type]


def _bar(w: UrdfWriter, name: str, link: Link, width: float, rgba: tuple[float, float, float, float]) -> None:
    w.link(
        name,
        mass=link.mass,
        com=(link.r, 0.0, 0.0),
        inertia=bar_inertia(link.mass, link.length, width, link.I),
        visuals=[
            Visual("box", (link.length, width, width), (0.5 * link.length, 0.0, 0.0), rgba=rgba),
            Visual("cylinder", (0.7 * width, 1.6 * width), (0.0, 0.0, 0.0), R=_Y_CYLINDER, rgba=(0.2, 0.2, 0.2, 1.0)),
        ],
    )


_Y_CYLINDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # cylinder axis z -> link y


def _planar_rotation(angle: float) -> np.ndarray:
    """The frame of a link at planar angle ``angle`` (x along the link, y the plane's normal)."""
    return rot_y(-angle)


# ------------------------------------------------------------------------------------------------
# Four-bar
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FourBarParams:
    """A planar four-bar linkage A-B-C-D with the crank AB actuated.

    Attributes:
        ground: |AD| [m]; A is the origin, D = (ground, 0, 0).
        crank, coupler, rocker: the links AB, BC, DC (:class:`Link`).
        crank_angle: the crank's planar angle at the assembly pose [rad].
        branch: +1: C to the left of B -> D (the "open" assembly when C is above); -1: the other.
        width: thickness of the bars (visuals, out-of-plane inertia) [m].
        g: gravity along -z [m/s^2].
    """

    ground: float = 0.40
    crank: Link = field(default_factory=lambda: Link(0.12, 0.5))
    coupler: Link = field(default_factory=lambda: Link(0.42, 1.0))
    rocker: Link = field(default_factory=lambda: Link(0.30, 0.8))
    crank_angle: float = math.pi / 3
    branch: int = 1
    width: float = 0.02
    g: float = 9.81

    def __post_init__(self) -> None:
        _check_common(self.ground, self.width, self.branch, self.g)
        self.assembly()

    def assembly(self) -> tuple[float, float, float]:
        """Planar angles (crank, coupler, rocker) [rad] of the assembly pose.

        Raises:
            ParameterError: the links cannot be assembled at ``crank_angle``.
        """
        t2 = self.crank_angle
        B = self.crank.length * np.array([math.cos(t2), math.sin(t2)])
        D = np.array([self.ground, 0.0])
        C = _circle_intersection(B, self.coupler.length, D, self.rocker.length, self.branch, "four-bar")
        return t2, _angle(C - B), _angle(C - D)


def fourbar_urdf(p: FourBarParams, name: str = "fourbar") -> str:
    """URDF of the four-bar: joints ``crank`` (A, actuated), ``coupler`` (B), ``rocker`` (D); the revolute
    joint at C is cut (``<loop_joint name="C" type="spherical">``)."""
    t2, t3, t4 = p.assembly()
    w = UrdfWriter(name)
    w.link(
        "ground", visuals=[Visual("box", (p.ground, p.width, p.width), (0.5 * p.ground, 0.0, 0.0), rgba=GROUND_RGBA)]
    )
    _bar(w, "crank_link", p.crank, p.width, LINK_RGBA[0])
    _bar(w, "coupler_link", p.coupler, p.width, LINK_RGBA[1])
    _bar(w, "rocker_link", p.rocker, p.width, LINK_RGBA[2])
    w.joint("crank", "revolute", "ground", "crank_link", (0.0, 0.0, 0.0), _planar_rotation(t2), AXIS)
    w.joint(
        "coupler", "revolute", "crank_link", "coupler_link", (p.crank.length, 0.0, 0.0), _planar_rotation(t3 - t2), AXIS
    )
    w.joint("rocker", "revolute", "ground", "rocker_link", (p.ground, 0.0, 0.0), _planar_rotation(t4), AXIS)
    w.loop_joint(
        "C", "spherical", "coupler_link", (p.coupler.length, 0.0, 0.0), "rocker_link", (p.rocker.length, 0.0, 0.0)
    )
    w.transmission("crank")
    return w.text()


# ------------------------------------------------------------------------------------------------
# Five-bar
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FiveBarParams:
    """A planar five-bar linkage A1-B1-P-B2-A2 with both cranks A1B1 and A2B2 actuated.

    Attributes:
        ground: |A1A2| [m]; A1 is the origin, A2 = (ground, 0, 0).
        crank1, crank2: A1B1 and A2B2; distal1, distal2: B1P and B2P (:class:`Link`).
        crank_angles: the cranks' planar angles at the assembly pose [rad].
        branch: +1: P to the left of B1 -> B2 (above, for the defaults); -1: the other.
        width, g: as for :class:`FourBarParams`.
    """

    ground: float = 0.20
    crank1: Link = field(default_factory=lambda: Link(0.25, 0.4))
    crank2: Link = field(default_factory=lambda: Link(0.25, 0.4))
    distal1: Link = field(default_factory=lambda: Link(0.35, 0.5))
    distal2: Link = field(default_factory=lambda: Link(0.35, 0.5))
    crank_angles: tuple[float, float] = (math.radians(110.0), math.radians(70.0))
    branch: int = 1
    width: float = 0.02
    g: float = 9.81

    def __post_init__(self) -> None:
        _check_common(self.ground, self.width, self.branch, self.g)
        object.__setattr__(self, "crank_angles", tuple(float(a) for a in self.crank_angles))
        self.assembly()

    def assembly(self) -> tuple[float, float, float, float]:
        """Planar angles (crank1, distal1, crank2, distal2) [rad] of the assembly pose.

        Raises:
            ParameterError: the links cannot be assembled at ``crank_angles``.
        """
        t1, t2 = self.crank_angles
        B1 = self.crank1.length * np.array([math.cos(t1), math.sin(t1)])
        B2 = np.array([self.ground, 0.0]) + self.crank2.length * np.array([math.cos(t2), math.sin(t2)])
        P = _circle_intersection(B1, self.distal1.length, B2, self.distal2.length, self.branch, "five-bar")
        return t1, _angle(P - B1), t2, _angle(P - B2)


def fivebar_urdf(p: FiveBarParams, name: str = "fivebar") -> str:
    """URDF of the five-bar: joints ``crank1`` (A1), ``distal1`` (B1), ``crank2`` (A2), ``distal2`` (B2);
    the revolute joint at P is cut (``<loop_joint name="P" type="spherical">``); both cranks actuated."""
    t1, t3, t2, t4 = p.assembly()
    w = UrdfWriter(name)
    w.link(
        "ground", visuals=[Visual("box", (p.ground, p.width, p.width), (0.5 * p.ground, 0.0, 0.0), rgba=GROUND_RGBA)]
    )
    for i, (crank, distal, t_c, t_d, x) in enumerate(
        ((p.crank1, p.distal1, t1, t3, 0.0), (p.crank2, p.distal2, t2, t4, p.ground)), start=1
    ):
        _bar(w, f"crank{i}_link", crank, p.width, LINK_RGBA[2 * i - 2])
        _bar(w, f"distal{i}_link", distal, p.width, LINK_RGBA[2 * i - 1])
        w.joint(f"crank{i}", "revolute", "ground", f"crank{i}_link", (x, 0.0, 0.0), _planar_rotation(t_c), AXIS)
        w.joint(
            f"distal{i}",
            "revolute",
            f"crank{i}_link",
            f"distal{i}_link",
            (crank.length, 0.0, 0.0),
            _planar_rotation(t_d - t_c),
            AXIS,
        )
    w.loop_joint(
        "P", "spherical", "distal1_link", (p.distal1.length, 0.0, 0.0), "distal2_link", (p.distal2.length, 0.0, 0.0)
    )
    w.transmission("crank1")
    w.transmission("crank2")
    return w.text()


def _with_gravity(chain: ClosedChain, g: float) -> ClosedChain:
    import pinocchio as pin

    chain.model.gravity = pin.Motion(np.array([0.0, 0.0, -g]), np.zeros(3))
    return chain


def build_fourbar(p: FourBarParams | None = None) -> ClosedChain:
    """The four-bar as a :class:`~pus3sp.closedchain.chain.ClosedChain` (gravity ``p.g`` along -z)."""
    p = p or FourBarParams()
    return _with_gravity(load_closed_chain(fourbar_urdf(p)), p.g)


def build_fivebar(p: FiveBarParams | None = None) -> ClosedChain:
    """The five-bar as a :class:`~pus3sp.closedchain.chain.ClosedChain` (gravity ``p.g`` along -z)."""
    p = p or FiveBarParams()
    return _with_gravity(load_closed_chain(fivebar_urdf(p)), p.g)
