"""The planar five-bar's crank torques by Lagrange's equations (virtual work), in numpy alone.

Pivots A1 = (0, 0) and A2 = (L, 0) in the plane (X, Y); cranks l1 (A1 B1, angle theta1) and l2 (A2 B2,
theta2), distal links l3 (B1 P, angle phi3) and l4 (B2 P, phi4). Positions from the triangle B1 B2 P
(law of cosines; sigma = +1 puts P to the left of B1 -> B2). Velocities and accelerations from the loop
B1 + l3 e(phi3) = B2 + l4 e(phi4) and its derivatives (2 x 2 solves). With the partial derivatives of
every body's centre of mass and angle with respect to theta_k (the velocity solution for a unit rate
of theta_k), Lagrange's equations for the two independent coordinates give

    tau_k = sum_bodies [ m (a_G - g) . dr_G/dtheta_k + I alpha d(angle)/dtheta_k ].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _e(t):
    return np.stack([np.cos(t), np.sin(t)], axis=-1)


def _perp(t):
    return np.stack([-np.sin(t), np.cos(t)], axis=-1)


@dataclass(frozen=True)
class FiveBar:
    """Lengths [m] L (ground), l1..l4; masses, centres of mass r (from each link's proximal pivot) and
    centroidal inertias, in the order crank1, distal1, crank2, distal2."""

    L: float
    l1: float
    l2: float
    l3: float
    l4: float
    m: tuple[float, float, float, float]
    r: tuple[float, float, float, float]
    I: tuple[float, float, float, float]  # noqa: E741


def _solve2(M: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Batched 2 x 2 solve by Cramer's rule: M (N, 2, 2), rhs (N, 2)."""
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    x0 = (rhs[:, 0] * M[:, 1, 1] - M[:, 0, 1] * rhs[:, 1]) / det
    x1 = (M[:, 0, 0] * rhs[:, 1] - rhs[:, 0] * M[:, 1, 0]) / det
    return np.stack([x0, x1], axis=1)


def torques(fb: FiveBar, th: np.ndarray, dth: np.ndarray, ddth: np.ndarray, sigma: int, g) -> np.ndarray:
    """tau (N, 2) [N m] (counterclockwise) for the cranks' motion th, dth, ddth (N, 2); gravity g (gx, gy)."""
    t1, t2 = th[:, 0], th[:, 1]
    B1 = fb.l1 * _e(t1)
    B2 = np.array([fb.L, 0.0]) + fb.l2 * _e(t2)
    d = B2 - B1
    dist = np.linalg.norm(d, axis=1)
    beta = np.arccos((fb.l3**2 + dist**2 - fb.l4**2) / (2 * fb.l3 * dist))
    phi3 = np.arctan2(d[:, 1], d[:, 0]) + sigma * beta
    P = B1 + fb.l3 * _e(phi3)
    phi4 = np.arctan2(P[:, 1] - B2[:, 1], P[:, 0] - B2[:, 0])
    # loop B1 + l3 e3 = B2 + l4 e4:  [l3 e3perp, -l4 e4perp] (dphi3, dphi4) = l2 dth2 e2perp - l1 dth1 e1perp
    M = np.stack([fb.l3 * _perp(phi3), -fb.l4 * _perp(phi4)], axis=2)

    def rates(w1, w2):
        return _solve2(M, fb.l2 * w2[:, None] * _perp(t2) - fb.l1 * w1[:, None] * _perp(t1))

    w = rates(dth[:, 0], dth[:, 1])
    w3, w4 = w[:, 0], w[:, 1]
    rhs = (
        fb.l2 * (ddth[:, 1, None] * _perp(t2) - dth[:, 1, None] ** 2 * _e(t2))
        - fb.l1 * (ddth[:, 0, None] * _perp(t1) - dth[:, 0, None] ** 2 * _e(t1))
        + fb.l3 * w3[:, None] ** 2 * _e(phi3)
        - fb.l4 * w4[:, None] ** 2 * _e(phi4)
    )
    al = _solve2(M, rhs)
    al3, al4 = al[:, 0], al[:, 1]
    ones, zeros = np.ones_like(t1), np.zeros_like(t1)
    (m1, m3, m2, m4), (r1, r3, r2, r4), (I1, I3, I2, I4) = fb.m, fb.r, fb.I
    aB1 = fb.l1 * (ddth[:, 0, None] * _perp(t1) - dth[:, 0, None] ** 2 * _e(t1))
    aB2 = fb.l2 * (ddth[:, 1, None] * _perp(t2) - dth[:, 1, None] ** 2 * _e(t2))
    aG = [
        r1 * (ddth[:, 0, None] * _perp(t1) - dth[:, 0, None] ** 2 * _e(t1)),
        aB1 + r3 * (al3[:, None] * _perp(phi3) - w3[:, None] ** 2 * _e(phi3)),
        r2 * (ddth[:, 1, None] * _perp(t2) - dth[:, 1, None] ** 2 * _e(t2)),
        aB2 + r4 * (al4[:, None] * _perp(phi4) - w4[:, None] ** 2 * _e(phi4)),
    ]
    alphas = [ddth[:, 0], al3, ddth[:, 1], al4]
    masses, inertias = (m1, m3, m2, m4), (I1, I3, I2, I4)
    gv = np.asarray(g, dtype=float)
    tau = np.zeros((t1.size, 2))
    for k, (u1, u2) in enumerate(((ones, zeros), (zeros, ones))):
        c = rates(u1, u2)  # d(phi3, phi4)/d theta_k
        dG = [
            r1 * u1[:, None] * _perp(t1),
            fb.l1 * u1[:, None] * _perp(t1) + r3 * c[:, :1] * _perp(phi3),
            r2 * u2[:, None] * _perp(t2),
            fb.l2 * u2[:, None] * _perp(t2) + r4 * c[:, 1:] * _perp(phi4),
        ]
        dangle = [u1, c[:, 0], u2, c[:, 1]]
        for m, a_g, dg, inertia, alpha, da in zip(masses, aG, dG, inertias, alphas, dangle):
            tau[:, k] += m * np.sum((a_g - gv) * dg, axis=1) + inertia * alpha * da
    return tau
