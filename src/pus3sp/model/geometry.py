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
    """A_i in {Q}, shape (3, 3), row i-1 is leg i [m]: at azimuth sigma_i + beta (beta: the attachment twist)."""
    s = sigma() + p.beta
    return np.stack([p.a * np.cos(s), p.a * np.sin(s), np.zeros(3)], axis=1)


def sphere_centre(p: MechanismParams) -> np.ndarray:
    """S, the fixed centre of the middle spherical joint, in {O}, shape (3,) [m]."""
    return np.array([0.0, 0.0, p.l0])


def home_rod_tilt(p: MechanismParams) -> tuple[float, float]:
    """Lean (theta, psi) of each rod at the home pose, in its leg's frame Rz(sigma_i) [rad].

    The home rod direction is Rz(sigma_i) Ry(theta) Rx(-psi) z: theta = atan2(a cos beta - b, h) leans it
    radially (negative when the platform is smaller than the base: inwards), psi = asin(a sin beta / l1)
    tangentially (zero for radial legs, beta = 0); h is the home rod height.
    """
    theta = math.atan2(p.a * math.cos(p.beta) - p.b, p.home_rod_height)
    psi = math.asin(p.a * math.sin(p.beta) / p.l1)
    return theta, psi


def u_joint_rotation(p: MechanismParams) -> np.ndarray:
    """Orientation of the U joint's frame of each leg in {O} at zero joint angles, shape (3, 3, 3).

    R0_i = Rz(sigma_i) Ry(theta) Rx(-psi) (see :func:`home_rod_tilt`): local z is the home rod direction,
    local y (the first U axis) the leg's tangent turned with the rod so that it stays orthogonal to it,
    local x the second U axis at the home pose.
    """
    th, psi = home_rod_tilt(p)
    c, s = math.cos(th), math.sin(th)
    ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    cp, sp = math.cos(-psi), math.sin(-psi)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    local = ry @ rx
    out = np.empty((3, 3, 3))
    for k, sg in enumerate(sigma()):
        cz, sz = math.cos(sg), math.sin(sg)
        rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
        out[k] = rz @ local
    return out
