"""Attachment points and fixed geometry of the 3PUS-S(P) (docs/model.md section 1).

sigma_i = 2 pi (i-1)/3 - 5 pi/6; B_i in {O}; A_i in {Q}; S = (0, 0, l0) in {O}.
"""

from __future__ import annotations

import math

import numpy as np

from pus3sp.params import MechanismParams

LEGS = (1, 2, 3)


def sigma() -> np.ndarray:
    """Azimuths sigma_i of the legs, shape (3,) [rad]."""
    return np.array([2.0 * math.pi * (i - 1) / 3.0 - 5.0 * math.pi / 6.0 for i in LEGS])


def base_points(p: MechanismParams) -> np.ndarray:
    """B_i in {O}, shape (3, 3), row i-1 is leg i [m]."""
    s = sigma()
    return np.stack([p.b * np.cos(s), p.b * np.sin(s), np.zeros(3)], axis=1)


def platform_points(p: MechanismParams) -> np.ndarray:
    """A_i in {Q}, shape (3, 3), row i-1 is leg i [m]."""
    s = sigma()
    return np.stack([p.a * np.cos(s), p.a * np.sin(s), np.zeros(3)], axis=1)


def sphere_centre(p: MechanismParams) -> np.ndarray:
    """S, the fixed centre of the middle spherical joint, in {O}, shape (3,) [m]."""
    return np.array([0.0, 0.0, p.l0])


def home_rod_tilt(p: MechanismParams) -> float:
    """Tilt theta of each rod from z_O at the home pose, about the leg's tangent axis [rad].

    The home rod direction is Rz(sigma_i) Ry(theta) z with theta = atan2(a - b, h) (negative when the
    platform is smaller than the base: the rod leans inwards).
    """
    return math.atan2(p.a - p.b, p.home_rod_height)


def u_joint_rotation(p: MechanismParams) -> np.ndarray:
    """Orientation of the U joint's frame of each leg in {O} at zero joint angles, shape (3, 3, 3).

    R0_i = Rz(sigma_i) Ry(theta): local y is the leg's tangent (first U axis), local z the home rod
    direction, local x the second U axis at the home pose.
    """
    th = home_rod_tilt(p)
    c, s = math.cos(th), math.sin(th)
    ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    out = np.empty((3, 3, 3))
    for k, sg in enumerate(sigma()):
        cz, sz = math.cos(sg), math.sin(sg)
        rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
        out[k] = rz @ ry
    return out
