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
from pus3sp.dynamics.kinematics import (
    LegKinematics,
    PlatformKinematics,
    leg_kinematics,
    platform_kinematics,
    platform_rotation_and_centre,
    rod_geometry,
)
from pus3sp.dynamics.results import ClosureMeasure, ForceTrajectory, SingularInstant
from pus3sp.dynamics.singularities import (
    dedupe_instants,
    derivative_stencil,
    flag_parallel_bands,
    group_indeterminate,
    kind_of,
    sign_change_brackets,
)
from pus3sp.dynamics.wrench import WrenchFactor, wrench_blocks, wrench_factor
from pus3sp.errors import InputError, SingularityError
from pus3sp.model.mechanism import Mechanism
from pus3sp.motion.laws import MotionLaw
from pus3sp.motion.samples import PlatformMotion, check_locked_slide
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances
from pus3sp.vectors import cross_c

ENGINE = "fast"


@dataclass(frozen=True)
class _System:
    """The 6 x 6 systems of N samples, component-major (see :mod:`pus3sp.dynamics.wrench`)."""

    factor: WrenchFactor  # W (6, 6, N) and its closed-form factorisation
    b: np.ndarray  # (6, N)
    pk: PlatformKinematics
    legs: LegKinematics
    F_spring: np.ndarray  # (N,)

    @property
    def W(self) -> np.ndarray:
        """(N, 6, 6)."""
        return self.factor.W.transpose(2, 0, 1)

    @property
    def b_rows(self) -> np.ndarray:
        """(N, 6)."""
        return self.b.T


def _system(mech: Mechanism, motion: PlatformMotion) -> _System:
    p = mech.params
    pk = platform_kinematics(motion, p)
    legs = leg_kinematics(mech, pk, motion.t)
    R = pk.R.transpose(1, 2, 0)
    Q = pk.Q.T
    W = wrench_blocks(p, R, Q, legs.A.transpose(1, 2, 0) - Q[None], legs.e.transpose(1, 2, 0))
    b = np.empty((6, len(motion)))
    np.multiply(p.m, pk.ddQ.T, out=b[:3])
    b[2] += p.m * p.g
    F_spring = np.asarray(mech.slide_law.spring_force(motion.d), dtype=float)
    cfg2 = motion.config == 2
    if cfg2.any():
        b[:3] -= np.where(cfg2, F_spring, 0.0) * R[:, 2]
    # I_O alpha + omega x I_O omega with I_O = R I R^T, over a
    I_Q = p.inertia_matrix
    om, al = pk.omega.T, pk.alpha.T
    Rt = R.transpose(1, 0, 2)
    I_om = _rotate(R, _const_mv(I_Q, _rotate(Rt, om)))
    mom = _rotate(R, _const_mv(I_Q, _rotate(Rt, al)))
    mom += cross_c(om, I_om)
    np.multiply(mom, 1.0 / p.a, out=b[3:])
    return _System(wrench_factor(W, major=True), b, pk, legs, F_spring)


def _rotate(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """R x for component-major R (3, 3, N) and x (3, N)."""
    out = R[:, 0] * x[0]
    out += R[:, 1] * x[1]
    out += R[:, 2] * x[2]
    return out


def _const_mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x for one constant 3 x 3 matrix A and component-major x (3, N)."""
    out = A[:, 0, None] * x[0]
    out += A[:, 1, None] * x[1]
    out += A[:, 2, None] * x[2]
    return out


def _with_config(motion: PlatformMotion, config: np.ndarray) -> PlatformMotion:
    return PlatformMotion(motion.t, motion.phi, motion.dphi, motion.ddphi, motion.d, motion.dd, motion.ddd, config)


def _systems_at(mech: Mechanism, law: MotionLaw, t: np.ndarray, config: np.ndarray) -> _System:
    """The 6 x 6 systems at times t, each in the given configuration's law (one batched evaluation)."""
    return _system(mech, _with_config(law(np.asarray(t, dtype=float)), np.asarray(config)))


def _det_at(mech: Mechanism, law: MotionLaw, t: np.ndarray) -> np.ndarray:
    """det W at times t, shape (n,): W depends on the pose alone, so only the positions are computed."""
    motion = law(np.asarray(t, dtype=float))
    R, Q = platform_rotation_and_centre(motion, mech.params)
    r, k, h, _ = rod_geometry(mech, R, Q, motion.t)
    e = np.empty_like(r)
    np.divide(k[:, :2], mech.params.l1, out=e[:, :2])
    np.divide(h, mech.params.l1, out=e[:, 2])
    return wrench_factor(wrench_blocks(mech.params, R, Q, r, e), major=True).det


def _singular_samples(
    mech: Mechanism, motion: PlatformMotion, sys_: _System, idx: np.ndarray, law: MotionLaw | None, tol: Tolerances
) -> tuple[np.ndarray, list[SingularKind], list[float], np.ndarray]:
    """Solutions at exactly singular samples: the limit where removable, NaN otherwise.

    Returns (x (n, 6), kinds, inconsistencies, null directions (n, 6), NaN but where indeterminate).
    """
    x = np.full((idx.size, 6), np.nan)
    null = np.full((idx.size, 6), np.nan)
    W, b = sys_.W, sys_.b_rows
    incons = [inconsistency(W[n], b[n], tol.rcond) for n in idx]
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
        times, weights = _stencils(law, motion.t[idx[rem]], motion.config[idx[rem]], tol)
        s = _systems_at(mech, law, times.reshape(-1), np.repeat(motion.config[idx[rem]], 5))
        Ws, bs = s.W.reshape(len(rem), 5, 6, 6), s.b_rows.reshape(len(rem), 5, 6)
        dW = weights[:, 0, None, None] * Ws[:, 0]  # term by term, in a fixed order: the same bits in any batch
        db = weights[:, 0, None] * bs[:, 0]
        for k in range(1, 5):
            dW += weights[:, k, None, None] * Ws[:, k]
            db += weights[:, k, None] * bs[:, k]
        around = s.factor.condition().reshape(len(rem), 5)
        sustained = np.all((around > tol.singular_cond) | (weights == 0.0), axis=1)
        for r, j in enumerate(rem):
            n = idx[j]
            if not sustained[r]:
                try:
                    x[j] = removable_limit(W[n], b[n], dW[r], db[r], tol.rcond)
                    continue
                except np.linalg.LinAlgError:  # not crossed at first order: the limit is not determined
                    pass
            kinds[j] = SingularKind.INDETERMINATE
            v = np.linalg.svd(W[n])[2][-1]
            null[j] = v * np.sign(v[np.argmax(np.abs(v))])
    return x, kinds, incons, null


_CENTRAL = np.array([1.0, -8.0, 0.0, 8.0, -1.0])  # 12 h d/dt at the middle of 5 points, step h
_ONE_SIDED = np.array([-25.0, 48.0, -36.0, 16.0, -3.0])  # 12 h d/dt at the first of 5 points


def _stencils(law: MotionLaw, t: np.ndarray, config: np.ndarray, tol: Tolerances) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~pus3sp.dynamics.singularities.derivative_stencil` for many times at once: the same choice
    of stencil (central where both sides stay in the configuration, else one-sided towards the side that
    does), from one batched evaluation of the law's configurations. Returns (times (n, 5), weights (n, 5)).

    Raises:
        SingularityError: for a time with no valid stencil (the message of ``derivative_stencil``).
    """
    lo, hi = law.t_span
    h, H = tol.fd_step_s, 10.0 * tol.fd_step_s
    # probes: central t -+ 2h; forward t + H, t + 4H; backward t - H, t - 4H
    probes = np.stack([t - 2 * h, t + 2 * h, t + H, t + 4 * H, t - H, t - 4 * H], axis=1)
    spans = np.stack([(lo <= probes[:, 2 * k]) & (probes[:, 2 * k + 1] <= hi) for k in range(3)], axis=1)
    spans[:, 1:] = (lo <= probes[:, 3::2]) & (probes[:, 3::2] <= hi)  # one-sided: the far end in the span
    inside = np.repeat(spans, 2, axis=1)
    configs = np.zeros(probes.shape, dtype=int)
    if inside.any():
        configs[inside] = law(probes[inside]).config
    ok = spans & (configs[:, 0::2] == config[:, None]) & (configs[:, 1::2] == config[:, None])
    times = np.empty((t.size, 5))
    weights = np.empty((t.size, 5))
    for j in range(t.size):
        if ok[j, 0]:
            times[j], weights[j] = t[j] + h * np.array([-2.0, -1.0, 0.0, 1.0, 2.0]), _CENTRAL / (12.0 * h)
        elif ok[j, 1] or ok[j, 2]:
            side = 1.0 if ok[j, 1] else -1.0
            times[j], weights[j] = t[j] + side * H * np.arange(5.0), side * _ONE_SIDED / (12.0 * H)
        else:
            derivative_stencil(law, float(t[j]), int(config[j]), tol)  # raises, naming the time
            raise AssertionError("unreachable")  # pragma: no cover
    return times, weights


_NODES = 10  # interior Chebyshev points per bracket in the first evaluation of _refine


def _refine(
    mech: Mechanism,
    law: MotionLaw,
    t_lo: np.ndarray,
    t_hi: np.ndarray,
    f_lo: np.ndarray,
    f_hi: np.ndarray,
    tol: float = 1e-12,
) -> np.ndarray:
    """Zeros of det W(t) in brackets [t_lo, t_hi] with det values f_lo, f_hi of opposite signs, shape (n,) [s];
    each within tol / 2 of a sign change of det W.

    det W is smooth in t, so two batched evaluations usually suffice: det at _NODES interior Chebyshev
    points of every bracket, the zero of the interpolating polynomial (the endpoints included) in the
    interval where the values change sign, then det at that zero -+ tol / 2, which must change sign.
    Brackets where it does not (det too rough over the bracket for the polynomial) continue from that
    interval with the Illinois variant of regula falsi (:func:`_illinois`).
    """
    t_lo, t_hi, f_lo, f_hi = (np.array(x, dtype=float) for x in (t_lo, t_hi, f_lo, f_hi))
    n = t_lo.size
    x = np.cos(np.pi * np.arange(_NODES + 1, -1, -1) / (_NODES + 1))  # ascending, -1 and 1 included
    mid, half = 0.5 * (t_lo + t_hi), 0.5 * (t_hi - t_lo)
    ts = mid[:, None] + half[:, None] * x[None]
    ts[:, 0], ts[:, -1] = t_lo, t_hi
    fs = np.empty_like(ts)
    fs[:, 0], fs[:, -1] = f_lo, f_hi
    fs[:, 1:-1] = _det_at(mech, law, ts[:, 1:-1].reshape(-1)).reshape(n, _NODES)
    out = np.full(n, np.nan)
    a, b, fa, fb = (np.empty(n) for _ in range(4))
    for j in range(n):
        change = np.flatnonzero((np.sign(fs[j, :-1]) * np.sign(fs[j, 1:])) <= 0)
        i = int(change[0])
        if fs[j, i] == 0.0 or fs[j, i + 1] == 0.0:
            out[j] = ts[j, i] if fs[j, i] == 0.0 else ts[j, i + 1]
            continue
        a[j], b[j], fa[j], fb[j] = ts[j, i], ts[j, i + 1], fs[j, i], fs[j, i + 1]
        roots = np.polynomial.chebyshev.chebroots(np.polynomial.chebyshev.chebfit(x, fs[j], _NODES + 1))
        real = roots.real[np.abs(roots.imag) <= 1e-9]
        real = real[(real >= x[i]) & (real <= x[i + 1])]
        if real.size == 1:
            out[j] = mid[j] + half[j] * real[0]
    guess = np.flatnonzero(np.isfinite(out) & np.isfinite(a))
    todo = np.flatnonzero(~np.isfinite(out))
    if guess.size:
        delta = 0.5 * tol
        g = _det_at(mech, law, np.concatenate([out[guess] - delta, out[guess] + delta])).reshape(2, -1)
        left_ok = np.sign(g[0]) == np.sign(fa[guess])
        right_ok = np.sign(g[1]) == np.sign(fb[guess])
        hit = (g[0] == 0.0) | (g[1] == 0.0)
        out[guess[hit]] = np.where(g[0] == 0.0, out[guess] - delta, out[guess] + delta)[hit]
        bad = ~((left_ok & right_ok) | hit)
        todo = np.concatenate([todo, guess[bad]])
        out[guess[bad]] = np.nan
    todo = np.sort(todo[~np.isfinite(out[todo])])
    if todo.size:
        out[todo] = _illinois(mech, law, a[todo], b[todo], fa[todo], fb[todo], tol)
    return out


def _illinois(
    mech: Mechanism,
    law: MotionLaw,
    t_lo: np.ndarray,
    t_hi: np.ndarray,
    f_lo: np.ndarray,
    f_hi: np.ndarray,
    tol: float,
    max_iter: int = 60,
) -> np.ndarray:
    """Zeros of det W(t) in brackets by the Illinois variant of regula falsi, all brackets at once (each
    iteration evaluates the new points of every unfinished bracket in one batched call); each returned
    time lies in a final bracket of width <= tol."""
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
        f = _det_at(mech, law, t[k])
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
    factor, legs = sys_.factor, sys_.legs
    cond = factor.condition()
    exact = cond > tol.singular_cond
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = factor.solve(sys_.b)  # (6, N)
    x = xc.T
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
    det = factor.det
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
            tol=tol.instant_s,
        )
        at = _systems_at(mech, law, t_s, cfg)
        W_at, b_at = at.W, at.b_rows
        for j in range(brackets.size):
            c = inconsistency(W_at[j], b_at[j], tol.rcond)
            instants.append(SingularInstant(float(t_s[j]), kind_of(c, tol), int(cfg[j]), c))
    instants = dedupe_instants(instants, samples.t)
    flag_parallel_bands(instants, samples.t, cond, singular, tol.band_cond)

    cfg2 = samples.config == 2
    f = xc[:3].T
    F4 = np.empty((3, N))
    F4[:2] = xc[3:5]
    np.copyto(F4[2], xc[5])
    if cfg2.any():
        np.copyto(F4[2], sys_.F_spring, where=cfg2)
    unknown = ~np.isfinite(xc[5])
    F4[:, unknown] = np.nan
    d = samples.d
    M4 = np.empty((3, N))
    np.multiply(d, F4[1], out=M4[0])
    np.multiply(-d, F4[0], out=M4[1])
    M4[2] = np.where(unknown, np.nan, 0.0)
    e_z = legs.e[..., 2].T
    Fd = legs.ddp.T + p.g
    Fd *= p.m_d
    Fd += xc[:3] * e_z
    if progress is not None:
        progress(N, N)
    return ForceTrajectory(
        t=samples.t.copy(),
        config=samples.config.copy(),
        p=legs.p,
        Fd=Fd.T,
        rod_force=f,
        rod_lateral=np.where(np.isfinite(f), 0.0, np.nan),
        F4_Q=F4.T,
        M4_Q=M4.T,
        F_spring=sys_.F_spring,
        F_ext=np.where(cfg2, xc[5], 0.0),
        cond=cond,
        dynamics_residual=_residuals(factor.W, xc, sys_.b),
        closure_residual=legs.rod_length_residuals(p.l1),
        closure_measure=ClosureMeasure.ROD_LENGTH,
        singular=singular.astype(str),
        singularities=tuple(sorted(instants, key=lambda s: s.t_s)),
        engine=ENGINE,
        null_direction=null_dir if np.any(np.isfinite(null_dir)) else None,
    )


def _residuals(W: np.ndarray, x: np.ndarray, b: np.ndarray) -> np.ndarray:
    """max_i |(W x - b)_i| per sample for component-major W (6, 6, N), x and b (6, N), shape (N,);
    inf where x is not finite (no force exists or none is determined)."""
    out = np.zeros(x.shape[1])
    for i in range(6):
        r = W[i, 0] * x[0]
        for j in range(1, 6):
            r += W[i, j] * x[j]
        r -= b[i]
        np.abs(r, out=r)
        np.maximum(out, r, out=out)
    out[~np.isfinite(out)] = np.inf
    return out
