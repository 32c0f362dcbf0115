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

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pus3sp.closedchain.singular import SingularKind, inconsistency, removable_limit
from pus3sp.dynamics.kinematics import (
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
from pus3sp.dynamics.wrench import wrench_blocks, wrench_factor
from pus3sp.errors import InputError, SingularityError
from pus3sp.model.geometry import base_points, platform_points
from pus3sp.model.mechanism import Mechanism
from pus3sp.model.slide_law import SlideLaw
from pus3sp.motion.laws import MotionLaw
from pus3sp.motion.samples import PlatformMotion, check_locked_slide
from pus3sp.params import MechanismParams
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances
from pus3sp.vectors import cross_c

ENGINE = "fast"
#: The two backends of the regular-sample arithmetic (the same numbers, see :func:`_evaluate`).
BACKENDS = ("numba", "numpy")
#: Runs shorter than this [samples] use numpy. Measured on this project's 2-core machine (fresh processes,
#: CPU time): importing numba and loading the compiled pass from its cache costs ~0.95 s, and the
#: compiled pass saves ~2.1 us a sample over numpy (0.7 against 2-3 us), so it pays from ~4.5e5 samples.
KERNEL_MIN_SAMPLES = 450_000


@dataclass(frozen=True)
class _Evaluation:
    """The regular-sample arithmetic of N samples (either backend), sample-major arrays.

    W (N, 6, 6), b (N, 6): the systems; x (N, 6): W^-1 b (non-finite where det W = 0); det, cond (N,);
    F_spring (N,); p, dp, ddp, e_z (N, 3): slider heights [m] along +z_O, their velocities [m/s] and
    accelerations [m/s^2], the rods' z components;
    closure (N, 3): rod-length residuals; Fd, F4, M4 (N, 3), F_ext, residual (N,): from x.
    """

    W: np.ndarray
    b: np.ndarray
    x: np.ndarray
    det: np.ndarray
    cond: np.ndarray
    F_spring: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray
    e_z: np.ndarray
    closure: np.ndarray
    Fd: np.ndarray
    F4: np.ndarray
    M4: np.ndarray
    F_ext: np.ndarray
    residual: np.ndarray


def _use_kernel() -> bool:
    """True when the compiled pass is available (numba installed, not disabled by PUS3SP_NUMBA=0)."""
    from pus3sp.dynamics import _kernel

    return _kernel.AVAILABLE


def backend_for(n_samples: int) -> tuple[str, str]:
    """The backend that costs least for a run of ``n_samples`` samples, and why: numpy below
    :data:`KERNEL_MIN_SAMPLES` (numba is then not even imported), the numba-compiled pass from there on
    where it is installed. Returns (``"numba"`` or ``"numpy"``, the reason in words)."""
    if n_samples < KERNEL_MIN_SAMPLES:
        return "numpy", (
            f"{n_samples} samples < {KERNEL_MIN_SAMPLES}: loading numba's compiled pass (~1 s) would cost more "
            "than it saves (~2 us a sample)"
        )
    if not _use_kernel():
        return "numpy", "numba is not installed or disabled (PUS3SP_NUMBA=0)"
    return "numba", f"{n_samples} samples >= {KERNEL_MIN_SAMPLES}: the compiled pass saves more than loading it costs"


def _kernel_wanted(backend: str | None) -> bool:
    """Whether ``backend`` (None: numba where installed) runs the compiled pass."""
    if backend is None:
        return _use_kernel()
    if backend not in BACKENDS:
        raise InputError(f"backend = {backend!r}: choose one of {', '.join(BACKENDS)}")
    if backend == "numba" and not _use_kernel():
        raise InputError("backend = 'numba': numba is not installed or disabled (PUS3SP_NUMBA=0); use 'numpy'")
    return backend == "numba"


def _evaluate(mech: Mechanism, motion: PlatformMotion, config: np.ndarray, kernel: bool | None = None) -> _Evaluation:
    """The regular-sample arithmetic at every sample of ``motion``, in configuration ``config`` (N,):
    compiled (:mod:`pus3sp.dynamics._kernel`) or numpy (:func:`_evaluate_numpy`), the same bits."""
    if kernel is None:
        kernel = _use_kernel()
    return _evaluate_kernel(mech, motion, config) if kernel else _evaluate_numpy(mech, motion, config)


def _evaluate_numpy(mech: Mechanism, motion: PlatformMotion, config: np.ndarray) -> _Evaluation:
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
    cfg2 = config == 2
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
    factor = wrench_factor(W, major=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = factor.solve(b)
    ddp, e_z = legs.ddp.T, legs.e[..., 2].T
    Fd, F4, M4, F_ext, resid = _forces(p, x, W, b, motion.d, cfg2, F_spring, ddp, e_z)
    return _Evaluation(
        W.transpose(2, 0, 1),
        b.T,
        x.T,
        factor.det,
        factor.condition(),
        F_spring,
        legs.p,
        legs.dp,
        ddp.T,
        e_z.T,
        legs.rod_length_residuals(p.l1),
        Fd.T,
        F4.T,
        M4.T,
        F_ext,
        resid,
    )


@functools.lru_cache(maxsize=8)
def _kernel_constants(p: MechanismParams, law: SlideLaw) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The compiled pass's constant inputs: scalars, B_i, A_i^Q and the inertia, by parameter set."""
    consts = np.array([p.l0, p.l1, p.l1**2, 1.0 / p.a, p.m, p.m * p.g, p.m_d, p.g, law.F_pre, law.K, law.d0])
    return consts, base_points(p), platform_points(p), np.ascontiguousarray(p.inertia_matrix)


def _evaluate_kernel(mech: Mechanism, motion: PlatformMotion, config: np.ndarray) -> _Evaluation:
    from pus3sp.dynamics import _kernel

    p = mech.params
    n = len(motion)
    consts, B, Aq, I_Q = _kernel_constants(p, mech.slide_law)
    cfg2 = np.ascontiguousarray(config == 2)
    f64 = [np.ascontiguousarray(a, dtype=float) for a in (motion.dphi, motion.ddphi, motion.d, motion.dd, motion.ddd)]
    out = _Evaluation(
        W=np.empty((n, 6, 6)),
        b=np.empty((n, 6)),
        x=np.empty((n, 6)),
        det=np.empty(n),
        cond=np.empty(n),
        F_spring=np.empty(n),
        p=np.empty((n, 3)),
        dp=np.empty((n, 3)),
        ddp=np.empty((n, 3)),
        e_z=np.empty((n, 3)),
        closure=np.empty((n, 3)),
        Fd=np.empty((n, 3)),
        F4=np.empty((n, 3)),
        M4=np.empty((n, 3)),
        F_ext=np.empty(n),
        residual=np.empty(n),
    )
    bad = _kernel.evaluate(
        np.cos(motion.phi),
        np.sin(motion.phi),
        *f64,
        cfg2,
        bool(cfg2.any()),
        consts,
        B,
        Aq,
        I_Q,
        *(getattr(out, name) for name in out.__dataclass_fields__),
    )
    if bad >= 0:  # let the numpy path name the leg and the time
        platform = platform_rotation_and_centre(motion, p)
        rod_geometry(mech, *platform, motion.t)
    return out


def _forces(
    p: MechanismParams,
    x: np.ndarray,
    W: np.ndarray,
    b: np.ndarray,
    d: np.ndarray,
    cfg2: np.ndarray,
    F_spring: np.ndarray,
    ddp: np.ndarray,
    e_z: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Fd, F4, M4 (3, n), F_ext and the dynamics residual (n,) from solutions x (6, n), component-major
    (W (6, 6, n), b (6, n), ddp and e_z (3, n)). NaN where no force is determined."""
    n = x.shape[1]
    F4 = np.empty((3, n))
    F4[:2] = x[3:5]
    np.copyto(F4[2], x[5])
    if cfg2.any():
        np.copyto(F4[2], F_spring, where=cfg2)
    unknown = ~np.isfinite(x[5])
    F4[:, unknown] = np.nan
    M4 = np.empty((3, n))
    np.multiply(d, F4[1], out=M4[0])
    np.multiply(-d, F4[0], out=M4[1])
    M4[2] = np.where(unknown, np.nan, 0.0)
    Fd = ddp + p.g
    Fd *= p.m_d
    Fd += x[:3] * e_z
    return Fd, F4, M4, np.where(cfg2, x[5], 0.0), _residuals(W, x, b)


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


def _evaluate_at(
    mech: Mechanism, law: MotionLaw, t: np.ndarray, config: np.ndarray, kernel: bool | None = None
) -> _Evaluation:
    """The systems at times t, each in the given configuration's law (one batched evaluation)."""
    return _evaluate(mech, law(np.asarray(t, dtype=float)), np.asarray(config), kernel)


def _det_at(mech: Mechanism, law: MotionLaw, t: np.ndarray, kernel: bool | None = None) -> np.ndarray:
    """det W at times t, shape (n,): W depends on the pose alone, so only the positions are computed
    (numpy path; the compiled pass computes everything, which costs less than numpy's positions)."""
    motion = law(np.asarray(t, dtype=float))
    if _use_kernel() if kernel is None else kernel:
        return _evaluate_kernel(mech, motion, motion.config).det
    R, Q = platform_rotation_and_centre(motion, mech.params)
    r, k, h, _ = rod_geometry(mech, R, Q, motion.t)
    e = np.empty_like(r)
    np.divide(k[:, :2], mech.params.l1, out=e[:, :2])
    np.divide(h, mech.params.l1, out=e[:, 2])
    A = r + Q[None]  # r = A - Q as the full path computes it, for the same bits
    return wrench_factor(wrench_blocks(mech.params, R, Q, A - Q[None], e), major=True).det


def _removable_limits(
    W: np.ndarray,
    b: np.ndarray,
    idx: np.ndarray,
    kinds: list[SingularKind],
    rem: np.ndarray,
    W_st: np.ndarray,
    b_st: np.ndarray,
    weights: np.ndarray,
    cond_st: np.ndarray,
    tol: Tolerances,
) -> tuple[np.ndarray, list[SingularKind]]:
    """Solutions x (n, 6) at the exactly singular samples idx (NaN but at the removable ones rem, where
    they are the continuous limit) and their kinds: ``indeterminate`` where the singularity is sustained
    over the stencil or not crossed at first order.

    W_st, b_st: the systems at the 5-point stencils of the removable samples, (5 n_rem, 6, 6) and
    (5 n_rem, 6), and their condition numbers (5 n_rem,).
    """
    kinds = list(kinds)
    x = np.full((idx.size, 6), np.nan)
    n_rem = rem.size
    Ws, bs = W_st.reshape(n_rem, 5, 6, 6), b_st.reshape(n_rem, 5, 6)
    dW = weights[:, 0, None, None] * Ws[:, 0]  # term by term, in a fixed order: the same bits in any batch
    db = weights[:, 0, None] * bs[:, 0]
    for k in range(1, 5):
        dW += weights[:, k, None, None] * Ws[:, k]
        db += weights[:, k, None] * bs[:, k]
    cond_st = cond_st.reshape(n_rem, 5)
    sustained = np.all((cond_st > tol.singular_cond) | (weights == 0.0), axis=1)
    for r, j in enumerate(rem):
        n = idx[j]
        if not sustained[r]:
            try:
                x[j] = removable_limit(W[n], b[n], dW[r], db[r], tol.rcond)
                continue
            except np.linalg.LinAlgError:  # not crossed at first order: the limit is not determined
                pass
        kinds[j] = SingularKind.INDETERMINATE
    return x, kinds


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
_X = np.cos(np.pi * np.arange(_NODES + 1, -1, -1) / (_NODES + 1))  # the nodes on [-1, 1], ascending, ends included
_TO_COEFFS = np.linalg.inv(np.polynomial.chebyshev.chebvander(_X, _NODES + 1))  # values at _X -> coefficients


def _refine(
    mech: Mechanism,
    law: MotionLaw,
    t_lo: np.ndarray,
    t_hi: np.ndarray,
    f_lo: np.ndarray,
    f_hi: np.ndarray,
    tol: float = 1e-12,
    kernel: bool | None = None,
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
    mid, half = 0.5 * (t_lo + t_hi), 0.5 * (t_hi - t_lo)
    ts = mid[:, None] + half[:, None] * _X[None]
    ts[:, 0], ts[:, -1] = t_lo, t_hi
    fs = np.empty_like(ts)
    fs[:, 0], fs[:, -1] = f_lo, f_hi
    fs[:, 1:-1] = _det_at(mech, law, ts[:, 1:-1].reshape(-1), kernel).reshape(n, _NODES)
    rows = np.arange(n)
    i = np.argmax(np.sign(fs[:, :-1]) * np.sign(fs[:, 1:]) <= 0, axis=1)  # the first interval with a sign change
    a, b, fa, fb = ts[rows, i], ts[rows, i + 1], fs[rows, i], fs[rows, i + 1]
    out = np.where(fa == 0.0, a, np.where(fb == 0.0, b, np.nan))
    guess = np.flatnonzero(np.isnan(out))
    x = _polynomial_zero(fs[guess] @ _TO_COEFFS.T, _X[i[guess]], _X[i[guess] + 1], fa[guess], fb[guess])
    out[guess] = mid[guess] + half[guess] * x
    todo = guess[~np.isfinite(out[guess])]
    guess = guess[np.isfinite(out[guess])]
    if guess.size:
        delta = 0.5 * tol
        g = _det_at(mech, law, np.concatenate([out[guess] - delta, out[guess] + delta]), kernel).reshape(2, -1)
        hit = (g[0] == 0.0) | (g[1] == 0.0)
        out[guess[hit]] = np.where(g[0] == 0.0, out[guess] - delta, out[guess] + delta)[hit]
        good = hit | ((np.sign(g[0]) == np.sign(fa[guess])) & (np.sign(g[1]) == np.sign(fb[guess])))
        todo = np.sort(np.concatenate([todo, guess[~good]]))
    if todo.size:
        out[todo] = _illinois(mech, law, a[todo], b[todo], fa[todo], fb[todo], tol, kernel=kernel)
    return out


def _polynomial_zero(
    coeffs: np.ndarray, a: np.ndarray, b: np.ndarray, fa: np.ndarray, fb: np.ndarray, max_iter: int = 100
) -> np.ndarray:
    """Zeros in [a, b] of Chebyshev series (coeffs (n, k), one series a row) whose values at a and b are
    taken as fa and fb (opposite signs), by the Illinois variant of regula falsi, all at once, to the
    resolution of x in [-1, 1]; shape (n,) (NaN where it does not converge)."""
    a, b, fa, fb = (np.array(v, dtype=float) for v in (a, b, fa, fb))
    x = np.full(a.size, np.nan)
    side = np.zeros(a.size)
    active = np.ones(a.size, dtype=bool)
    c = coeffs.T
    for _ in range(max_iter):
        k = np.flatnonzero(active)
        if not k.size:
            break
        x[k] = (a[k] * fb[k] - b[k] * fa[k]) / (fb[k] - fa[k])
        f = _chebval(x[k], c[:, k])
        upper = np.sign(f) == np.sign(fb[k])
        ku, kl = k[upper], k[~upper]
        fa[ku] = np.where(side[ku] == 1, 0.5 * fa[ku], fa[ku])
        b[ku], fb[ku], side[ku] = x[ku], f[upper], 1
        fb[kl] = np.where(side[kl] == -1, 0.5 * fb[kl], fb[kl])
        a[kl], fa[kl], side[kl] = x[kl], f[~upper], -1
        active[k[(f == 0.0) | (b[k] - a[k] <= 4e-16)]] = False
    x[active] = np.nan
    return x


def _chebval(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """sum_j c[j, i] T_j(x[i]) for every i (Clenshaw's recurrence), shape (n,)."""
    b1 = np.zeros_like(x)
    b2 = np.zeros_like(x)
    two_x = 2.0 * x
    for j in range(c.shape[0] - 1, 0, -1):
        b1, b2 = two_x * b1 - b2 + c[j], b1
    return x * b1 - b2 + c[0]


def _illinois(
    mech: Mechanism,
    law: MotionLaw,
    t_lo: np.ndarray,
    t_hi: np.ndarray,
    f_lo: np.ndarray,
    f_hi: np.ndarray,
    tol: float,
    max_iter: int = 60,
    kernel: bool | None = None,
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
        f = _det_at(mech, law, t[k], kernel)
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
    backend: str | None = None,
) -> ForceTrajectory:
    """The result of :func:`pus3sp.dynamics.reference.inverse_dynamics`, batched over samples (massless
    rods only).

    Args:
        motion: a :class:`MotionLaw` (sampled at ``t``, default its sample times) or a
            :class:`PlatformMotion` alone (see the reference engine for what a law adds).
        tol: the thresholds (the same in both engines).
        backend: ``"numba"`` (the compiled pass) or ``"numpy"``, the same numbers (to round-off); None:
            numba where it is installed. :func:`backend_for` chooses by the run's length.

    Raises:
        InputError: rods with mass (use the reference engine), an unknown backend or numba asked for
            where it is absent; SingularityError without a law.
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
    kernel = _kernel_wanted(backend)
    N = len(samples)
    ev = _evaluate(mech, samples, samples.config, kernel)
    cond, x, W, b = ev.cond, ev.x, ev.W, ev.b
    exact = cond > tol.singular_cond
    singular = np.full(N, "", dtype=object)
    instants: list[SingularInstant] = []
    null_dir = np.full((N, 6), np.nan)

    # Exactly singular samples: the kind from the inconsistency of the singular system.
    idx = np.flatnonzero(exact)
    incons = [inconsistency(W[n], b[n], tol.rcond) for n in idx]
    kinds = [kind_of(c, tol) for c in incons]
    rem = np.array([j for j, k in enumerate(kinds) if k is SingularKind.REMOVABLE], dtype=int)
    if rem.size and law is None:
        n = idx[rem[0]]
        raise SingularityError(
            f"sample {n} (t = {float(samples.t[n])!r} s) is singular "
            "; pass the motion as a MotionLaw to take the continuous limit"
        )
    # Sign changes of det W between two regular samples: a rank loss in between.
    det = ev.det
    brackets = np.array(sign_change_brackets(np.sign(det), exact, samples.config), dtype=int)
    located = np.zeros(0)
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
        located = _refine(
            mech,
            law,
            samples.t[brackets],
            samples.t[brackets + 1],
            det[brackets],
            det[brackets + 1],
            tol.instant_s,
            kernel,
        )
    # One batched evaluation of the systems at the removable samples' stencils and at the located instants.
    if rem.size or located.size:
        assert law is not None
        times, weights = np.zeros((0, 5)), np.zeros((0, 5))
        if rem.size:
            times, weights = _stencils(law, samples.t[idx[rem]], samples.config[idx[rem]], tol)
        located_cfg = samples.config[brackets] if located.size else np.zeros(0, dtype=int)
        configs = np.concatenate([np.repeat(samples.config[idx[rem]], 5), located_cfg])
        around = _evaluate_at(mech, law, np.concatenate([times.reshape(-1), located]), configs, kernel)
        n_st = times.size
        W_at, b_at = around.W, around.b
        for j in range(located.size):
            c = inconsistency(W_at[n_st + j], b_at[n_st + j], tol.rcond)
            instants.append(SingularInstant(float(located[j]), kind_of(c, tol), int(configs[n_st + j]), c))
        if rem.size:
            x[idx], kinds = _removable_limits(
                W, b, idx, kinds, rem, W_at[:n_st], b_at[:n_st], weights, around.cond[:n_st], tol
            )
    x[idx[[k is not SingularKind.REMOVABLE for k in kinds]]] = np.nan
    for j, n in enumerate(idx):
        if kinds[j] is SingularKind.INDETERMINATE:
            v = np.linalg.svd(W[n])[2][-1]
            null_dir[n] = v * np.sign(v[np.argmax(np.abs(v))])
    singular[idx] = [k.value for k in kinds]
    instants += [
        SingularInstant(float(samples.t[n]), k, int(samples.config[n]), c)
        for n, k, c in zip(idx, kinds, incons)
        if k is not SingularKind.INDETERMINATE
    ]
    instants += group_indeterminate(samples.t, samples.config, singular)
    instants = dedupe_instants(instants, samples.t)
    flag_parallel_bands(instants, samples.t, cond, singular, tol.band_cond)

    cfg2 = samples.config == 2
    Fd, F4, M4, F_ext, resid = ev.Fd, ev.F4, ev.M4, ev.F_ext, ev.residual
    if idx.size:  # the forces of the exactly singular samples from their limits (or NaN)
        forces = _forces(
            p,
            x[idx].T,
            W[idx].transpose(1, 2, 0),
            b[idx].T,
            samples.d[idx],
            cfg2[idx],
            ev.F_spring[idx],
            ev.ddp[idx].T,
            ev.e_z[idx].T,
        )
        for arr, new in zip((Fd, F4, M4), forces[:3]):
            arr[idx] = new.T
        F_ext[idx], resid[idx] = forces[3], forces[4]
    f = x[:, :3]
    if progress is not None:
        progress(N, N)
    return ForceTrajectory(
        t=samples.t.copy(),
        config=samples.config.copy(),
        p=ev.p,
        Fd=Fd,
        dp=ev.dp,
        ddp=ev.ddp,
        rod_force=f,
        rod_lateral=np.where(np.isfinite(f), 0.0, np.nan),
        F4_Q=F4,
        M4_Q=M4,
        F_spring=ev.F_spring,
        F_ext=F_ext,
        cond=cond,
        dynamics_residual=resid,
        closure_residual=ev.closure,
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
