"""Z-Y-Z Euler angles of the platform: rotation, angular velocity and acceleration, and back.

R = Rz(phi1) Ry(phi2) Rz(phi3) maps {Q} to {O}; its columns are u, v, w. Angles phi have shape (N, 3)
[rad], rates (N, 3) [rad/s, rad/s^2]; angular velocities and accelerations are in {O} axes.
The angles are singular as coordinates at phi2 = 0 (only phi1 + phi3 is defined there): the
inverse map :func:`euler_zyz_from_rotation` refuses it, :func:`euler_zyz_near` picks the branch
nearest a hint, :func:`euler_series` follows a continuous branch along a motion.
"""

from __future__ import annotations

import numpy as np

from pus3sp.errors import MotionError

DEGENERATE_S2 = 1e-7  # |sin phi2| below which only phi1 + phi3 is defined (euler_zyz_near)


def angle_trig(phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of the angles, component-major: two arrays of shape (3, N), rows contiguous."""
    ang = np.ascontiguousarray(np.asarray(phi, dtype=float).T)
    return np.cos(ang), np.sin(ang)


def rotation_components(c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """R = Rz(phi1) Ry(phi2) Rz(phi3) from cos and sin of the angles (3, N), component-major: shape
    (3, 3, N) with R[i, j] the entry (i, j) of every sample (rows contiguous)."""
    c1, c2, c3 = c
    s1, s2, s3 = s
    R = np.empty((3, 3, c.shape[1]))
    c1c2 = c1 * c2
    s1c2 = s1 * c2
    np.subtract(c1c2 * c3, s1 * s3, out=R[0, 0])
    np.subtract(-c1c2 * s3, s1 * c3, out=R[0, 1])
    np.multiply(c1, s2, out=R[0, 2])
    np.add(s1c2 * c3, c1 * s3, out=R[1, 0])
    np.add(-s1c2 * s3, c1 * c3, out=R[1, 1])
    np.multiply(s1, s2, out=R[1, 2])
    np.multiply(-s2, c3, out=R[2, 0])
    np.multiply(s2, s3, out=R[2, 1])
    R[2, 2] = c2
    return R


def rotation_zyz(phi: np.ndarray) -> np.ndarray:
    """R = Rz(phi1) Ry(phi2) Rz(phi3), shape (N, 3, 3) (paper eq. (1), entries k1..k9)."""
    return rotation_components(*angle_trig(phi)).transpose(2, 0, 1)


def euler_rate_matrix(phi: np.ndarray) -> np.ndarray:
    """E(phi) with omega = E dphi in {O} (paper eq. (10), matrix form), shape (N, 3, 3)."""
    c1, c2 = np.cos(phi[:, 0]), np.cos(phi[:, 1])
    s1, s2 = np.sin(phi[:, 0]), np.sin(phi[:, 1])
    E = np.zeros((phi.shape[0], 3, 3))
    E[:, 0, 1], E[:, 0, 2] = -s1, c1 * s2
    E[:, 1, 1], E[:, 1, 2] = c1, s1 * s2
    E[:, 2, 0], E[:, 2, 2] = 1.0, c2
    return E


def angular_rates_components(
    c: np.ndarray, s: np.ndarray, dphi: np.ndarray, ddphi: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """omega = E dphi and alpha = E ddphi + (dE/dt) dphi in {O}, component-major (3, N) each (alpha None
    without ``ddphi``), from cos and sin of the angles (3, N) and the rates (3, N).

    With the node axis n = (-s1, c1, 0) and w = (c1 s2, s1 s2, c2) (the third column of R):
    omega = dphi1 z + dphi2 n + dphi3 w, and alpha is its time derivative (eqs. (10), (11), corrected
    x rows).
    """
    c1, c2 = c[0], c[1]
    s1, s2 = s[0], s[1]
    d1, d2, d3 = dphi
    wx, wy = c1 * s2, s1 * s2
    om = np.empty((3, c.shape[1]))
    np.add(-s1 * d2, wx * d3, out=om[0])
    np.add(c1 * d2, wy * d3, out=om[1])
    np.add(d1, c2 * d3, out=om[2])
    if ddphi is None:
        return om, None
    e1, e2, e3 = ddphi
    d1d2 = d1 * d2
    al = np.empty_like(om)
    np.add(-s1 * e2, wx * e3, out=al[0])
    al[0] -= c1 * d1d2
    al[0] += d3 * (c1 * c2 * d2 - wy * d1)
    np.add(c1 * e2, wy * e3, out=al[1])
    al[1] -= s1 * d1d2
    al[1] += d3 * (s1 * c2 * d2 + wx * d1)
    np.add(e1, c2 * e3, out=al[2])
    al[2] -= s2 * d2 * d3
    return om, al


def angular_velocity(phi: np.ndarray, dphi: np.ndarray) -> np.ndarray:
    """Platform angular velocity omega in {O}, shape (N, 3) [rad/s] (eq. (10), corrected x row)."""
    c, s = angle_trig(phi)
    return angular_rates_components(c, s, np.ascontiguousarray(np.asarray(dphi, dtype=float).T), None)[0].T


def angular_acceleration(phi: np.ndarray, dphi: np.ndarray, ddphi: np.ndarray) -> np.ndarray:
    """Platform angular acceleration in {O}, shape (N, 3) [rad/s^2] (eq. (11), corrected x row).

    d/dt (E dphi) = E ddphi + dE/dt dphi.
    """
    c, s = angle_trig(phi)
    d, dd = (np.ascontiguousarray(np.asarray(x, dtype=float).T) for x in (dphi, ddphi))
    al = angular_rates_components(c, s, d, dd)[1]
    assert al is not None
    return al.T


def euler_zyz_from_rotation(R: np.ndarray) -> np.ndarray:
    """Z-Y-Z angles (phi1, phi2, phi3) of R with phi2 in (0, pi), shape (3,) [rad].

    Raises:
        ValueError: at phi2 = 0 (R = Rz), where only phi1 + phi3 is defined.
    """
    s2 = np.hypot(R[0, 2], R[1, 2])
    if s2 < 1e-12:
        raise MotionError("Z-Y-Z angles are singular at phi2 = 0: only phi1 + phi3 is defined")
    return np.array([np.arctan2(R[1, 2], R[0, 2]), np.arctan2(s2, R[2, 2]), np.arctan2(R[2, 1], -R[2, 0])])


def _wrap_near(angle: float, hint: float) -> float:
    return angle + 2.0 * np.pi * np.round((hint - angle) / (2.0 * np.pi))


def euler_zyz_near(R: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """Z-Y-Z angles of R on the branch closest to ``hint`` (3,) [rad] (see the module docstring)."""
    s2 = float(np.hypot(R[0, 2], R[1, 2]))
    if s2 < DEGENERATE_S2:
        total = np.arctan2(R[1, 0], R[0, 0]) if R[2, 2] > 0 else np.arctan2(R[1, 0], -R[0, 0])
        phi2 = 0.0 if R[2, 2] > 0 else np.pi
        phi1 = hint[0]
        phi3 = total - phi1 if R[2, 2] > 0 else phi1 - total
        return np.array([phi1, _wrap_near(phi2, hint[1]), _wrap_near(phi3, hint[2])])
    a = euler_zyz_from_rotation(R)  # the phi2 > 0 branch; its twin (phi1 + pi, -phi2, phi3 + pi) is b
    b = np.array([a[0] + np.pi, -a[1], a[2] + np.pi])
    best = None
    for cand in (a, b):
        c = np.array([_wrap_near(x, h) for x, h in zip(cand, hint)])
        dist = float(np.sum((c - hint) ** 2))
        if best is None or dist < best[0]:
            best = (dist, c)
    assert best is not None
    return best[1]


def euler_series(t: np.ndarray, R: np.ndarray, phi_ref0: np.ndarray) -> np.ndarray:
    """Continuous Z-Y-Z angles along a rotation series R (N, 3, 3) at times t (N,), shape (N, 3) [rad].

    The hint for sample n extrapolates linearly in time from the last two samples at distinct
    times (repeated times, at events, reuse the previous value).
    """
    out = np.empty((R.shape[0], 3))
    for n in range(R.shape[0]):
        hint = phi_ref0 if n == 0 else out[n - 1]
        if n >= 2 and t[n] > t[n - 1]:
            k = n - 2
            while k >= 0 and t[k] >= t[n - 1]:
                k -= 1
            if k >= 0:
                hint = out[n - 1] + (out[n - 1] - out[k]) * (t[n] - t[n - 1]) / (t[n - 1] - t[k])
        out[n] = euler_zyz_near(R[n], hint)
    return out


def rotation_error(R: np.ndarray, R_ref: np.ndarray) -> np.ndarray:
    """Angle of R_ref^T R per sample [rad], shape (N,).

    Uses |R - R_ref|_F = 2 sqrt(2) sin(angle / 2), which stays accurate for small angles
    (arccos of the trace loses half the digits there).
    """
    fro = np.linalg.norm(R - R_ref, axis=(1, 2))
    return 2.0 * np.arcsin(np.clip(fro / (2.0 * np.sqrt(2.0)), 0.0, 1.0))
