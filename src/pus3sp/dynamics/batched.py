"""Batched inverse dynamics of the 3PUS-S(P): every sample at once with numpy, for long runs and sweeps.

Why not Pinocchio here: each Pinocchio call costs about a microsecond of Python overhead, so a
per-sample pipeline (kinematics, Jacobians, drift, RNEA, solve) costs ~200 RNEA calls per sample.
With massless rods and middle-leg links (the paper's model) the force problem reduces exactly to the
platform's Newton-Euler equations (a 6 x 6 system per sample, :mod:`pus3sp.dynamics.wrench`) and
the sliders' equations, which numpy batches over samples. The tests check that the results equal the
reference engine (:func:`pus3sp.dynamics.reference.inverse_dynamics`, Pinocchio RNEA + loop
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

from pus3sp.closedchain.singular import SingularKind, inconsistency, removable_limit
from pus3sp.dynamics.kinematics import LegKinematics, PlatformKinematics, leg_kinematics, platform_kinematics
from pus3sp.dynamics.results import ClosureMeasure, ForceTrajectory, SingularInstant
from pus3sp.dynamics.singularities import (
    dedupe_instants,
    derivative_stencil,
    flag_parallel_bands,
    group_indeterminate,
    kind_of,
    sign_change_brackets,
)
from pus3sp.dynamics.wrench import wrench_condition, wrench_inverse, wrench_matrix
from pus3sp.errors import InputError, SingularityError
from pus3sp.model.mechanism import Mechanism
from pus3sp.motion.laws import MotionLaw
from pus3sp.motion.samples import PlatformMotion, check_locked_slide
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances
from pus3sp.vectors import cross

ENGINE = "fast"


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
    F_spring = np.asarray(mech.slide_law.spring_force(motion.d), dtype=float)
    b[cfg2, :3] -= F_spring[cfg2, None] * pk.R[cfg2, :, 2]
    return _System(W, b, pk, legs, F_spring)


def _with_config(motion: PlatformMotion, config: np.ndarray) -> PlatformMotion:
    return PlatformMotion(motion.t, motion.phi, motion.dphi, motion.ddphi, motion.d, motion.dd, motion.ddd, config)


def _systems_at(mech: Mechanism, law: MotionLaw, t: np.ndarray, config: np.ndarray) -> _System:
    """The 6 x 6 systems at times t, each in the given configuration's law (one batched evaluation)."""
    return _system(mech, _with_config(law(np.asarray(t, dtype=float)), np.asarray(config)))


def _singular_samples(
    mech: Mechanism, motion: PlatformMotion, sys_: _System, idx: np.ndarray, law: MotionLaw | None, tol: Tolerances
) -> tuple[np.ndarray, list[SingularKind], list[float], np.ndarray]:
    """Solutions at exactly singular samples: the limit where removable, NaN otherwise.

    Returns (x (n, 6), kinds, inconsistencies, null directions (n, 6), NaN but where indeterminate).
    """
    x = np.full((idx.size, 6), np.nan)
    null = np.full((idx.size, 6), np.nan)
    incons = [inconsistency(sys_.W[n], sys_.b[n], tol.rcond) for n in idx]
    kinds = [kind_of(c, tol) for c in incons]
    rem = [j for j, k in enumerate(kinds) if k is SingularKind.REMOVABLE]
    if rem and law is None:
        n = idx[rem[0]]
        raise SingularityError(
            f"sample {n} (t = {float(motion.t[n])!r} s) is singular "
            "; pass the motion as a MotionLaw to take the continuous limit"
        )
    if rem:
        assert law is not None
        pairs = [derivative_stencil(law, float(motion.t[idx[j]]), int(motion.config[idx[j]]), tol) for j in rem]
        times, weights = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
        s = _systems_at(mech, law, times.reshape(-1), np.repeat(motion.config[idx[rem]], 5))
        dW = np.einsum("nk,nkij->nij", weights, s.W.reshape(len(rem), 5, 6, 6))
        db = np.einsum("nk,nki->ni", weights, s.b.reshape(len(rem), 5, 6))
        around = wrench_condition(s.W).reshape(len(rem), 5)
        sustained = np.all((around > tol.singular_cond) | (weights == 0.0), axis=1)
        for r, j in enumerate(rem):
            n = idx[j]
            if not sustained[r]:
                try:
                    x[j] = removable_limit(sys_.W[n], sys_.b[n], dW[r], db[r], tol.rcond)
                    continue
                except np.linalg.LinAlgError:  # not crossed at first order: the limit is not determined
                    pass
            kinds[j] = SingularKind.INDETERMINATE
            v = np.linalg.svd(sys_.W[n])[2][-1]
            null[j] = v * np.sign(v[np.argmax(np.abs(v))])
    return x, kinds, incons, null


def _refine(
    mech: Mechanism,
    law: MotionLaw,
    t_lo: np.ndarray,
    t_hi: np.ndarray,
    f_lo: np.ndarray,
    f_hi: np.ndarray,
    config: np.ndarray,
    tol: float = 1e-12,
    max_iter: int = 60,
) -> np.ndarray:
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
        f = np.linalg.det(_systems_at(mech, law, t[k], config[k]).W)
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


def inverse_dynamics(
    mech: Mechanism,
    motion: MotionLaw | PlatformMotion,
    t: np.ndarray | None = None,
    *,
    tol: Tolerances = DEFAULT_TOLERANCES,
    progress: Callable[[int, int], None] | None = None,
) -> ForceTrajectory:
    """The result of :func:`pus3sp.dynamics.reference.inverse_dynamics`, batched over samples (massless
    rods only).

    Args:
        motion: a :class:`MotionLaw` (sampled at ``t``, default its sample times) or a
            :class:`PlatformMotion` alone (see the reference engine for what a law adds).
        tol: the thresholds (the same in both engines).

    Raises:
        InputError: rods with mass (use the reference engine); SingularityError without a law.
    """
    p = mech.params
    if p.m_rod != 0.0:
        raise InputError(
            f"the batched engine assumes massless rods, but m_rod = {p.m_rod} kg; use the reference engine"
        )
    if isinstance(motion, MotionLaw):
        law: MotionLaw | None = motion
        samples = motion.sample(t)
    else:
        law, samples = None, motion
    check_locked_slide(samples, p.d0)
    N = len(samples)
    sys_ = _system(mech, samples)
    W, b, legs = sys_.W, sys_.b, sys_.legs
    W_inv = wrench_inverse(W)
    cond = wrench_condition(W, W_inv)
    exact = cond > tol.singular_cond
    x = np.einsum("nij,nj->ni", np.nan_to_num(W_inv), b)
    singular = np.full(N, "", dtype=object)
    instants: list[SingularInstant] = []
    null_dir = np.full((N, 6), np.nan)
    if exact.any():
        idx = np.flatnonzero(exact)
        x[idx], kinds, incons, null_dir[idx] = _singular_samples(mech, samples, sys_, idx, law, tol)
        singular[idx] = [k.value for k in kinds]
        instants += [
            SingularInstant(float(samples.t[n]), k, int(samples.config[n]), c)
            for n, k, c in zip(idx, kinds, incons)
            if k is not SingularKind.INDETERMINATE
        ]
        instants += group_indeterminate(samples.t, samples.config, singular)
    det = np.linalg.det(W)
    brackets = np.array(sign_change_brackets(np.sign(det), singular, samples.config), dtype=int)
    if brackets.size and law is None:  # neither located nor classified: a neighbour's system says nothing
        instants += [
            SingularInstant(
                0.5 * float(samples.t[k] + samples.t[k + 1]),
                SingularKind.UNRESOLVED,
                int(samples.config[k]),
                float("nan"),
            )
            for k in brackets
        ]
    elif brackets.size:
        assert law is not None
        cfg = samples.config[brackets]
        t_s = _refine(
            mech,
            law,
            samples.t[brackets],
            samples.t[brackets + 1],
            det[brackets],
            det[brackets + 1],
            cfg,
            tol=tol.instant_s,
        )
        at = _systems_at(mech, law, t_s, cfg)
        for j in range(brackets.size):
            c = inconsistency(at.W[j], at.b[j], tol.rcond)
            instants.append(SingularInstant(float(t_s[j]), kind_of(c, tol), int(cfg[j]), c))
    instants = dedupe_instants(instants, samples.t)
    flag_parallel_bands(instants, samples.t, cond, singular, tol.band_cond)

    cfg2 = samples.config == 2
    f = x[:, :3]
    F4 = np.stack([x[:, 3], x[:, 4], np.where(cfg2, sys_.F_spring, x[:, 5])], axis=1)
    F4[~np.isfinite(x[:, 5])] = np.nan
    d = samples.d
    finite = np.all(np.isfinite(x), axis=1)
    resid = np.where(finite, np.max(np.abs(np.einsum("nij,nj->ni", W, np.nan_to_num(x)) - b), axis=1), np.inf)
    if progress is not None:
        progress(N, N)
    return ForceTrajectory(
        t=samples.t.copy(),
        config=samples.config.copy(),
        p=legs.p,
        Fd=p.m_d * (legs.ddp + p.g) + f * legs.e[..., 2],
        rod_force=f,
        rod_lateral=np.where(np.isfinite(f), 0.0, np.nan),
        F4_Q=F4,
        M4_Q=np.stack([d * F4[:, 1], -d * F4[:, 0], np.where(np.isfinite(F4[:, 2]), 0.0, np.nan)], axis=1),
        F_spring=sys_.F_spring,
        F_ext=np.where(cfg2, x[:, 5], 0.0),
        cond=cond,
        dynamics_residual=resid,
        closure_residual=legs.rod_length_residuals(p.l1),
        closure_measure=ClosureMeasure.ROD_LENGTH,
        singular=singular.astype(str),
        singularities=tuple(sorted(instants, key=lambda s: s.t_s)),
        engine=ENGINE,
        null_direction=null_dir if np.any(np.isfinite(null_dir)) else None,
    )
