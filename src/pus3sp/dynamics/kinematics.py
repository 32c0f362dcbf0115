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

from pus3sp.closedchain.one_state import (
    ChainState,
    chain_state,
    dependent_acceleration,
    dependent_velocity,
    loop_residual,
    solve_closure,
)
from pus3sp.closedchain.workspace import Workspace
from pus3sp.errors import ClosureError, UnreachablePoseError
from pus3sp.model.geometry import base_points, platform_points, sphere_centre, u_joint_rotation
from pus3sp.model.mechanism import Mechanism
from pus3sp.motion.euler import angle_trig, angular_rates_components, euler_rate_matrix, rotation_components
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import MechanismParams
from pus3sp.vectors import cross, cross_c


@dataclass(frozen=True)
class PlatformKinematics:
    """Pose, twist and acceleration of the platform at N samples, all in {O}.

    R (N, 3, 3); omega, alpha (N, 3) [rad/s, rad/s^2]; Q, dQ, ddQ (N, 3) [m, m/s, m/s^2]:
    position, velocity and classical acceleration of the platform centre Q. (The arrays are views of
    component-major arrays, see :mod:`pus3sp.vectors`: ``pk.omega.T`` is (3, N) with contiguous rows.)
    """

    R: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    Q: np.ndarray
    dQ: np.ndarray
    ddQ: np.ndarray


def _rows(x: np.ndarray) -> np.ndarray:
    """(N, k) samples as a component-major (k, N) array with contiguous rows."""
    return np.ascontiguousarray(np.asarray(x, dtype=float).T)


def platform_kinematics(motion: PlatformMotion, mech: MechanismParams) -> PlatformKinematics:
    """R, omega, alpha and Q, Q', Q'' from the Euler angles and d (eqs. (1), (10)-(14), corrected).

    Q = S + d w; Q' = d' w + d omega x w; Q'' = d'' w + 2 d' omega x w + d (alpha x w + omega x (omega x w)).
    """
    c, s = angle_trig(motion.phi)
    R = rotation_components(c, s)
    om, al = angular_rates_components(c, s, _rows(motion.dphi), _rows(motion.ddphi))
    assert al is not None
    w = R[:, 2]
    d, dd, ddd = motion.d, motion.dd, motion.ddd
    om_w = cross_c(om, w)  # dw/dt
    Q = d * w
    Q[2] += mech.l0
    dQ = dd * w
    dQ += d * om_w
    acc = cross_c(al, w)
    acc += cross_c(om, om_w)
    acc *= d
    ddQ = ddd * w
    ddQ += (2.0 * dd) * om_w
    ddQ += acc
    return PlatformKinematics(R.transpose(2, 0, 1), om.T, al.T, Q.T, dQ.T, ddQ.T)


def platform_rotation_and_centre(motion: PlatformMotion, mech: MechanismParams) -> tuple[np.ndarray, np.ndarray]:
    """R (3, 3, N) and Q (3, N), component-major: the pose part of :func:`platform_kinematics` alone."""
    R = rotation_components(*angle_trig(motion.phi))
    Q = motion.d * R[:, 2]
    Q[2] += mech.l0
    return R, Q


@dataclass(frozen=True)
class LegKinematics:
    """Actuator motion and rod geometry of the three PUS legs at N samples ({O} axes).

    p, dp, ddp: slider heights and derivatives, shape (N, 3) [m, m/s, m/s^2];
    A, U: attachment points A_i and U-joint centres U_i, shape (N, 3, 3) [m] (axis 1 = leg);
    e: unit rod vectors from U_i to A_i, shape (N, 3, 3);
    dA, ddA: velocity and acceleration of A_i, shape (N, 3, 3) [m/s, m/s^2].
    (Views of component-major arrays: ``legs.A.transpose(1, 2, 0)`` is (leg, axis, N).)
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
        A, U = _legs_major(self.A), _legs_major(self.U)
        dA, ddA = _legs_major(self.dA), _legs_major(self.ddA)
        AU = A - U  # (leg, axis, N)
        dz = dA[:, 2] - self.dp.T
        ddz = ddA[:, 2] - self.ddp.T
        x, y, z = AU[:, 0], AU[:, 1], AU[:, 2]
        pos = x * x
        pos += y * y
        pos += z * z
        np.sqrt(pos, out=pos)
        pos -= l1
        vel = x * dA[:, 0]
        vel += y * dA[:, 1]
        vel += z * dz
        acc = dA[:, 0] * dA[:, 0]
        acc += dA[:, 1] * dA[:, 1]
        acc += dz * dz
        acc += x * ddA[:, 0]
        acc += y * ddA[:, 1]
        acc += z * ddz
        out = np.empty((3, pos.shape[1]))
        for k, r in enumerate((pos, vel, acc)):
            np.abs(r, out=r)
            np.maximum(np.maximum(r[0], r[1], out=out[k]), r[2], out=out[k])
        out[1:] /= l1
        return out.T


def _legs_major(x: np.ndarray) -> np.ndarray:
    """(N, leg, axis) as (leg, axis, N) (a view when x is one of :class:`LegKinematics`' arrays)."""
    return x.transpose(1, 2, 0)


def rod_geometry(
    mech: Mechanism, R: np.ndarray, Q: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Closed-form leg inverse kinematics at position level, component-major.

    Args: R (3, 3, N), Q (3, N) of the platform; t (N,) [s] (for the error message).
    Returns: r = A_i - Q (leg, axis, N), k = A_i - B_i (leg, axis, N), h = (A_i - U_i)_z (leg, N) and
        p (leg, N) [m].

    Raises:
        UnreachablePoseError: naming the first leg and time at which l1^2 < k_i1^2 + k_i2^2.
    """
    p_ = mech.params
    B = base_points(p_)
    Aq = platform_points(p_)
    # r_i = R A_i^Q: (leg, axis, N)
    r = Aq[:, 0, None, None] * R[None, :, 0]
    r += Aq[:, 1, None, None] * R[None, :, 1]
    r += Aq[:, 2, None, None] * R[None, :, 2]
    k = r + Q[None]
    k -= B[:, :, None]
    rad = k[:, 0] * k[:, 0]
    rad += k[:, 1] * k[:, 1]
    np.subtract(p_.l1**2, rad, out=rad)
    if not np.all(rad > 0.0):
        leg, n = np.argwhere(~(rad > 0.0))[np.argmin(np.argwhere(~(rad > 0.0))[:, 1])]
        margin = float(np.hypot(k[leg, 0, n], k[leg, 1, n]) - p_.l1)
        raise UnreachablePoseError(int(leg) + 1, float(t[n]), margin, int(n))
    h = np.sqrt(rad, out=rad)
    p = k[:, 2] - h
    return r, k, h, p


def leg_kinematics(mech: Mechanism, pk: PlatformKinematics, t: np.ndarray) -> LegKinematics:
    """Closed-form leg inverse kinematics, vectorised over samples.

    From |A_i - U_i| = l1 with U_i = B_i + p_i z:
    p_i' = (A_i - U_i).A_i' / (A_i - U_i)_z and
    p_i'' = (|A_i' - U_i'|^2 + (A_i - U_i).A_i'') / (A_i - U_i)_z.

    Raises:
        UnreachablePoseError: naming the first leg and time at which l1^2 < k_i1^2 + k_i2^2.
    """
    p_ = mech.params
    R = pk.R.transpose(1, 2, 0)
    Q, dQ, ddQ, om, al = (x.T for x in (pk.Q, pk.dQ, pk.ddQ, pk.omega, pk.alpha))
    r, k, h, p = rod_geometry(mech, R, Q, t)
    B = base_points(p_)
    A = r + Q[None]
    U = np.empty_like(A)
    U[:, :2] = B[:, :2, None]
    np.add(B[:, 2, None], p, out=U[:, 2])
    e = np.empty_like(A)  # (A - U) / l1 = (k_x, k_y, h) / l1
    np.divide(k[:, :2], p_.l1, out=e[:, :2])
    np.divide(h, p_.l1, out=e[:, 2])
    om_l, al_l = om[:, None], al[:, None]  # broadcast over the legs
    om_r = cross_c(om_l, r.transpose(1, 0, 2)).transpose(1, 0, 2)  # omega x r_i, (leg, axis, N)
    dA = om_r + dQ[None]
    ddA = cross_c(al_l, r.transpose(1, 0, 2)).transpose(1, 0, 2)
    ddA += cross_c(om_l, om_r.transpose(1, 0, 2)).transpose(1, 0, 2)
    ddA += ddQ[None]
    # p' = (A - U).A' / h and p'' = (|A' - U'|^2 + (A - U).A'') / h, with A - U = (k_x, k_y, h)
    dp = k[:, 0] * dA[:, 0]
    dp += k[:, 1] * dA[:, 1]
    dp /= h
    dp += dA[:, 2]
    dz = dA[:, 2] - dp
    ddp = dA[:, 0] * dA[:, 0]
    ddp += dA[:, 1] * dA[:, 1]
    ddp += dz * dz
    ddp += k[:, 0] * ddA[:, 0]
    ddp += k[:, 1] * ddA[:, 1]
    ddp /= h
    ddp += ddA[:, 2]
    return LegKinematics(
        p.T,
        dp.T,
        ddp.T,
        A.transpose(2, 0, 1),
        U.transpose(2, 0, 1),
        e.transpose(2, 0, 1),
        dA.transpose(2, 0, 1),
        ddA.transpose(2, 0, 1),
    )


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


def tree_configurations(
    mech: Mechanism, motion: PlatformMotion
) -> tuple[np.ndarray, LegKinematics, PlatformKinematics]:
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


def platform_tree_state(
    mech: Mechanism, ws: Workspace, q: np.ndarray, omega: np.ndarray, alpha: np.ndarray, dQ: np.ndarray, ddQ: np.ndarray
) -> tuple[ChainState, np.ndarray]:
    """The tree's state at q with its velocity, and its acceleration a (nv,), from the platform's motion.

    The middle leg's rates solve [Q'; omega] = J_Q v_mid (J_Q: the platform frame's 6x4
    LOCAL_WORLD_ALIGNED Jacobian in the middle-leg columns) and, at acceleration level,
    [Q''; alpha] = J_Q a_mid + drift; the legs' rates then satisfy J v = 0 and J a + gamma = 0.
    Two Pinocchio passes: the Jacobians at q, then the drifts at (q, v).
    """
    ip = mech.i_platform_pose
    pf = mech.platform_frame
    pos = chain_state(mech.chain, ws, q, frames=(pf,))
    JQ = pos.frame_jacobians[pf][:, ip]
    # 6 equations, 4 unknowns, consistent by construction (Q = S + d w): normal equations are exact.
    normal = JQ.T @ JQ
    v = dependent_velocity(pos.J, np.linalg.solve(normal, JQ.T @ np.concatenate([dQ, omega])), ip)
    state = pos.with_velocity(v)
    assert state.gamma is not None
    a_mid = np.linalg.solve(normal, JQ.T @ (np.concatenate([ddQ, alpha]) - state.frame_drifts[pf]))
    return state, dependent_acceleration(state.J, state.gamma, a_mid, ip)


def tree_state(
    mech: Mechanism, ws: Workspace, q: np.ndarray, omega: np.ndarray, alpha: np.ndarray, dQ: np.ndarray, ddQ: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(v, a) of all tree joints for one sample from the platform's twist and acceleration
    (see :func:`platform_tree_state`)."""
    state, a = platform_tree_state(mech, ws, q, omega, alpha, dQ, ddQ)
    assert state.v is not None
    return state.v, a


def tree_states(
    mech: Mechanism, motion: PlatformMotion, ws: Workspace | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Consistent (q, v, a) of the whole tree at every sample, each shape (N, nv)."""
    ws = ws or Workspace.for_chain(mech.chain)
    q, _, pk = tree_configurations(mech, motion)
    v = np.zeros_like(q)
    a = np.zeros_like(q)
    for n in range(len(motion)):
        v[n], a[n] = tree_state(mech, ws, q[n], pk.omega[n], pk.alpha[n], pk.dQ[n], pk.ddQ[n])
    return q, v, a


@dataclass(frozen=True)
class ForwardKinematicsResult:
    """Platform pose from actuator positions: R ({Q} to {O}), Q [m] in {O}, the tree q, the residual."""

    R: np.ndarray
    Q: np.ndarray
    q: np.ndarray
    residual: float


def forward_kinematics(
    mech: Mechanism,
    p: np.ndarray,
    d: float | None = None,
    q_guess: np.ndarray | None = None,
    ws: Workspace | None = None,
    tol: float = 1e-13,
    max_iter: int = 50,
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
