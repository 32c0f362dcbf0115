"""Independent Newton-Euler inverse dynamics of the 3PUS-S(P): platform and three sliders.

Written for the tests from DESIGN.md alone, in plain numpy: no Pinocchio and nothing from
``pus3sp`` except the parameter containers. Every quantity is in {O} axes unless it says {Q}.

Kinematics (derived here, not taken from the package):
    R = Rz(phi1) Ry(phi2) Rz(phi3), columns u, v, w;
    omega = phi1' z + phi2' y1 + phi3' w with y1 = Rz(phi1) y (axes of the successive rotations);
    alpha = phi1'' z + phi2'' y1 + phi3'' w + phi2' (omega1 x y1) + phi3' (omega12 x w),
        omega1 = phi1' z (rate of the frame carrying y1),
        omega12 = phi1' z + phi2' y1 (rate of the frame carrying w);
    Q = S + d w, Q' = d' w + d omega x w, Q'' = d'' w + 2 d' omega x w + d (alpha x w + omega x (omega x w));
    A_i = Q + r_i, r_i = R A_i^Q; k_i = A_i - B_i; h_i = sqrt(l1^2 - k_i1^2 - k_i2^2); p_i = k_i3 - h_i;
    p_i' = k_i3' - h_i', p_i'' = k_i3'' - h_i'' with h' = -(k1 k1' + k2 k2')/h,
        h'' = -(k1'^2 + k2'^2 + k1 k1'' + k2 k2'' + h'^2)/h;
    e_i = (A_i - U_i)/l1 = (k_i1, k_i2, h_i)/l1.

Dynamics (massless rods and middle-leg links; platform CoM at Q):
    platform force:  sum f_i e_i + F4 + F_ext w = m (Q'' + g z)
    moment about Q:  sum r_i x f_i e_i + (S - Q) x F4 = I alpha + omega x I omega,   I = R I_Q R^T
    sliders:         Fd_i = m_d (p_i'' + g) + f_i e_iz
Configuration 1: unknowns f_1..3, Fu, Fv, Fw (F_ext = 0). Configuration 2: Fw = F_spring =
F_pre + K (d0 - d) is known; the unknowns are f_1..3, Fu, Fv, F_ext.

``variant="printed_eq17"`` reproduces the paper's eq. (17) as printed, i.e. without the middle
leg's moment (S - Q) x F4 in the moment balance (DESIGN.md erratum 6): for comparison only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pus3sp.params import CaseStudy, MechanismParams

CORRECT = "correct"
PRINTED_EQ17 = "printed_eq17"
EZ = np.array([0.0, 0.0, 1.0])


def _rz(x: float) -> np.ndarray:
    c, s = math.cos(x), math.sin(x)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(x: float) -> np.ndarray:
    c, s = math.cos(x), math.sin(x)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _azimuths() -> np.ndarray:
    return np.array([2.0 * math.pi * k / 3.0 - 5.0 * math.pi / 6.0 for k in range(3)])


@dataclass(frozen=True)
class Sample:
    """Prescribed motion at one instant: Euler angles and rates (3,), slide length and rates, config."""

    t: float
    phi: np.ndarray
    dphi: np.ndarray
    ddphi: np.ndarray
    d: float
    dd: float
    ddd: float
    config: int


def case_study_sample(cs: CaseStudy, params: MechanismParams, t: float) -> Sample:
    """The paper's motion law at time t, written out again from DESIGN.md section 1."""
    amp = np.array([cs.A1, cs.A2, cs.A3])
    om = np.array([math.pi, 2.0 * math.pi, 2.0 * math.pi])
    phi = amp * np.sin(om * t)
    dphi = amp * om * np.cos(om * t)
    ddphi = -amp * om**2 * np.sin(om * t)
    if t >= cs.t_switch:
        x = math.pi * (t - cs.t_switch)
        d = params.d0 - cs.depth * math.sin(x) ** 2
        dd = -2.0 * cs.depth * math.pi * math.sin(x) * math.cos(x)
        ddd = -2.0 * cs.depth * math.pi**2 * (math.cos(x) ** 2 - math.sin(x) ** 2)
        return Sample(t, phi, dphi, ddphi, d, dd, ddd, 2)
    return Sample(t, phi, dphi, ddphi, params.d0, 0.0, 0.0, 1)


@dataclass(frozen=True)
class Kinematics:
    """Platform and leg kinematics of one sample ({O} axes). r, A, dA, ddA, e: (3 legs, 3)."""

    R: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    Q: np.ndarray
    dQ: np.ndarray
    ddQ: np.ndarray
    r: np.ndarray
    e: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray


def kinematics(params: MechanismParams, s: Sample) -> Kinematics:
    """Closed-form kinematics of the platform and the legs (see the module docstring)."""
    p1, p2, p3 = s.phi
    d1, d2, d3 = s.dphi
    dd1, dd2, dd3 = s.ddphi
    R1 = _rz(p1)
    R12 = R1 @ _ry(p2)
    R = R12 @ _rz(p3)
    y1, w = R1[:, 1], R12[:, 2]
    om1 = d1 * EZ
    om12 = om1 + d2 * y1
    omega = om12 + d3 * w
    alpha = dd1 * EZ + dd2 * y1 + dd3 * w + d2 * np.cross(om1, y1) + d3 * np.cross(om12, w)
    S = np.array([0.0, 0.0, params.l0])
    ow = np.cross(omega, w)
    Q = S + s.d * w
    dQ = s.dd * w + s.d * ow
    ddQ = s.ddd * w + 2.0 * s.dd * ow + s.d * (np.cross(alpha, w) + np.cross(omega, ow))

    sg = _azimuths()
    a_Q = np.stack([params.a * np.cos(sg + params.beta), params.a * np.sin(sg + params.beta), np.zeros(3)], axis=1)
    B = np.stack([params.b * np.cos(sg), params.b * np.sin(sg), np.zeros(3)], axis=1)
    r = a_Q @ R.T
    k = Q + r - B
    dk = dQ + np.cross(omega, r)
    ddk = ddQ + np.cross(alpha, r) + np.cross(omega, np.cross(omega, r))
    h2 = params.l1**2 - k[:, 0] ** 2 - k[:, 1] ** 2
    if np.any(h2 <= 0.0):
        raise ValueError(f"a leg cannot reach its attachment point at t = {s.t} s")
    h = np.sqrt(h2)
    dh = -(k[:, 0] * dk[:, 0] + k[:, 1] * dk[:, 1]) / h
    ddh = -(dk[:, 0] ** 2 + dk[:, 1] ** 2 + k[:, 0] * ddk[:, 0] + k[:, 1] * ddk[:, 1] + dh**2) / h
    e = np.stack([k[:, 0], k[:, 1], h], axis=1) / params.l1
    return Kinematics(R, omega, alpha, Q, dQ, ddQ, r, e, k[:, 2] - h, dk[:, 2] - dh, ddk[:, 2] - ddh)


@dataclass(frozen=True)
class Forces:
    """Newton-Euler forces of one sample (signs and frames of DESIGN.md section 2).

    f (3,) rod forces, compression > 0 [N]; Fd (3,) driving forces along +z_O [N];
    F4_Q (3,) = (Fu, Fv, Fw) in {Q} [N]; M4_Q (3,) its moment about Q in {Q} [N m];
    F_spring, F_ext [N]; cond: 2-norm condition number of the 6x6 platform system.
    """

    f: np.ndarray
    Fd: np.ndarray
    F4_Q: np.ndarray
    M4_Q: np.ndarray
    F_spring: float
    F_ext: float
    cond: float

    def vector(self) -> np.ndarray:
        """(Fd1..3, f1..3, Fu, Fv, Fw, Mu, Mv, Mw, F_ext), shape (13,)."""
        return np.concatenate([self.Fd, self.f, self.F4_Q, self.M4_Q, [self.F_ext]])


def platform_system(
    params: MechanismParams, s: Sample, kin: Kinematics, variant: str = CORRECT
) -> tuple[np.ndarray, np.ndarray]:
    """The 6x6 system A x = b of the platform: rows (force, moment about Q); x = (f, Fu, Fv, Fw or F_ext)."""
    if variant not in (CORRECT, PRINTED_EQ17):
        raise ValueError(f"unknown variant {variant!r}")
    u, v, w = kin.R.T
    SQ = np.array([0.0, 0.0, params.l0]) - kin.Q
    A = np.zeros((6, 6))
    for i in range(3):
        A[:3, i] = kin.e[i]
        A[3:, i] = np.cross(kin.r[i], kin.e[i])
    lever = 0.0 if variant == PRINTED_EQ17 else 1.0
    for j, axis in enumerate((u, v, w)):  # last column: Fw (config 1) or F_ext at Q (config 2)
        A[:3, 3 + j] = axis
        A[3:, 3 + j] = lever * np.cross(SQ, axis) if j < 2 else 0.0
    I_w = kin.R @ np.asarray(params.inertia_matrix) @ kin.R.T
    b = np.concatenate([params.m * (kin.ddQ + params.g * EZ), I_w @ kin.alpha + np.cross(kin.omega, I_w @ kin.omega)])
    if s.config == 2:
        b[:3] -= (params.F_pre + params.K * (params.d0 - s.d)) * w
    return A, b


def solve(params: MechanismParams, s: Sample, variant: str = CORRECT) -> Forces:
    """Forces of one sample: solve the platform system, then the sliders."""
    kin = kinematics(params, s)
    A, b = platform_system(params, s, kin, variant)
    x = np.linalg.solve(A, b)
    f = x[:3]
    F_spring = float(params.F_pre + params.K * (params.d0 - s.d)) if s.config == 2 else float(params.F_pre)
    Fw, F_ext = (F_spring, float(x[5])) if s.config == 2 else (float(x[5]), 0.0)
    F4 = x[3] * kin.R[:, 0] + x[4] * kin.R[:, 1] + Fw * kin.R[:, 2]
    if variant == PRINTED_EQ17:
        M4 = np.zeros(3)
    else:
        M4 = np.cross(np.array([0.0, 0.0, params.l0]) - kin.Q, F4)
    Fd = params.m_d * (kin.ddp + params.g) + f * kin.e[:, 2]
    return Forces(f, Fd, kin.R.T @ F4, kin.R.T @ M4, F_spring, F_ext, float(np.linalg.cond(A)))


def energy(params: MechanismParams, s: Sample) -> float:
    """Kinetic + gravitational potential energy of the platform and the sliders [J] (rods massless)."""
    kin = kinematics(params, s)
    I_w = kin.R @ np.asarray(params.inertia_matrix) @ kin.R.T
    T = 0.5 * (params.m * kin.dQ @ kin.dQ + kin.omega @ I_w @ kin.omega + params.m_d * kin.dp @ kin.dp)
    V = params.g * (params.m * kin.Q[2] + params.m_d * np.sum(kin.p))
    return float(T + V)


def input_power(params: MechanismParams, s: Sample, forces: Forces) -> float:
    """Power of actuators, spring and external force: sum Fd_i p_i' + (F_spring + F_ext) d' [W]."""
    kin = kinematics(params, s)
    spring = forces.F_spring if s.config == 2 else 0.0  # locked slide: d' = 0 anyway
    return float(forces.Fd @ kin.dp + (spring + forces.F_ext) * s.dd)


def extrapolated_limit(fn, t_s: float, side: float, h: float, n: int) -> tuple[np.ndarray, float]:
    """Limit of fn(t) as t -> t_s from one side, by polynomial (Richardson) extrapolation.

    fn is sampled at t_s + side k h, k = 1..n, and the interpolating polynomial in k is evaluated at
    k = 0. Returns (limit, error estimate = max difference from the (n-1)-point extrapolation).
    """

    def weights(m: int) -> np.ndarray:
        ks = np.arange(1, m + 1, dtype=float)
        return np.array([np.prod([kj / (kj - kk) for kj in ks if kj != kk]) for kk in ks])

    vals = np.array([fn(t_s + side * k * h) for k in range(1, n + 1)])
    lim = weights(n) @ vals
    lower = weights(n - 1) @ vals[: n - 1]
    return lim, float(np.max(np.abs(lim - lower)))
