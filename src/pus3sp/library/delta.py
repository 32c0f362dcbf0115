"""The Delta robot as a closed chain: three actuated revolute arms, parallelogram forearms, spherical elbows.

Geometry ({world}: z up; leg i at the angle phi_i about z, radial unit e_i, tangent t_i = z x e_i):

* arm i turns about t_i at the base pivot B_i = R_b e_i; its planar angle theta_i below the
  horizontal (positive down) points it along u_i = cos(theta_i) e_i - sin(theta_i) z; its tip
  centre is C_i = B_i + L_a u_i. The joint value of ``arm{i}`` is theta_i - theta_i0 [rad] (its
  torque [N m] turns the arm about t_i, positive pushing it down).
* each forearm is a parallelogram of two rods of length L_f, at +-h t_i from the arm's tip centre
  and from the platform's wrist centre W_i = P + r_p e_i (P: the platform's centre).
* the platform is a free body in the tree (joints ``px, py, pz``: translations along x, y, z from
  the home position, then ``rx, ry, rz``: rotations about x, y, z), held by the rods alone: those
  six joints are passive. The parallelograms keep it from turning, so rx = ry = rz = 0 stay.
* each rod hangs from the platform on a universal joint at its wrist (``rod{i}{j}_a`` about t_i,
  then ``rod{i}{j}_b`` about n0 = e0 x t_i / |e0 x t_i|, e0 the rod's direction at home) and is cut
  at its elbow by a ``spherical`` ``<loop_joint name="E{i}{j}">`` to the arm (j = 1: +h t_i,
  j = 2: -h t_i).

At zero joint values the robot is at its home pose (platform at ``home``, not turned).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.errors import ParameterError
from pus3sp.library.urdf import UrdfWriter, Visual

LEG_RGBA = (0.85, 0.45, 0.1, 1.0)
ROD_RGBA = (0.15, 0.45, 0.85, 1.0)
PLATFORM_RGBA = (0.2, 0.65, 0.3, 0.95)
BASE_RGBA = (0.35, 0.35, 0.38, 1.0)
PLATFORM_JOINTS = ("px", "py", "pz", "rx", "ry", "rz")


@dataclass(frozen=True)
class DeltaParams:
    """Dimensions [m], masses [kg] and inertias [kg m^2] of a Delta robot (module docstring).

    Attributes:
        base_radius R_b, platform_radius r_p, arm_length L_a, rod_length L_f, rod_spacing 2 h.
        arm_mass: each arm, a uniform bar of ``arm_width``; rod_mass: each of the six rods, uniform
            cylinders of radius ``rod_radius``; platform_mass, platform_inertia (about its centre,
            {world} axes at home: the diagonal).
        home: the platform centre at the home pose; leg_angles: phi_1..phi_3 [rad]; elbow: +1 elbows
            out (the usual assembly), -1 in.
        g: gravity along -z [m/s^2].
    """

    base_radius: float = 0.20
    platform_radius: float = 0.05
    arm_length: float = 0.25
    rod_length: float = 0.50
    rod_spacing: float = 0.08
    arm_mass: float = 0.30
    rod_mass: float = 0.05
    platform_mass: float = 0.40
    platform_inertia: tuple[float, float, float] = (1.0e-3, 1.0e-3, 1.8e-3)
    arm_width: float = 0.02
    rod_radius: float = 0.005
    home: tuple[float, float, float] = (0.0, 0.0, -0.40)
    leg_angles: tuple[float, float, float] = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)
    elbow: int = 1
    g: float = 9.81
    names: tuple[str, ...] = field(default=("1", "2", "3"), repr=False)

    def __post_init__(self) -> None:
        for name in (
            "base_radius",
            "platform_radius",
            "arm_length",
            "rod_length",
            "rod_spacing",
            "arm_mass",
            "rod_mass",
            "platform_mass",
            "arm_width",
            "rod_radius",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} = {value!r} must be a positive finite number")
        if self.elbow not in (1, -1):
            raise ParameterError(f"elbow = {self.elbow!r} must be +1 or -1")
        if any(not (math.isfinite(x) and x > 0.0) for x in self.platform_inertia):
            raise ParameterError(f"platform_inertia = {self.platform_inertia!r} must be three positive numbers")
        object.__setattr__(self, "home", tuple(float(x) for x in self.home))
        object.__setattr__(self, "leg_angles", tuple(float(x) for x in self.leg_angles))
        self.arm_angles(np.array(self.home))

    def axes(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(e_i, t_i) of leg i (0-based)."""
        phi = self.leg_angles[i]
        return np.array([math.cos(phi), math.sin(phi), 0.0]), np.array([-math.sin(phi), math.cos(phi), 0.0])

    def arm_angles(self, P: np.ndarray) -> np.ndarray:
        """theta_1..theta_3 [rad] that put the platform centre at P (closed-form inverse kinematics).

        Raises:
            ParameterError: P is out of reach of a leg.
        """
        out = np.empty(3)
        z = np.array([0.0, 0.0, 1.0])
        for i in range(3):
            e, _ = self.axes(i)
            D = np.asarray(P, dtype=float) + self.platform_radius * e - self.base_radius * e
            A, B = float(D @ e), float(-D @ z)
            K = (self.arm_length**2 + float(D @ D) - self.rod_length**2) / (2.0 * self.arm_length)
            rho = math.hypot(A, B)
            if not abs(K) < rho:
                raise ParameterError(f"Delta: the platform centre {list(P)} m is out of reach of leg {i + 1}")
            out[i] = math.atan2(B, A) - self.elbow * math.acos(K / rho)
        return out


def _cylinder_along_x() -> np.ndarray:
    return np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # visual z -> link x


def delta_urdf(p: DeltaParams, name: str = "delta") -> str:
    """URDF of the Delta robot (module docstring): actuated joints ``arm1..arm3``."""
    w = UrdfWriter(name)
    P0 = np.array(p.home)
    theta0 = p.arm_angles(P0)
    z = np.array([0.0, 0.0, 1.0])
    h = 0.5 * p.rod_spacing
    w.link("base", visuals=[Visual("cylinder", (1.2 * p.base_radius, 0.01), (0.0, 0.0, 0.02), rgba=BASE_RGBA)])
    # The platform: a free body behind three translations and three rotations (massless links between).
    parent = "base"
    for k, jname in enumerate(PLATFORM_JOINTS):
        child = "platform" if jname == "rz" else f"{jname}_link"
        axis = tuple(float(x) for x in np.eye(3)[k % 3])
        kind = "prismatic" if k < 3 else "revolute"
        if child == "platform":
            Ip = np.diag(p.platform_inertia)
            w.link(
                "platform",
                mass=p.platform_mass,
                inertia=Ip,
                visuals=[Visual("cylinder", (p.platform_radius + 0.5 * p.rod_spacing, 0.012), rgba=PLATFORM_RGBA)],
            )
        else:
            w.link(child)
        w.joint(jname, kind, parent, child, tuple(P0) if k == 0 else (0.0, 0.0, 0.0), None, axis)
        parent = child
    rod_inertia = np.diag(
        [p.rod_mass * p.rod_length**2 / 12.0, p.rod_mass * p.rod_length**2 / 12.0, p.rod_mass * p.rod_radius**2 / 2.0]
    )
    a, wd = p.arm_length, p.arm_width
    arm_inertia = np.diag(
        [p.arm_mass * wd**2 / 6.0, p.arm_mass * (a**2 + wd**2) / 12.0, p.arm_mass * (a**2 + wd**2) / 12.0]
    )
    for i in range(3):
        leg = p.names[i]
        e, t = p.axes(i)
        u = math.cos(theta0[i]) * e - math.sin(theta0[i]) * z
        R_arm = np.column_stack([u, t, np.cross(u, t)])
        w.link(
            f"arm{leg}_link",
            mass=p.arm_mass,
            com=(0.5 * a, 0.0, 0.0),
            inertia=arm_inertia,
            visuals=[
                Visual("box", (a, wd, wd), (0.5 * a, 0.0, 0.0), rgba=LEG_RGBA),
                Visual("box", (wd, p.rod_spacing + wd, wd), (a, 0.0, 0.0), rgba=LEG_RGBA),
            ],
        )
        w.joint(f"arm{leg}", "revolute", "base", f"arm{leg}_link", tuple(p.base_radius * e), R_arm, (0.0, 1.0, 0.0))
        C = p.base_radius * e + a * u
        W = P0 + p.platform_radius * e
        e0 = (C - W) / p.rod_length
        # The cross's frame: x = t (the first axis), y = n0 normal to t and the rod (the second axis),
        # z = t x n0; the rod leans from z by beta about y (beta = 0 when the home pose is centred).
        n0 = np.cross(e0, t)
        n0 /= np.linalg.norm(n0)
        F = np.column_stack([t, n0, np.cross(t, n0)])
        beta = math.atan2(float(e0 @ t), float(e0 @ np.cross(t, n0)))
        c, s_ = math.cos(beta), math.sin(beta)
        R_lean = np.array([[c, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c]])
        for j, s in ((1, 1.0), (2, -1.0)):
            rod = f"rod{leg}{j}"
            w.link(f"{rod}_cross")
            w.link(
                f"{rod}_link",
                mass=p.rod_mass,
                com=(0.0, 0.0, 0.5 * p.rod_length),
                inertia=rod_inertia,
                visuals=[
                    Visual("cylinder", (p.rod_radius, p.rod_length), (0.0, 0.0, 0.5 * p.rod_length), rgba=ROD_RGBA)
                ],
            )
            w.joint(
                f"{rod}_a",
                "revolute",
                "platform",
                f"{rod}_cross",
                tuple(p.platform_radius * e + s * h * t),
                F,
                (1.0, 0.0, 0.0),
            )
            w.joint(f"{rod}_b", "revolute", f"{rod}_cross", f"{rod}_link", (0.0, 0.0, 0.0), R_lean, (0.0, 1.0, 0.0))
            w.loop_joint(
                f"E{leg}{j}", "spherical", f"arm{leg}_link", (a, s * h, 0.0), f"{rod}_link", (0.0, 0.0, p.rod_length)
            )
    for i in range(3):
        w.transmission(f"arm{p.names[i]}")
    return w.text()


def build_delta(p: DeltaParams | None = None) -> ClosedChain:
    """The Delta robot as a :class:`~pus3sp.closedchain.chain.ClosedChain` (gravity ``p.g`` along -z)."""
    p = p or DeltaParams()
    chain = load_closed_chain(delta_urdf(p))
    chain.model.gravity = pin.Motion(np.array([0.0, 0.0, -p.g]), np.zeros(3))
    return chain
