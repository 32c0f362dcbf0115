"""Batched inverse dynamics of the 3PUS-S(P): every sample at once with numpy, for long runs and sweeps.

Why not Pinocchio here: each Pinocchio call costs about a microsecond of Python overhead, so a
per-sample pipeline (kinematics, Jacobians, drift, RNEA, solve) costs ~200 RNEA calls per sample.
With massless rods and middle-leg links (the paper's model) the force problem reduces exactly to the
platform's Newton-Euler equations (a 6 x 6 system per sample, :mod:`pus3sp.dynamics.wrench`) and
the sliders' equations, which numpy batches over samples. The tests check that the results equal the
reference path (:func:`pus3sp.dynamics.reference.inverse_dynamics_trajectory`, Pinocchio RNEA + loop
closures) to the round-off the conditioning allows, and that both find the same singular instants.

Platform (world axes, moments about Q):
    sum_i f_i e_i + F4 + F_ext w = m (Q'' + g z),
    sum_i (A_i - Q) x f_i e_i + (S - Q) x F4 = I_O alpha + omega x I_O omega,  I_O = R I_Q R^T.
Sliders: Fd_i = m_d (p_i'' + g) + f_i e_iz.

Singular samples use the generic tools of :mod:`pus3sp.closedchain.singular` on the 6 x 6 system:
the removable limit with d(W, b)/dt from batched finite differences, the parallel instants by the
Illinois variant of regula falsi on det W(t).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pus3sp.closedchain.singular import REMOVABLE, inconsistency, removable_limit
from pus3sp.dynamics.kinematics import LegKinematics, leg_kinematics
from pus3sp.dynamics.reference import ForceTrajectory, MotionFunction, SingularityError, derivative_stencil
from pus3sp.dynamics.singularities import (
    UNRESOLVED,
    SingularInstant,
    dedupe_instants,
    flag_parallel_bands,
    kind_of,
    sign_change_brackets,
)
from pus3sp.dynamics.wrench import wrench_condition, wrench_inverse, wrench_matrix
from pus3sp.model.mechanism import Mechanism
from pus3sp.motion.samples import PlatformKinematics, PlatformMotion, check_locked_slide, platform_kinematics
from pus3sp.vectors import cross

SINGULAR_WRENCH_COND = 1e9  # above: the sample is exactly singular (limit, or no finite force)
RCOND = 1e-9


@dataclass(frozen=True)
class _System:
    W: np.ndarray  # (N, 6, 6)
    b: np.ndarray  # (N, 6)
    pk: PlatformKinematics
    legs: LegKinematics
    F_spring: np.ndarray  # (N,)


def _system(mech: Mechanism, motion: PlatformMotion) -> _System:
    p = mech.params
    pk = platform_kinematics(motion, p)
    legs = leg_kinematics(mech, pk, motion.t)
    W = wrench_matrix(p, pk, legs)
    I_O = pk.R @ p.inertia_matrix @ np.transpose(pk.R, (0, 2, 1))
    Iw = np.einsum("nij,nj->ni", I_O, pk.omega)
    b = np.empty((len(motion), 6))
    b[:, :3] = p.m * pk.ddQ
    b[:, 2] += p.m * p.g
    b[:, 3:] = (np.einsum("nij,nj->ni", I_O, pk.alpha) + cross(pk.omega, Iw)) / p.a
    cfg2 = motion.config == 2
    F_spring = p.spring_force(motion.d)
    b[cfg2, :3] -= F_spring[cfg2, None] * pk.R[cfg2, :, 2]
    return _System(W, b, pk, legs, F_spring)


def _stencils(motion_fn: MotionFunction, t: np.ndarray, config: np.ndarray, t_range: tuple[float, float]
              ) -> tuple[np.ndarray, np.ndarray]:
    """Finite-difference times and weights, shapes (n, 5), the same stencils as the reference path."""
    pairs = [derivative_stencil(motion_fn, float(tk), int(ck), t_range) for tk, ck in zip(t, config)]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


def _with_config(motion: PlatformMotion, config: np.ndarray) -> PlatformMotion:
    return PlatformMotion(motion.t, motion.phi, motion.dphi, motion.ddphi, motion.d, motion.dd, motion.ddd, config)


def _singular_samples(mech: Mechanism, motion: PlatformMotion, sys_: _System, idx: np.ndarray,
                      motion_fn: MotionFunction, t_range: tuple[float, float]
                      ) -> tuple[np.ndarray, list[SingularInstant]]:
    """Solutions at exactly singular samples: the limit where removable, NaN where parallel."""
    x = np.full((idx.size, 6), np.nan)
    instants = []
    times, weights = _stencils(motion_fn, motion.t[idx], motion.config[idx], t_range)
    st = motion_fn(times.reshape(-1))
    st = _with_config(st, np.repeat(motion.config[idx], 5))  # each stencil stays in its sample's configuration
    s = _system(mech, st)
    dW = np.einsum("nk,nkij->nij", weights, s.W.reshape(idx.size, 5, 6, 6))
    db = np.einsum("nk,nki->ni", weights, s.b.reshape(idx.size, 5, 6))
    for j, n in enumerate(idx):
        W, b = sys_.W[n], sys_.b[n]
        incons = inconsistency(W, b, RCOND)
        kind = kind_of(incons)
        instants.append(SingularInstant(float(motion.t[n]), kind, int(motion.config[n]), incons))
        if kind == REMOVABLE:
            x[j] = removable_limit(W, b, dW[j], db[j], RCOND)
    return x, instants


def _systems_at(mech: Mechanism, motion_fn: MotionFunction, t: np.ndarray, config: np.ndarray) -> _System:
    """The 6 x 6 systems at times t, each in the given configuration's law (one batched evaluation)."""
    return _system(mech, _with_config(motion_fn(np.asarray(t, dtype=float)), np.asarray(config)))


def _refine(mech: Mechanism, motion_fn: MotionFunction, t_lo: np.ndarray, t_hi: np.ndarray, f_lo: np.ndarray,
            f_hi: np.ndarray, config: np.ndarray, tol: float = 1e-12, max_iter: int = 60) -> np.ndarray:
    """Zeros of det W(t) in brackets [t_lo, t_hi] with det values f_lo, f_hi of opposite signs, shape (n,) [s].

    The Illinois variant of regula falsi, all brackets at once: each iteration evaluates the new points
    of every unfinished bracket in one batched call (a bisection would need ~35 evaluations for 1e-12 s
    from a 1 ms bracket, this needs about 8).
    """
    t_lo, t_hi, f_lo, f_hi = (np.array(x, dtype=float) for x in (t_lo, t_hi, f_lo, f_hi))
    side = np.zeros(t_lo.size)
    t = 0.5 * (t_lo + t_hi)
    active = np.ones(t_lo.size, dtype=bool)
    for _ in range(max_iter):
        t = np.where(active, (t_lo * f_hi - t_hi * f_lo) / (f_hi - f_lo), t)
        active &= (t_hi - t_lo) > tol
        if not active.any():
            break
        k = np.flatnonzero(active)
        f = np.linalg.det(_systems_at(mech, motion_fn, t[k], config[k]).W)
        hit = f == 0.0
        active[k[hit]] = False
        upper = (np.sign(f) == np.sign(f_hi[k])) & ~hit
        lower = ~upper & ~hit
        ku, kl = k[upper], k[lower]
        f_lo[ku] = np.where(side[ku] == 1, 0.5 * f_lo[ku], f_lo[ku])
        t_hi[ku], f_hi[ku], side[ku] = t[ku], f[upper], 1
        f_hi[kl] = np.where(side[kl] == -1, 0.5 * f_hi[kl], f_hi[kl])
        t_lo[kl], f_lo[kl], side[kl] = t[kl], f[lower], -1
    return t


def fast_force_trajectory(mech: Mechanism, motion: PlatformMotion, motion_fn: MotionFunction | None = None, *,
                          t_range: tuple[float, float] | None = None,
                          progress: Callable[[int, int], None] | None = None) -> ForceTrajectory:
    """The result of :func:`inverse_dynamics_trajectory`, batched over samples (massless rods only).

    Args:
        motion_fn: the motion as a function of time (needed at singular samples and to refine instants).
        t_range: the time span of the whole run (default: the samples' span).

    Raises:
        ValueError: rods with mass (use the reference path); SingularityError without motion_fn.
    """
    p = mech.params
    if p.m_rod != 0.0:
        raise ValueError(f"the batched engine assumes massless rods (m_rod = {p.m_rod}); use the reference engine")
    check_locked_slide(motion, p.d0)
    N = len(motion)
    span = t_range or ((float(motion.t[0]), float(motion.t[-1])) if N > 1 else (-np.inf, np.inf))
    sys_ = _system(mech, motion)
    W, b, legs = sys_.W, sys_.b, sys_.legs
    W_inv = wrench_inverse(W)
    cond = wrench_condition(W, W_inv)
    exact = cond > SINGULAR_WRENCH_COND
    x = np.einsum("nij,nj->ni", np.nan_to_num(W_inv), b)
    singular = np.full(N, "", dtype=object)
    instants: list[SingularInstant] = []
    if exact.any():
        idx = np.flatnonzero(exact)
        if motion_fn is None:
            raise SingularityError(f"sample {idx[0]} (t = {float(motion.t[idx[0]])!r} s) is singular "
                                   f"(cond = {cond[idx[0]]:.3e}); pass motion_fn to take the continuous limit")
        x[idx], found = _singular_samples(mech, motion, sys_, idx, motion_fn, span)
        singular[idx] = [s.kind for s in found]
        instants += found
    det = np.linalg.det(W)
    brackets = np.array(sign_change_brackets(np.sign(det), singular, motion.config), dtype=int)
    if brackets.size and motion_fn is None:  # neither located nor classified: a neighbour's system says nothing
        instants += [SingularInstant(0.5 * float(motion.t[k] + motion.t[k + 1]), UNRESOLVED,
                                     int(motion.config[k]), float("nan")) for k in brackets]
    elif brackets.size:
        cfg = motion.config[brackets]
        t_s = _refine(mech, motion_fn, motion.t[brackets], motion.t[brackets + 1], det[brackets],
                      det[brackets + 1], cfg)
        at = _systems_at(mech, motion_fn, t_s, cfg)
        for j in range(brackets.size):
            incons = inconsistency(at.W[j], at.b[j], RCOND)
            instants.append(SingularInstant(float(t_s[j]), kind_of(incons), int(cfg[j]), incons))
    instants = dedupe_instants(instants, motion.t)
    flag_parallel_bands(instants, motion.t, cond, singular)

    cfg2 = motion.config == 2
    f = x[:, :3]
    F4 = np.stack([x[:, 3], x[:, 4], np.where(cfg2, sys_.F_spring, x[:, 5])], axis=1)
    d = motion.d
    finite = np.all(np.isfinite(x), axis=1)
    resid = np.where(finite, np.max(np.abs(np.einsum("nij,nj->ni", W, np.nan_to_num(x)) - b), axis=1), np.inf)
    loop = legs.rod_length_residuals(p.l1)
    if progress is not None:
        progress(N, N)
    return ForceTrajectory(
        t=motion.t.copy(), config=motion.config.copy(), p=legs.p,
        Fd=p.m_d * (legs.ddp + p.g) + f * legs.e[..., 2], rod_force=f, rod_lateral=np.zeros((N, 3)),
        F4_Q=F4, M4_Q=np.stack([d * F4[:, 1], -d * F4[:, 0], np.zeros(N)], axis=1),  # (0, 0, -d) x F4 in {Q}
        F_spring=sys_.F_spring, F_ext=np.where(cfg2, x[:, 5], 0.0), cond=cond, dynamics_residual=resid,
        loop_residual=loop, singular=singular.astype(str),
        singularities=tuple(sorted(instants, key=lambda s: s.t_s)))
