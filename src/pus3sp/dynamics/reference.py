"""Inverse dynamics of the 3PUS-S(P) in both configurations, along a trajectory.

Unknown generalized forces: the three actuators P1..P3 and the slide. The slide's generalized force
u_s is the force along w on the platform that its joint must carry:

* configuration 1 (slide locked, v_s = a_s = 0): u_s = Fw, the locking (constraint) force;
* configuration 2 (slide free): the spring F_spring = F_pre + K (d0 - d) is a known generalized
  force, and u_s is the external force F_ext along w at Q. An external force along w at Q has a
  generalized force on the slide only (its moment about S vanishes, Q - S being parallel to w),
  so the solve determines it exactly; it is then applied as an external wrench on the platform
  to recover the middle leg's force F4 = Fu u + Fv v + Fw w with Fw = F_spring.

Signs (docs/model.md section 1): Fd_i is the force of actuator i on slider i along +z_O; the rod force
f_i > 0 is compression (rod i pushes the platform with f_i e_i at A_i); F4 is the force of the
middle leg on the platform, in {Q}; M4 its moment about Q, in {Q}; F_ext < 0 presses the
platform towards S.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.dynamics import (
    DEFAULT_RCOND,
    ExternalWrench,
    inverse_dynamics,
    joint_wrenches,
    selection_matrix,
)
from pus3sp.closedchain.kinematics import ClosureError, Workspace, constraint_jacobian
from pus3sp.closedchain.singular import PARALLEL, inconsistency, refine_sign_change, removable_limit
from pus3sp.dynamics.kinematics import tree_configurations, tree_state
from pus3sp.dynamics.singularities import (
    UNRESOLVED,
    SingularInstant,
    dedupe_instants,
    flag_parallel_bands,
    kind_of,
    sign_change_brackets,
)
from pus3sp.dynamics.wrench import wrench_condition, wrench_matrix
from pus3sp.model.mechanism import PLATFORM_FRAME, Mechanism
from pus3sp.motion.samples import PlatformMotion, check_locked_slide

COND_SINGULAR = 1e10  # cond of [S^T J^T] above which a sample is exactly singular (limit or no finite force)
FD_STEP_S = 1e-5  # time step of the finite differences d(A, b)/dt at a removable singularity [s]
LOOP_TOL = 1e-9  # largest accepted closure residual of a state [m, m/s, m/s^2]

MotionFunction = Callable[[np.ndarray], PlatformMotion]


class SingularityError(RuntimeError):
    """A singular sample cannot be resolved (no motion function to take its limit)."""


@dataclass(frozen=True)
class ForceTrajectory:
    """Inverse-dynamics results at N samples (see the module docstring for frames and signs).

    Arrays: t (N,) [s]; config (N,); p (N, 3) slider heights [m]; Fd (N, 3) [N]; rod_force (N, 3)
    [N, compression > 0]; rod_lateral (N, 3) [N] (the force component normal to the rod, zero
    for massless rods); F4_Q (N, 3) = (Fu, Fv, Fw) [N] in {Q}; M4_Q (N, 3) [N m] about Q in {Q};
    F_spring (N,) [N] (in configuration 1 the preload held inside the locked slide); F_ext (N,) [N];
    cond (N,) condition number of the platform's wrench matrix (:mod:`pus3sp.dynamics.wrench`);
    dynamics_residual (N,) [N]; loop_residual (N, 3): closure residuals at position, velocity and
    acceleration level [m, m/s, m/s^2] (reference engine: the cut-point gaps max |phi|, |J v|,
    |J a + gamma|; batched engine: the rod-length closures | |A_i - U_i| - l1 | and their rates);
    singular (N,) "", "removable", "parallel" or "unresolved" (see :mod:`pus3sp.dynamics.singularities`).
    singularities: the instants found, refined in time.
    """

    t: np.ndarray
    config: np.ndarray
    p: np.ndarray
    Fd: np.ndarray
    rod_force: np.ndarray
    rod_lateral: np.ndarray
    F4_Q: np.ndarray
    M4_Q: np.ndarray
    F_spring: np.ndarray
    F_ext: np.ndarray
    cond: np.ndarray
    dynamics_residual: np.ndarray
    loop_residual: np.ndarray
    singular: np.ndarray
    singularities: tuple[SingularInstant, ...]


def _tau_known(mech: Mechanism, config: int, d: float) -> np.ndarray:
    tau = np.zeros(mech.chain.model.nv)
    if config == 2:
        tau[mech.i_slide] = mech.params.spring_force(d)
    return tau


def force_system(mech: Mechanism, ws: Workspace, q: np.ndarray, v: np.ndarray, a: np.ndarray, config: int,
                 d: float) -> tuple[np.ndarray, np.ndarray]:
    """A = [S^T J^T] (13 x 13) and b = RNEA(q, v, a) - tau_spring of one sample."""
    model = mech.chain.model
    J = constraint_jacobian(mech.chain, ws, q)
    b = pin.rnea(model, ws.data, q, v, a) - _tau_known(mech, config, d)
    return np.hstack([selection_matrix(model.nv, mech.i_unknown).T, J.T]), b


def _system_at(mech: Mechanism, ws: Workspace, motion_fn: MotionFunction, t: np.ndarray
               ) -> list[tuple[np.ndarray, np.ndarray]]:
    mo = motion_fn(np.asarray(t, dtype=float))
    q, _, pk = tree_configurations(mech, mo)
    out = []
    for n in range(len(mo)):
        v, a = tree_state(mech, ws, q[n], pk.omega[n], pk.alpha[n], pk.dQ[n], pk.ddQ[n])
        out.append(force_system(mech, ws, q[n], v, a, int(mo.config[n]), float(mo.d[n])))
    return out


def derivative_stencil(motion_fn: MotionFunction, t: float, config: int, t_range: tuple[float, float]
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Times and weights of a finite-difference d/dt at t that stays in one configuration and in t_range.

    Fourth-order central differences (step FD_STEP_S) where both sides qualify, else the fourth-order
    one-sided stencil towards the side in the same configuration (step 10 FD_STEP_S: it amplifies
    round-off more, a larger step balances it). Returns (times (5,), weights (5,)).
    """
    h = FD_STEP_S
    probe = motion_fn(np.array([t - 2 * h, t + 2 * h])).config
    if t - 2 * h >= t_range[0] and t + 2 * h <= t_range[1] and np.all(probe == config):
        return t + h * np.array([-2.0, -1.0, 0.0, 1.0, 2.0]), np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / (12.0 * h)
    h = 10.0 * FD_STEP_S
    for side in (1.0, -1.0):
        end = t + side * 4 * h
        if t_range[0] <= end <= t_range[1] and np.all(motion_fn(np.array([t + side * h, end])).config == config):
            return t + side * h * np.arange(5.0), side * np.array([-25.0, 48.0, -36.0, 16.0, -3.0]) / (12.0 * h)
    raise SingularityError(f"cannot take the limit at the singular sample t = {t!r} s: no side of it stays in "
                           f"configuration {config} within the run {t_range} s for a finite difference")


def _time_derivative(mech: Mechanism, ws: Workspace, motion_fn: MotionFunction, t: float, config: int,
                     t_range: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """d(A, b)/dt at t (see :func:`derivative_stencil`)."""
    times, w = derivative_stencil(motion_fn, t, config, t_range)
    s = _system_at(mech, ws, motion_fn, times[w != 0.0])
    w = w[w != 0.0]
    dA = sum(wk * sk[0] for wk, sk in zip(w, s))
    db = sum(wk * sk[1] for wk, sk in zip(w, s))
    return dA, db


def inverse_dynamics_trajectory(mech: Mechanism, motion: PlatformMotion,
                                motion_fn: MotionFunction | None = None, *,
                                rcond: float = DEFAULT_RCOND, progress: Callable[[int, int], None] | None = None,
                                t_range: tuple[float, float] | None = None) -> ForceTrajectory:
    """Driving, rod, middle-leg, spring and external forces along a prescribed motion.

    Args:
        motion: the samples.
        motion_fn: the motion as a function of time, used to take the limit at removable
            singular samples and to refine singular instants; without it a singular sample raises
            :class:`SingularityError` and instants are located to the sample spacing only.
        progress: called as progress(done, total) every few hundred samples.
        t_range: the time span of the whole run (default: the samples' span, or unbounded for a
            single sample); derivatives at removable singular samples stay inside it.

    Raises:
        UnreachablePoseError, MotionError, SingularityError.
    """
    check_locked_slide(motion, mech.params.d0)
    ws = Workspace.for_chain(mech.chain)
    N = len(motion)
    q, legs, pk = tree_configurations(mech, motion)
    v, a = np.zeros_like(q), np.zeros_like(q)
    for n in range(N):
        v[n], a[n] = tree_state(mech, ws, q[n], pk.omega[n], pk.alpha[n], pk.dQ[n], pk.ddQ[n])
    if t_range is None:
        t_range = (float(motion.t[0]), float(motion.t[-1])) if N > 1 else (-np.inf, np.inf)
    out = {k: np.zeros((N, 3)) for k in ("Fd", "rod_force", "rod_lateral", "F4_Q", "M4_Q", "loop_residual")}
    F_spring, F_ext, resid = (np.zeros(N) for _ in range(3))
    cond = wrench_condition(wrench_matrix(mech.params, pk, legs))
    det_sign = np.zeros(N)
    singular = np.full(N, "", dtype=object)
    instants: list[SingularInstant] = []
    for n in range(N):
        cfg, d = int(motion.config[n]), float(motion.d[n])
        tk = _tau_known(mech, cfg, d)
        sol = inverse_dynamics(mech.chain, ws, q[n], v[n], a[n], mech.i_unknown, tau_known=tk, rcond=rcond)
        A, b = sol.A, sol.rhs
        if max(sol.loop_position, sol.loop_velocity, sol.loop_acceleration) > LOOP_TOL:
            raise ClosureError(
                f"the state at t = {float(motion.t[n])!r} s is off the loop closure (|phi| = {sol.loop_position:.2e} "
                f"m, |J v| = {sol.loop_velocity:.2e}, |J a + gamma| = {sol.loop_acceleration:.2e}): does the "
                "model match the parameters?")
        det_sign[n] = np.linalg.slogdet(A)[0]
        x = np.concatenate([sol.u, sol.lam])
        if sol.cond > COND_SINGULAR:
            incons = inconsistency(A, b, rcond)
            kind = kind_of(incons)
            instants.append(SingularInstant(float(motion.t[n]), kind, cfg, incons))
            singular[n] = kind
            if kind == PARALLEL:
                x = np.full_like(x, np.nan)  # no finite force exists; flagged, never silent
            elif motion_fn is None:
                raise SingularityError(
                    f"sample {n} (t = {float(motion.t[n])!r} s) is singular (cond = {sol.cond:.3e}); "
                    "pass motion_fn to take the continuous limit")
            else:
                dA, db = _time_derivative(mech, ws, motion_fn, float(motion.t[n]), cfg, t_range)
                x = removable_limit(A, b, dA, db, rcond)
        resid[n] = float(np.max(np.abs(A @ x - b))) if np.all(np.isfinite(x)) else np.inf
        u, lam = x[:4], x[4:].reshape(3, 3)
        out["Fd"][n] = u[:3]
        F_spring[n] = mech.params.spring_force(d)
        F_ext[n] = u[3] if cfg == 2 else 0.0
        e = legs.e[n]
        f = -np.einsum("ki,ki->k", e, lam)  # rod pushes the platform with f e = -lam
        out["rod_force"][n] = f
        out["rod_lateral"][n] = np.linalg.norm(-lam - f[:, None] * e, axis=1)
        out["loop_residual"][n] = (sol.loop_position, sol.loop_velocity, sol.loop_acceleration)
        if np.all(np.isfinite(x)):
            w = pk.R[n][:, 2]
            wrench = {PLATFORM_FRAME: ExternalWrench(tuple(F_ext[n] * w))} if cfg == 2 else None
            W = joint_wrenches(mech.chain, ws, q[n], v[n], a[n], x[4:], wrenches=wrench)[mech.i_slide + 1]
            out["F4_Q"][n], out["M4_Q"][n] = W[:3], W[3:]
        else:
            out["F4_Q"][n] = out["M4_Q"][n] = np.nan
        if progress is not None and (n % 250 == 0 or n == N - 1):
            progress(n + 1, N)

    instants += _sign_change_instants(mech, ws, motion, motion_fn, det_sign, singular, rcond)
    instants = dedupe_instants(instants, motion.t)
    flag_parallel_bands(instants, motion.t, cond, singular)
    return ForceTrajectory(t=motion.t.copy(), config=motion.config.copy(), p=legs.p, F_spring=F_spring,
                           F_ext=F_ext, cond=cond, dynamics_residual=resid, singular=singular.astype(str),
                           singularities=tuple(sorted(instants, key=lambda s: s.t_s)), **out)


def _sign_change_instants(mech: Mechanism, ws: Workspace, motion: PlatformMotion, motion_fn: MotionFunction | None,
                          det_sign: np.ndarray, singular: np.ndarray, rcond: float) -> list[SingularInstant]:
    """Instants where det A changes sign between two regular samples (a rank loss in between)."""
    found = []
    for k in sign_change_brackets(det_sign, singular, motion.config):
        t_lo, t_hi = float(motion.t[k]), float(motion.t[k + 1])
        cfg = int(motion.config[k])
        if motion_fn is None:  # neither located nor classified: a neighbour's system says nothing reliable
            found.append(SingularInstant(0.5 * (t_lo + t_hi), UNRESOLVED, cfg, float("nan")))
            continue

        def sign_at(t: float) -> float:
            (A, _b), = _system_at(mech, ws, motion_fn, np.array([t]))
            return float(np.linalg.slogdet(A)[0])

        t_s = refine_sign_change(sign_at, t_lo, t_hi, tol=1e-10)
        (A1, b1), = _system_at(mech, ws, motion_fn, np.array([t_s]))
        incons = inconsistency(A1, b1, rcond)
        found.append(SingularInstant(t_s, kind_of(incons), cfg, incons))
    return found

