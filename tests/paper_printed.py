"""The paper's equations exactly as printed, typos included: for comparison and erratum tests only.

Nothing in the package computes with these. Each function names its equation and the erratum of
docs/model.md section 6 it reproduces; the corrected versions live in :mod:`pus3sp.motion.samples`
and :mod:`pus3sp.dynamics.kinematics`.
"""

from __future__ import annotations

import numpy as np

from pus3sp.model.geometry import sigma
from pus3sp.motion.euler import rotation_zyz
from pus3sp.params import MechanismParams


def slider_heights_eq3(phi: np.ndarray, d: np.ndarray, p: MechanismParams) -> np.ndarray:
    """Eq. (3) as printed: k_i1 = a k1 c_i + a k2 s_i + d k3 - b sin(sigma_i) (erratum 1), shape (N, 3)."""
    R = rotation_zyz(phi)
    s = sigma()
    k1 = (
        p.a * R[:, 0, 0, None] * np.cos(s)
        + p.a * R[:, 0, 1, None] * np.sin(s)
        + d[:, None] * R[:, 0, 2, None]
        - p.b * np.sin(s)
    )
    k2 = (
        p.a * R[:, 1, 0, None] * np.cos(s)
        + p.a * R[:, 1, 1, None] * np.sin(s)
        + d[:, None] * R[:, 1, 2, None]
        - p.b * np.sin(s)
    )
    k3 = p.a * R[:, 2, 0, None] * np.cos(s) + p.a * R[:, 2, 1, None] * np.sin(s) + d[:, None] * R[:, 2, 2, None] + p.l0
    return k3 - np.sqrt(p.l1**2 - k1**2 - k2**2)


def omega_x_eq10(phi: np.ndarray, dphi: np.ndarray) -> np.ndarray:
    """Eq. (10), expanded x row as printed: -s1 dphi2 + dphi3 c2 s2 (erratum 2), shape (N,)."""
    s1, s2, c2 = np.sin(phi[:, 0]), np.sin(phi[:, 1]), np.cos(phi[:, 1])
    return -s1 * dphi[:, 1] + dphi[:, 2] * c2 * s2


def alpha_x_eq11(phi: np.ndarray, dphi: np.ndarray, ddphi: np.ndarray) -> np.ndarray:
    """Eq. (11), x row as printed (erratum 3), shape (N,)."""
    c1, s1 = np.cos(phi[:, 0]), np.sin(phi[:, 0])
    c2, s2 = np.cos(phi[:, 1]), np.sin(phi[:, 1])
    d1, d2, d3 = dphi.T
    return -d1 * d2 * c1 - ddphi[:, 1] * s1 + ddphi[:, 2] * c2 * s2 - d3 * d2 * s2**2 + d3 * d2 * c2**2


def centre_acceleration_eq14(phi, dphi, ddphi, d, dd, ddd) -> np.ndarray:
    """Eq. (14) as printed: the terms d dphi2^2 c1 c2 and d dphi2^2 s1 c2 (erratum 4), shape (N, 3)."""
    c1, s1 = np.cos(phi[:, 0]), np.sin(phi[:, 0])
    c2, s2 = np.cos(phi[:, 1]), np.sin(phi[:, 1])
    d1, d2 = dphi[:, 0], dphi[:, 1]
    dd1, dd2 = ddphi[:, 0], ddphi[:, 1]
    ax = (
        ddd * c1 * s2
        - 2 * dd * d1 * s1 * s2
        + 2 * dd * d2 * c1 * c2
        - d * dd1 * s1 * s2
        - d * d1**2 * c1 * s2
        - 2 * d * d1 * d2 * s1 * c2
        + d * d2**2 * c1 * c2
        - d * d2**2 * c1 * s2
    )
    ay = (
        ddd * s1 * s2
        + 2 * dd * d1 * c1 * s2
        + 2 * dd * d2 * s1 * c2
        + d * dd1 * c1 * s2
        - d * d1**2 * s1 * s2
        + 2 * d * d1 * d2 * c1 * c2
        + d * d2**2 * s1 * c2
        - d * d2**2 * s1 * s2
    )
    az = ddd * c2 - 2 * dd * d2 * s2 - d * dd2 * s2 - d * d2**2 * c2
    return np.stack([ax, ay, az], axis=1)
