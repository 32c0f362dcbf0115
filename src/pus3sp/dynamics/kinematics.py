"""Closed-loop kinematics of the 3PUS-S(P): platform motion -> consistent tree state (q, v, a).

Leg inverse kinematics is closed-form (paper eq. (3) with erratum 1: k_i1 ends in - b cos sigma_i):
with k_i = A_i - B_i in {O}, p_i = k_i3 - sqrt(l1^2 - k_i1^2 - k_i2^2) (slider below A_i).
The tree's velocities and accelerations then come from Pinocchio: the middle leg's rates from the
platform frame Jacobian, the legs' rates from the loop-closure Jacobian and its drift term.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.kinematics import (
    ClosureError,
    Workspace,
    complete_acceleration,
    complete_velocity,
    constraint_jacobian,
    loop_residual,
    solve_closure,
)
from pus3sp.model.geometry import base_points, platform_points, sphere_centre, u_joint_rotation
from pus3sp.model.mechanism import Mechanism
from pus3sp.motion.samples import PlatformKinematics, PlatformMotion, euler_rate_matrix, platform_kinematics
from pus3sp.vectors import cross

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class UnreachablePoseError(ValueError):
    """A leg cannot reach its platform attachment point A_i."""

    def __init__(self, leg: int, t: float, margin: float, sample: int) -> None:
        self.leg, self.t, self.margin, self.sample = leg, t, margin, sample
        super().__init__(
            f"leg {leg} cannot reach A_{leg} at t = {t!r} s (sample {sample}): the horizontal distance "
            f"from B_{leg} to A_{leg} exceeds the rod length l1 by {margin:.6g} m"
        )


@dataclass(frozen=True)
class LegKinematics:
    """Actuator motion and rod geometry of the three PUS legs at N samples ({O} axes).

    p, dp, ddp: slider heights and derivatives, shape (N, 3) [m, m/s, m/s^2];
    A, U: attachment points A_i and U-joint centres U_i, shape (N, 3, 3) [m] (axis 1 = leg);
    e: unit rod vectors from U_i to A_i, shape (N, 3, 3);
    dA, ddA: velocity and acceleration of A_i, shape (N, 3, 3) [m/s, m/s^2].
    """

    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    A: np.ndarray
    U: np.ndarray
    e: np.ndarray
    dA: np.ndarray
    ddA: np.ndarray

    def rod_length_residuals(self, l1: float) -> np.ndarray:
        """Residuals of the closures |A_i - U_i| = l1 and of their first two time derivatives, each the
        largest over the legs, shape (N, 3) [m, m/s, m/s^2] (U_i moves along z_O at p_i')."""
        AU = self.A - self.U
        dAU = self.dA.copy()
        dAU[..., 2] -= self.dp
        ddAU = self.ddA.copy()
        ddAU[..., 2] -= self.ddp
        pos = np.linalg.norm(AU, axis=2) - l1
        vel = np.einsum("nki,nki->nk", AU, dAU) / l1
        acc = (np.einsum("nki,nki->nk", dAU, dAU) + np.einsum("nki,nki->nk", AU, ddAU)) / l1
        return np.stack([np.max(np.abs(x), axis=1) for x in (pos, vel, acc)], axis=1)


def leg_kinematics(mech: Mechanism, pk: PlatformKinematics, t: np.ndarray) -> LegKinematics:
    """Closed-form leg inverse kinematics, vectorised over samples.

    From |A_i - U_i| = l1 with U_i = B_i + p_i z:
    p_i' = (A_i - U_i).A_i' / (A_i - U_i)_z and
    p_i'' = (|A_i' - U_i'|^2 + (A_i - U_i).A_i'') / (A_i - U_i)_z.

    Raises:
        UnreachablePoseError: naming the first leg and time at which l1^2 < k_i1^2 + k_i2^2.
    """
    p_ = mech.params
    B = base_points(p_)
    r = np.einsum("nij,kj->nki", pk.R, platform_points(p_))  # R A_i^Q, (N, 3 legs, 3)
    A = pk.Q[:, None, :] + r
    k = A - B[None]
    rad = p_.l1**2 - k[..., 0] ** 2 - k[..., 1] ** 2
    if np.any(rad <= 0.0):
        n, leg = np.argwhere(rad <= 0.0)[0]
        margin = float(np.hypot(k[n, leg, 0], k[n, leg, 1]) - p_.l1)
        raise UnreachablePoseError(int(leg) + 1, float(t[n]), margin, int(n))
    h = np.sqrt(rad)
    p = k[..., 2] - h
    U = B[None] + p[..., None] * np.array([0.0, 0.0, 1.0])
    AU = A - U
    dA = pk.dQ[:, None, :] + cross(pk.omega[:, None, :], r)
    ddA = pk.ddQ[:, None, :] + cross(pk.alpha[:, None, :], r) + cross(
        pk.omega[:, None, :], cross(pk.omega[:, None, :], r))
    dp = np.einsum("nki,nki->nk", AU, dA) / h
    dAU = dA.copy()
    dAU[..., 2] -= dp
    ddp = (np.einsum("nki,nki->nk", dAU, dAU) + np.einsum("nki,nki->nk", AU, ddA)) / h
    return LegKinematics(p, dp, ddp, A, U, AU / p_.l1, dA, ddA)


def middle_leg_angles(R: np.ndarray) -> np.ndarray:
    """Angles (x, y, z) of the S_rx-S_ry-S_rz chain with R = Rx Ry Rz, shape (N, 3) [rad]."""
    qy = np.arcsin(np.clip(R[:, 0, 2], -1.0, 1.0))
    qx = np.arctan2(-R[:, 1, 2], R[:, 2, 2])
    qz = np.arctan2(-R[:, 0, 1], R[:, 0, 0])
    return np.stack([qx, qy, qz], axis=1)


def u_joint_angles(mech: Mechanism, e: np.ndarray) -> np.ndarray:
    """U-joint angles (U{i}_a, U{i}_b) for rod directions e, shape (N, 3, 2) [rad].

    The rod axis is R0_i Ry(alpha) Rx(beta) z = R0_i (sin a cos b, -sin b, cos a cos b).
    """
    local = np.einsum("kji,nkj->nki", u_joint_rotation(mech.params), e)  # R0^T e
    beta = -np.arcsin(np.clip(local[..., 1], -1.0, 1.0))
    alpha = np.arctan2(local[..., 0], local[..., 2])
    return np.stack([alpha, beta], axis=-1)


def tree_configurations(mech: Mechanism, motion: PlatformMotion) -> tuple[np.ndarray, LegKinematics,
                                                                            PlatformKinematics]:
    """Tree configurations q (N, nq) on the closure, with the leg and platform kinematics."""
    p_ = mech.params
    pk = platform_kinematics(motion, p_)
    legs = leg_kinematics(mech, pk, motion.t)
    q = np.zeros((len(motion), mech.chain.model.nq))
    q[:, mech.i_mid] = middle_leg_angles(pk.R)
    q[:, mech.i_slide] = motion.d - p_.d0
    q[:, mech.i_p] = legs.p - p_.p_home
    q[:, mech.i_u.reshape(-1)] = u_joint_angles(mech, legs.e).reshape(len(motion), 6)
    return q, legs, pk


def tree_state(mech: Mechanism, ws: Workspace, q: np.ndarray, omega: np.ndarray, alpha: np.ndarray,
               dQ: np.ndarray, ddQ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(v, a) of all tree joints for one sample from the platform's twist and acceleration.

    The middle leg's rates solve [Q'; omega] = J_Q v_mid (J_Q: the platform frame's 6x4
    LOCAL_WORLD_ALIGNED Jacobian in the middle-leg columns) and, at acceleration level,
    [Q''; alpha] = J_Q a_mid + drift; the legs' rates then satisfy J v = 0 and J a + gamma = 0.
    """
    model, data = mech.chain.model, ws.data
    ip = mech.i_platform_pose
    J = constraint_jacobian(mech.chain, ws, q)  # also leaves data.J (joint Jacobians) at q
    JQ = pin.getFrameJacobian(model, data, mech.platform_frame, LWA)[:, ip]
    # 6 equations, 4 unknowns, consistent by construction (Q = S + d w): normal equations are exact.
    v_mid = np.linalg.solve(JQ.T @ JQ, JQ.T @ np.concatenate([dQ, omega]))
    v = complete_velocity(mech.chain, ws, q, v_mid, ip, J)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    drift = pin.getFrameClassicalAcceleration(model, data, mech.platform_frame, LWA).vector
    a_mid = np.linalg.solve(JQ.T @ JQ, JQ.T @ (np.concatenate([ddQ, alpha]) - drift))
    a = complete_acceleration(mech.chain, ws, q, v, a_mid, ip, J)
    return v, a


def tree_states(mech: Mechanism, motion: PlatformMotion, ws: Workspace | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Consistent (q, v, a) of the whole tree at every sample, each shape (N, nv)."""
    ws = ws or Workspace.for_chain(mech.chain)
    q, _, pk = tree_configurations(mech, motion)
    v = np.zeros_like(q)
    a = np.zeros_like(q)
    for n in range(len(motion)):
        v[n], a[n] = tree_state(mech, ws, q[n], pk.omega[n], pk.alpha[n], pk.dQ[n], pk.ddQ[n])
    return q, v, a


def euler_zyz_from_rotation(R: np.ndarray) -> np.ndarray:
    """Z-Y-Z angles (phi1, phi2, phi3) of R with phi2 in (0, pi), shape (3,) [rad].

    Raises:
        ValueError: at phi2 = 0 (R = Rz), where only phi1 + phi3 is defined.
    """
    s2 = np.hypot(R[0, 2], R[1, 2])
    if s2 < 1e-12:
        raise ValueError("Z-Y-Z angles are singular at phi2 = 0: only phi1 + phi3 is defined")
    return np.array([np.arctan2(R[1, 2], R[0, 2]), np.arctan2(s2, R[2, 2]), np.arctan2(R[2, 1], -R[2, 0])])


@dataclass(frozen=True)
class ForwardKinematicsResult:
    """Platform pose from actuator positions: R ({Q} to {O}), Q [m] in {O}, the tree q, the residual."""

    R: np.ndarray
    Q: np.ndarray
    q: np.ndarray
    residual: float


def forward_kinematics(mech: Mechanism, p: np.ndarray, d: float | None = None, q_guess: np.ndarray | None = None,
                       ws: Workspace | None = None, tol: float = 1e-13, max_iter: int = 50
                       ) -> ForwardKinematicsResult:
    """Platform pose from the slider heights p (3,) [m] and the slide length d [m] (default d0).

    Newton-Raphson on the loop closure (generic :func:`solve_closure`) from ``q_guess`` (default: the
    home pose). Raises :class:`ClosureError` when it does not converge (unreachable p or a
    singular configuration).
    """
    p_ = mech.params
    ws = ws or Workspace.for_chain(mech.chain)
    model = mech.chain.model
    q0 = pin.neutral(model) if q_guess is None else np.array(q_guess, dtype=float)
    q0[mech.i_p] = np.asarray(p, dtype=float) - p_.p_home
    q0[mech.i_slide] = (p_.d0 if d is None else d) - p_.d0
    fixed = np.concatenate([mech.i_p, [mech.i_slide]])
    try:
        q = solve_closure(mech.chain, ws, q0, fixed, tol=tol, max_iter=max_iter)
    except ClosureError as exc:
        raise ClosureError(f"forward kinematics for p = {np.asarray(p).tolist()} m, d = {d} m: {exc}") from None
    pin.forwardKinematics(model, ws.data, q)
    pin.updateFramePlacements(model, ws.data)
    oMq = ws.data.oMf[mech.platform_frame]
    res = float(np.max(np.abs(loop_residual(mech.chain, ws, q))))
    return ForwardKinematicsResult(oMq.rotation.copy(), oMq.translation.copy(), q, res)


def velocity_jacobians(mech: Mechanism, motion: PlatformMotion, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The paper's Jacobians at sample n: (1J (3x3), 2J (4x4)), eqs. (4)-(7).

    Differentiating |A_i - U_i|^2 = l1^2 gives J1 [dphi; dl] = J2 [dp; dd] with
    f_ij = (A_i - U_i).(E_j x (A_i - S)) (E_j: column j of the Euler rate matrix),
    m_i = (A_i - U_i)_z and g_i = -(A_i - U_i).w. 2J = J1^-1 J2 maps (p1', p2', p3', d') to
    (phi1', phi2', phi3', l'); 1J = J3^-1 J4 maps (p1', p2', p3') to the Euler rates at fixed d.

    Raises:
        numpy.linalg.LinAlgError: at a singularity of the Euler angles (phi2 = 0) or of the mechanism.
    """
    one = motion.at(n)
    pk = platform_kinematics(one, mech.params)
    legs = leg_kinematics(mech, pk, one.t)
    E = euler_rate_matrix(one.phi)[0]
    AU = legs.A[0] - legs.U[0]
    AS = legs.A[0] - sphere_centre(mech.params)
    f = np.array([[AU[i] @ cross(E[:, j], AS[i]) for j in range(3)] for i in range(3)])
    m = AU[:, 2]
    g = -AU @ pk.R[0][:, 2]
    J1 = np.zeros((4, 4))
    J1[:3, :3], J1[3, 3] = f, 1.0
    J2 = np.zeros((4, 4))
    J2[:3, :3], J2[:3, 3], J2[3, 3] = np.diag(m), g, 1.0
    return np.linalg.solve(f, np.diag(m)), np.linalg.solve(J1, J2)
