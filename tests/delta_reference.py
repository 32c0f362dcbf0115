"""The Delta robot's arm torques by Newton-Euler, body by body, in numpy alone (no Pinocchio, no pus3sp).

Geometry as in ``pus3sp.library.delta`` (restated here, not imported): leg i at angle phi_i about z,
e_i radial, t_i = z x e_i; arm i turns about t_i at B_i = R_b e_i, direction u_i = cos(th) e_i -
sin(th) z, tip centre C_i = B_i + L_a u_i; wrist centre W_i = P + r_p e_i; rod j = +-1 of leg i runs
from W_ij = W_i + j h t_i to E_ij = C_i + j h t_i (length L_f); the platform translates only.

Kinematics from the platform's motion P(t) (closed form): th_i from |C_i - W_i| = L_f, its rates by
differentiating that constraint; every rod's direction e = (C_i - W_i) / L_f and its derivatives;
the rod's universal joint at the wrist (first axis t_i fixed in the platform, second axis n0 along
e0 x t_i in the cross, e0 the direction at home) gives the rod's orientation R = [t, n0, t x n0]
Rx(q1) Ry(q2) with e = R z, whence its angular velocity and acceleration (the rod's spin about its
own axis follows the joint, it is not zero).

Newton-Euler equations, unknowns per rod: the force F_E of the arm on the rod at E, the force F_W of
the platform on the rod at W, the moment M of the platform on the rod through its universal joint
(along t_i x a2, the direction the joint blocks): 7 per rod, 42 in all. Equations: each rod's force
and moment balance about its centre of mass (36), the platform's force and moment balance (6; the
platform is free but for the rods). Each arm's moment balance about its axis then gives its torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Delta:
    Rb: float
    rp: float
    La: float
    Lf: float
    h: float
    ma: float
    Ia_axis: float  # arm's moment of inertia about its pivot axis [kg m^2]
    ra: float  # arm's centre of mass from the pivot along the arm [m]
    mf: float
    If: np.ndarray  # rod inertia about its centre of mass in its own frame (x: first joint axis at home, z: rod)
    mp: float
    phi: tuple[float, float, float]
    elbow: int
    home: np.ndarray
    g: float


def _axes(phi: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([np.cos(phi), np.sin(phi), 0.0]), np.array([-np.sin(phi), np.cos(phi), 0.0])


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def arm_angle(d: Delta, i: int, P: np.ndarray) -> float:
    """theta_i [rad] placing the wrist centre of leg i for the platform centre P (closed form)."""
    e, _ = _axes(d.phi[i])
    D = P + d.rp * e - d.Rb * e
    A, B = D @ e, -D @ Z
    K = (d.La**2 + D @ D - d.Lf**2) / (2 * d.La)
    return float(np.arctan2(B, A) - d.elbow * np.arccos(K / np.hypot(A, B)))


def arm_motion(d: Delta, i: int, P, dP, ddP) -> tuple[float, float, float]:
    """theta, theta', theta'' of arm i from the platform's position, velocity and acceleration."""
    e, _ = _axes(d.phi[i])
    th = arm_angle(d, i, P)
    u = np.cos(th) * e - np.sin(th) * Z
    du = -np.sin(th) * e - np.cos(th) * Z  # du/dth
    ddu = -u
    C = d.Rb * e + d.La * u
    W = P + d.rp * e
    r = C - W
    # r . (L_a du th' - P') = 0
    den = r @ (d.La * du)
    dth = (r @ dP) / den
    dC = d.La * du * dth
    # |dC - dP|^2 + r . (L_a (ddu th'^2 + du th'') - P'') = 0
    ddth = ((r @ ddP) - (dC - dP) @ (dC - dP) - r @ (d.La * ddu) * dth**2) / den
    return th, dth, ddth


def torques(d: Delta, P: np.ndarray, dP: np.ndarray, ddP: np.ndarray) -> np.ndarray:
    """Arm torques (3,) [N m] about t_i (positive turning the arm down) for one platform state."""
    gvec = np.array([0.0, 0.0, -d.g])
    rows, rhs = [], []
    n_unknowns = 42
    arm_terms = []
    # Platform equations (force, moment about its centre P), filled as rods are visited.
    plat_F = np.zeros((3, n_unknowns))
    plat_M = np.zeros((3, n_unknowns))
    col = 0
    for i in range(3):
        e, t = _axes(d.phi[i])
        th, dth, ddth = arm_motion(d, i, P, dP, ddP)
        th0 = arm_angle(d, i, d.home)
        u = np.cos(th) * e - np.sin(th) * Z
        du = -np.sin(th) * e - np.cos(th) * Z
        C = d.Rb * e + d.La * u
        dC = d.La * du * dth
        ddC = d.La * (du * ddth - u * dth**2)
        W = P + d.rp * e
        r, dr, ddr = C - W, dC - dP, ddC - ddP
        ev, de, dde = r / d.Lf, dr / d.Lf, ddr / d.Lf
        # home direction and the joint frame (t, n0, e0)
        C0 = d.Rb * e + d.La * (np.cos(th0) * e - np.sin(th0) * Z)
        e0 = (C0 - (d.home + d.rp * e)) / d.Lf
        n0 = np.cross(e0, t)
        n0 /= np.linalg.norm(n0)
        F0 = np.column_stack([t, n0, np.cross(t, n0)])  # e0 itself when the home pose is centred
        # local components of e = Rx(q1) Ry(q2) z: (sin q2, -sin q1 cos q2, cos q1 cos q2)
        lx, ly, lz = F0.T @ ev
        dlx, dly, dlz = F0.T @ de
        ddlx, ddly, ddlz = F0.T @ dde
        q2 = np.arcsin(lx)
        dq2 = dlx / np.cos(q2)
        ddq2 = (ddlx + np.sin(q2) * dq2**2) / np.cos(q2)
        s, c = -ly, lz
        ds, dc, dds, ddc = -dly, dlz, -ddly, ddlz
        q1 = np.arctan2(s, c)
        rho = s * s + c * c
        num = ds * c - s * dc
        dq1 = num / rho
        ddq1 = ((dds * c - s * ddc) * rho - num * 2 * (s * ds + c * dc)) / rho**2
        a2 = F0 @ (_rot(np.array([1.0, 0.0, 0.0]), q1) @ np.array([0.0, 1.0, 0.0]))  # second joint axis, world
        omega = dq1 * t + dq2 * a2
        alpha = ddq1 * t + ddq2 * a2 + dq2 * dq1 * np.cross(t, a2)
        R = F0 @ _rot(np.array([1.0, 0.0, 0.0]), q1) @ _rot(np.array([0.0, 1.0, 0.0]), q2)
        Iw = R @ d.If @ R.T
        blocked = np.cross(t, a2)
        blocked /= np.linalg.norm(blocked)
        arm_moment = np.zeros(n_unknowns)  # (E_ij - B_i) x (-F_E) . t, the rods' action on the arm
        B = d.Rb * e
        for j in (1.0, -1.0):
            Wj = W + j * d.h * t
            Ej = C + j * d.h * t
            G = Wj + 0.5 * d.Lf * ev
            aG = ddP + 0.5 * d.Lf * dde
            FE, FW, MU = slice(col, col + 3), slice(col + 3, col + 6), col + 6
            # force: m aG = F_E + F_W + m g
            A = np.zeros((3, n_unknowns))
            A[:, FE] = np.eye(3)
            A[:, FW] = np.eye(3)
            rows.append(A)
            rhs.append(d.mf * (aG - gvec))
            # moment about G: I alpha + w x I w = (E - G) x F_E + (W - G) x F_W + M blocked
            A = np.zeros((3, n_unknowns))
            A[:, FE] = _skew(Ej - G)
            A[:, FW] = _skew(Wj - G)
            A[:, MU] = blocked
            rows.append(A)
            rhs.append(Iw @ alpha + np.cross(omega, Iw @ omega))
            # the platform receives -F_W at W and -M blocked
            plat_F[:, FW] -= np.eye(3)
            plat_M[:, FW] -= _skew(Wj - P)
            plat_M[:, MU] -= blocked
            arm_moment[FE] = -np.cross(t, Ej - B)  # ((E - B) x (-F_E)) . t = -F_E . (t x (E - B))
            col += 7
        G_arm = B + d.ra * u
        aG_arm_term = d.Ia_axis * ddth - np.cross(G_arm - B, d.ma * gvec) @ t
        arm_terms.append((arm_moment, aG_arm_term))
    rows += [plat_F, plat_M]
    rhs += [d.mp * (ddP - gvec), np.zeros(3)]
    x = np.linalg.solve(np.vstack(rows), np.concatenate(rhs))
    # arm: I th'' = tau + (rods' moment) + gravity moment  ->  tau = I th'' - gravity - rods
    return np.array([term - m @ x for m, term in arm_terms])


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
