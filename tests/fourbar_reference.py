"""The planar four-bar's crank torque by the textbook formulas, in numpy alone (no Pinocchio, no pus3sp).

Notation of R. L. Norton, *Design of Machinery* (chapters 4, 6, 7 and 11): ground d (A to D along X),
crank a (A to B, angle theta2), coupler b (B to C, theta3), rocker c (D to C, theta4); the vector loop
a e(theta2) + b e(theta3) - c e(theta4) - d X = 0 with e(t) = (cos t, sin t) in the plane (X, Y).

* positions: the closed-form solution of the loop (Norton eqs. 4.10 a-b and 4.13), sigma = +-1 picks
  the open or crossed assembly;
* velocities: omega3 = a omega2 sin(theta4 - theta2) / (b sin(theta3 - theta4)),
  omega4 = a omega2 sin(theta2 - theta3) / (c sin(theta4 - theta3)) (eq. 6.18);
* accelerations: alpha3 = (C D - A F) / (A E - B D), alpha4 = (C E - B F) / (A E - B D) (eq. 7.12);
* the crank torque by the energy method (eq. 11.16, virtual work): with the velocity coefficients
  k_i = omega_i / omega2 and v_Gi / omega2 (from the formulas above at omega2 = 1, valid at rest too),
  T2 = sum_i [m_i a_Gi . (v_Gi / omega2) + I_Gi alpha_i k_i - m_i g . (v_Gi / omega2)].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _e(t: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(t), np.sin(t)], axis=-1)


def _perp(t: np.ndarray) -> np.ndarray:
    return np.stack([-np.sin(t), np.cos(t)], axis=-1)


@dataclass(frozen=True)
class FourBar:
    """Lengths [m]; masses [kg]; centres of mass r [m] along each link from its proximal pivot (A for the
    crank, B for the coupler, D for the rocker); centroidal moments of inertia I [kg m^2]."""

    a: float
    b: float
    c: float
    d: float
    m: tuple[float, float, float]
    r: tuple[float, float, float]
    I: tuple[float, float, float]  # noqa: E741


def positions(fb: FourBar, theta2: np.ndarray, sigma: int) -> tuple[np.ndarray, np.ndarray]:
    """(theta3, theta4) [rad] by Norton's closed form (eqs. 4.10, 4.13)."""
    a, b, c, d = fb.a, fb.b, fb.c, fb.d
    K1, K2, K3 = d / a, d / c, (a**2 - b**2 + c**2 + d**2) / (2 * a * c)
    K4, K5 = d / b, (c**2 - d**2 - a**2 - b**2) / (2 * a * b)
    cos2, sin2 = np.cos(theta2), np.sin(theta2)
    A = cos2 - K1 - K2 * cos2 + K3
    B = -2 * sin2
    C = K1 - (K2 + 1) * cos2 + K3
    D = cos2 - K1 + K4 * cos2 + K5
    E = -2 * sin2
    F = K1 + (K4 - 1) * cos2 + K5
    theta4 = 2 * np.arctan2(-B + sigma * np.sqrt(B**2 - 4 * A * C), 2 * A)
    theta3 = 2 * np.arctan2(-E + sigma * np.sqrt(E**2 - 4 * D * F), 2 * D)
    return theta3, theta4


def velocities(fb: FourBar, t2, t3, t4, w2) -> tuple[np.ndarray, np.ndarray]:
    """(omega3, omega4) [rad/s] (eq. 6.18)."""
    w3 = fb.a * w2 / fb.b * np.sin(t4 - t2) / np.sin(t3 - t4)
    w4 = fb.a * w2 / fb.c * np.sin(t2 - t3) / np.sin(t4 - t3)
    return w3, w4


def accelerations(fb: FourBar, t2, t3, t4, w2, w3, w4, al2) -> tuple[np.ndarray, np.ndarray]:
    """(alpha3, alpha4) [rad/s^2] (eq. 7.12)."""
    a, b, c = fb.a, fb.b, fb.c
    A = c * np.sin(t4)
    B = b * np.sin(t3)
    C = a * al2 * np.sin(t2) + a * w2**2 * np.cos(t2) + b * w3**2 * np.cos(t3) - c * w4**2 * np.cos(t4)
    D = c * np.cos(t4)
    E = b * np.cos(t3)
    F = a * al2 * np.cos(t2) - a * w2**2 * np.sin(t2) - b * w3**2 * np.sin(t3) + c * w4**2 * np.sin(t4)
    den = A * E - B * D
    return (C * D - A * F) / den, (C * E - B * F) / den


def crank_torque(
    fb: FourBar, theta2: np.ndarray, omega2: np.ndarray, alpha2: np.ndarray, sigma: int, g: tuple[float, float]
) -> np.ndarray:
    """The crank torque T2 [N m] (counterclockwise in (X, Y)) for the crank's motion; gravity g (gx, gy)."""
    t2, w2, al2 = (np.asarray(x, dtype=float) for x in (theta2, omega2, alpha2))
    t3, t4 = positions(fb, t2, sigma)
    w3, w4 = velocities(fb, t2, t3, t4, w2)
    al3, al4 = accelerations(fb, t2, t3, t4, w2, w3, w4, al2)
    k3, k4 = velocities(fb, t2, t3, t4, np.ones_like(t2))  # velocity coefficients omega_i / omega2
    (m2, m3, m4), (r2, r3, r4), (I2, I3, I4) = fb.m, fb.r, fb.I
    e2, e3, e4, p2, p3, p4 = _e(t2), _e(t3), _e(t4), _perp(t2), _perp(t3), _perp(t4)
    aG2 = r2 * (al2[..., None] * p2 - (w2**2)[..., None] * e2)
    aG3 = fb.a * (al2[..., None] * p2 - (w2**2)[..., None] * e2) + r3 * (al3[..., None] * p3 - (w3**2)[..., None] * e3)
    aG4 = r4 * (al4[..., None] * p4 - (w4**2)[..., None] * e4)
    vG2 = r2 * p2  # per unit omega2
    vG3 = fb.a * p2 + r3 * k3[..., None] * p3
    vG4 = r4 * k4[..., None] * p4
    gv = np.asarray(g, dtype=float)
    T = np.zeros_like(t2)
    bodies = ((m2, aG2, vG2, I2, al2, 1.0), (m3, aG3, vG3, I3, al3, k3), (m4, aG4, vG4, I4, al4, k4))
    for m, aG, vG, inertia, al, k in bodies:
        T = T + m * np.sum((aG - gv) * vG, axis=-1) + inertia * al * k
    return T
