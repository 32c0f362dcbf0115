"""Forward simulation of any closed chain under known actuator forces, and the error it may show.

The chain is the tree of :class:`~pus3sp.closedchain.chain.ClosedChain` closed by its cuts; every quantity is
the closed-chain engine's (:func:`~pus3sp.closedchain.states.states_at`: the loop Jacobian J and drift gamma;
:func:`~pus3sp.closedchain.systems.force_systems`: one RNEA pass with the loads and the passive forces). The
dynamics, in v's space ({world} axes for the loops, SI units)::

    M(q) a + b0(q, v, t) = S_U^T u(t) + J^T lambda,     J a + gamma = 0

with b0 = RNEA(q, v, 0, f_ext) - tau_passive (Pinocchio's ``crba`` gives M; ``armature`` included in both),
u the generalized forces of the unknown joints U (the actuators) and lambda the cut wrenches. Rows of J
redundant to within the data's rounding (a planar loop cut by a ball joint: its normal) carry no equation:
the KKT system is solved on J's r = rank J leading left singular directions (r fixed by the first state).

**Integration.** Classical Runge-Kutta 4 (:func:`pus3sp.simulation.integrators.rk4_step`) on (delta, v) in
the chart q = integrate(q_n, delta) about the step's start (delta' = dIntegrate(q_n, delta)^-1 v: exact on
one-dof joints, fourth order on balls and free bodies as well). After every step the loop drift is
projected away: q by Newton on the closure with minimum-norm steps (:func:`~pus3sp.closedchain.one_state.
solve_closure`, nothing held, to 1e-13 m), v by the M-orthogonal projection onto J v = 0.

**Forces between samples** (:class:`SampledForces`): piecewise cubic through the four nearest samples
(Lagrange; exact at the samples). Its error on [t_k, t_k+1] is at most max |w(t)| / 4! max |u''''| with
w(t) = prod (t - t_i) over the four nodes (Cauchy's remainder). max |u''''| is estimated from the samples:
the largest fourth divided difference (24 u[t_j .. t_j+4], u'''' somewhere in its window) of the four
windows around the stencil, plus twice the largest change between neighbouring ones (a divided difference
falls short of the crest it straddles by about that change).

**What that allows** (:func:`deviation_bound`): to first order a force error e(s) moves the independent
coordinates by the integral of Phi(t, s) B(s) e(s) ds, Phi the state-transition matrix of the reduced
(independent-coordinate) dynamics linearised along the prescribed motion and B(s) = d a_I / d u. With
|e_j| <= E_j the deviation is at most the integral of sum_j |[Phi(t, s) B(s)]_ij| E_j(s) ds (trapezoidal
rule on the samples). The linearisation comes from central differences (1e-6 rad or m) of the engine's
forward dynamics on the constraint manifold (the dependent joints re-closed by Newton) at every sample.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.loads import LinkLoad
from pus3sp.closedchain.one_state import solve_closure
from pus3sp.closedchain.passive import PassiveElements, passive_forces
from pus3sp.closedchain.states import dependent_rates, states_at
from pus3sp.closedchain.systems import force_systems
from pus3sp.closedchain.workspace import Workspace, default_workspace
from pus3sp.errors import ClosureError, InputError, SimulationError
from pus3sp.simulation.integrators import rk4_step

PROJECTION_TOL_M = 1e-13
FD_STEP = 1e-6  # central-difference step of the linearisation [rad or m, rad/s or m/s]


@dataclass(frozen=True)
class SampledForces:
    """Generalized forces known at samples, interpolated piecewise cubic (module docstring).

    Attributes:
        t: sample times (N,) [s], strictly increasing, N >= 5; u: the forces there (N, na) [N m or N].
    """

    t: np.ndarray
    u: np.ndarray

    def __post_init__(self) -> None:
        t, u = np.asarray(self.t, dtype=float), np.asarray(self.u, dtype=float)
        if t.ndim != 1 or t.size < 5 or u.shape[0] != t.size or not np.all(np.diff(t) > 0):
            raise InputError(f"forces at {t.size} samples: need at least 5, at strictly increasing times")
        if not np.all(np.isfinite(u)):
            raise InputError("forces: every sample needs a finite value")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "u", u.reshape(t.size, -1))

    def _stencil(self, k: int) -> int:
        return min(max(k - 1, 0), self.t.size - 4)

    def __call__(self, tt: float) -> np.ndarray:
        """u(tt) (na,); tt within [t_0, t_N-1] (clipped to it)."""
        t = self.t
        k = int(np.clip(np.searchsorted(t, tt, side="right") - 1, 0, t.size - 2))
        c = self._coefficients[k]  # (4, na), powers of (tt - t_k), highest first
        x = tt - t[k]
        return ((c[0] * x + c[1]) * x + c[2]) * x + c[3]

    @property
    def _coefficients(self) -> np.ndarray:
        """Per interval k, the cubic through the four nodes of its stencil in powers of (t - t_k): (N - 1, 4, na)."""
        cached = self.__dict__.get("_coef")
        if cached is None:
            t = self.t
            cached = np.empty((t.size - 1, 4, self.u.shape[1]))
            for k in range(t.size - 1):
                s = self._stencil(k)
                V = np.vander(t[s : s + 4] - t[k], 4)
                cached[k] = np.linalg.solve(V, self.u[s : s + 4])
            object.__setattr__(self, "_coef", cached)
        return cached

    def error_bound(self) -> np.ndarray:
        """The interpolation error bound on every interval, (N - 1, na) [N m or N] (module docstring)."""
        t, u = self.t, self.u
        N = t.size
        dd = u.copy()  # fourth divided differences, windows j .. j+4: (N - 4, na)
        for order in range(1, 5):
            dd = (dd[1:] - dd[:-1]) / (t[order:] - t[:-order])[:, None]
        dd4 = 24.0 * dd
        out = np.empty((N - 1, u.shape[1]))
        for k in range(N - 1):
            s = self._stencil(k)
            nodes = t[s : s + 4]
            poly = np.poly(nodes)
            cand = [t[k], t[k + 1]] + [
                float(r.real) for r in np.roots(np.polyder(poly)) if abs(r.imag) < 1e-12 and t[k] < r.real < t[k + 1]
            ]
            wmax = max(abs(float(np.polyval(poly, c))) for c in cand)
            # the windows around the stencil, and their spread: a divided difference is the fourth derivative
            # somewhere inside its window, short of the largest value by about the change from window to window
            # (taken twice: over smooth forces of every shape tried the error then stays below the bound)
            near = dd4[max(s - 2, 0) : min(s + 1, N - 5) + 1]
            spread = np.max(np.abs(np.diff(near, axis=0)), axis=0) if near.shape[0] > 1 else 0.0
            out[k] = wmax / 24.0 * (np.max(np.abs(near), axis=0) + 2.0 * spread)
        return out


@dataclass(frozen=True)
class ChainDrive:
    """What acts on a chain besides gravity: the v indices ``unknown`` (na,) the forces u drive, the loads on
    links, the passive elements (or None: none act). ``rows``: the number r of independent loop rows."""

    chain: ClosedChain
    unknown: np.ndarray
    loads: Sequence[LinkLoad] = ()
    passive: PassiveElements | None = None
    rows: int = -1
    data: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.data is None:  # the pin.Data of the mass matrix (the engine's workspace keeps its own)
            object.__setattr__(self, "data", self.chain.model.createData())
        if self.rows < 0:
            object.__setattr__(self, "rows", independent_rows(self.chain, pin.neutral(self.chain.model)))

    @property
    def ws(self) -> Workspace:
        return default_workspace(self.chain)


def independent_rows(chain: ClosedChain, q: np.ndarray) -> int:
    """The number of loop rows that are not redundant at q (those of
    :attr:`~pus3sp.closedchain.states.ChainStates.redundant_rows` left out)."""
    st = states_at(chain, np.asarray(q, dtype=float)[None])
    return int(st.J.shape[1] - (0 if st.redundant_rows is None else st.redundant_rows.shape[-1]))


def chain_drive(
    chain: ClosedChain,
    unknown: np.ndarray,
    q0: np.ndarray,
    loads: Sequence[LinkLoad] = (),
    passive: PassiveElements | None = None,
) -> ChainDrive:
    """A :class:`ChainDrive` whose independent loop rows are counted at q0."""
    return ChainDrive(chain, np.asarray(unknown, dtype=int), tuple(loads), passive, independent_rows(chain, q0))


def _kkt(drive: ChainDrive, q: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """K (N, nv + r, nv + r) = [[M, Jr^T], [Jr, 0]] and the row basis Ur (N, nc, r) with Jr = Ur^T J."""
    model, data = drive.chain.model, drive.data
    N, nc, nv = J.shape
    r = drive.rows
    U = np.linalg.svd(J)[0][:, :, :r] if nc else np.zeros((N, 0, 0))
    Jr = np.einsum("nir,nij->nrj", U, J)
    K = np.zeros((N, nv + r, nv + r))
    for n in range(N):
        M = pin.crba(model, data, q[n])
        K[n, :nv, :nv] = np.triu(M) + np.triu(M, 1).T
    K[:, :nv, nv:] = np.swapaxes(Jr, 1, 2)
    K[:, nv:, :nv] = Jr
    return K, U


def _solve(K: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    try:
        x = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:
        raise SimulationError("the constrained dynamics is singular (M not positive on the loops' motions)") from None
    if not np.all(np.isfinite(x)):
        raise SimulationError("the constrained dynamics gave a non-finite acceleration")
    return x


def accelerations(drive: ChainDrive, q: np.ndarray, v: np.ndarray, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The constrained accelerations a (N, nv) at states q (N, nq), v (N, nv), times t (N,) under the forces
    u (N, na) of the unknown joints (module docstring)."""
    chain = drive.chain
    ws = drive.ws
    st = states_at(chain, q, v, t=t, ws=ws)
    known = None if drive.passive is None else passive_forces(chain, st, drive.passive)
    b0 = force_systems(st, np.zeros(0, dtype=int), tau_known=known, wrenches=drive.loads, ws=ws).b
    N, nv = v.shape
    K, U = _kkt(drive, st.q, st.J)
    rhs = np.zeros((N, K.shape[1]))
    rhs[:, :nv] = -b0
    rhs[:, drive.unknown] += u
    rhs[:, nv:] = -np.einsum("nir,ni->nr", U, st.gamma)
    return _solve(K, rhs[:, :, None])[:, :nv, 0]


def input_matrix(drive: ChainDrive, q: np.ndarray) -> np.ndarray:
    """d a / d u (N, nv, na) at configurations q (N, nq) (the constrained dynamics is affine in u)."""
    st = states_at(drive.chain, q, ws=drive.ws)
    K, _ = _kkt(drive, st.q, st.J)
    N, nv = st.v.shape
    rhs = np.zeros((N, K.shape[1], drive.unknown.size))
    rhs[:, drive.unknown, np.arange(drive.unknown.size)] = 1.0
    return _solve(K, rhs)[:, :nv]


def project(drive: ChainDrive, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(q, v) projected onto the closure: q by Newton (minimum-norm steps), v M-orthogonally onto J v = 0;
    with the largest loop gap before [m] and after [m] the projection."""
    chain, ws = drive.chain, drive.ws
    before = float(states_at(chain, q[None], ws=ws).closure_residual[0, 0])
    try:
        qp = solve_closure(chain, ws, q, np.zeros(0, dtype=int), tol=PROJECTION_TOL_M)
    except ClosureError as exc:
        raise SimulationError(f"the loops cannot be closed again after a step: {exc}") from None
    st = states_at(chain, qp[None], v[None], ws=ws)
    K, _ = _kkt(drive, st.q, st.J)
    nv = v.size
    rhs = np.zeros(K.shape[1])
    rhs[:nv] = K[0, :nv, :nv] @ v
    vp = _solve(K, rhs[None, :, None])[0, :nv, 0]
    return qp, vp, before, float(st.closure_residual[0, 0])


@dataclass(frozen=True)
class ChainSimulation:
    """A simulated motion at the output times.

    Attributes:
        t: (N,) [s]; q (N, nq), v (N, nv): the states (after projection);
        loop_residual: (N,) largest loop gap after the projection [m];
        drift: (N,) largest loop gap the step left before it [m] (0 at the start);
        steps: RK4 steps taken.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    loop_residual: np.ndarray
    drift: np.ndarray
    steps: int


def simulate_chain(
    drive: ChainDrive,
    forces: Callable[[float], np.ndarray],
    t: np.ndarray,
    q0: np.ndarray,
    v0: np.ndarray,
    steps: np.ndarray,
    progress: Callable[[float], None] | None = None,
) -> ChainSimulation:
    """Integrate from (q0, v0) at t[0] through the times t (N,), ``steps[k]`` RK4 steps between t[k] and
    t[k + 1], under the forces ``forces(t)`` (na,) (module docstring)."""
    model = drive.chain.model
    nv = model.nv
    N = t.size
    Q, V = np.empty((N, model.nq)), np.empty((N, nv))
    res, drift = np.zeros(N), np.zeros(N)
    q, v = np.asarray(q0, dtype=float).copy(), np.asarray(v0, dtype=float).copy()
    Q[0], V[0] = q, v
    res[0] = float(states_at(drive.chain, q[None], ws=drive.ws).closure_residual[0, 0])
    taken = 0
    # revolute and prismatic joints only: q is a vector space, integrate is addition
    vector = all(model.nqs[j] == 1 and model.nvs[j] == 1 for j in range(1, model.njoints))
    for k in range(N - 1):
        h = (t[k + 1] - t[k]) / int(steps[k])
        for i in range(int(steps[k])):
            tn, qn = t[k] + i * h, q

            def rhs(tt: float, x: np.ndarray, qn: np.ndarray = qn) -> np.ndarray:
                delta, vel = x[:nv], x[nv:]
                qq = qn + delta if vector else pin.integrate(model, qn, delta)
                dq = (
                    vel if vector else np.linalg.solve(pin.dIntegrate(model, qn, delta, pin.ArgumentPosition.ARG1), vel)
                )
                a = accelerations(drive, qq[None], vel[None], np.array([tt]), forces(tt)[None])[0]
                return np.concatenate([dq, a])

            x = rk4_step(rhs, tn, np.concatenate([np.zeros(nv), v]), h)
            q, v, before, after = project(drive, pin.integrate(model, qn, x[:nv]), x[nv:])
            drift[k + 1] = max(drift[k + 1], before)
            taken += 1
        Q[k + 1], V[k + 1], res[k + 1] = q, v, after
        if progress is not None:
            progress(float(t[k + 1] - t[0]))
    return ChainSimulation(t.copy(), Q, V, res, drift, taken)


def deviation_bound(
    drive: ChainDrive,
    forces: SampledForces,
    t: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    independent: np.ndarray,
) -> np.ndarray:
    """The first-order bound (N, m) on |q_I(t) - q_I,prescribed(t)| that the interpolation error of
    ``forces`` allows, along the prescribed states q (N, nq), v (N, nv) at times t (N,), for the
    independent coordinates (v indices, (m,)) (module docstring)."""
    chain, ws = drive.chain, drive.ws
    model = chain.model
    N, nv = v.shape
    ind = np.asarray(independent, dtype=int)
    m = ind.size
    u = np.array([forces(tt) for tt in t])
    qs, vs, ts, us = [], [], [], []
    for i in range(m):
        for sign in (1.0, -1.0):
            dq = np.zeros(nv)
            dq[ind[i]] = sign * FD_STEP
            qp = np.array(
                [solve_closure(chain, ws, pin.integrate(model, q[n], dq), ind, tol=PROJECTION_TOL_M) for n in range(N)]
            )
            J = states_at(chain, qp, ws=ws).J
            qs.append(qp)
            vs.append(dependent_rates(J, ind, v[:, ind]))
    J = states_at(chain, q, ws=ws).J
    for i in range(m):
        for sign in (1.0, -1.0):
            vi = v[:, ind].copy()
            vi[:, i] += sign * FD_STEP
            qs.append(q)
            vs.append(dependent_rates(J, ind, vi))
    ts = [t] * len(qs)
    us = [u] * len(qs)
    a = accelerations(drive, np.concatenate(qs), np.concatenate(vs), np.concatenate(ts), np.concatenate(us))
    a = a.reshape(len(qs), N, nv)[:, :, ind]  # (4m, N, m)
    A = np.zeros((N, 2 * m, 2 * m))
    A[:, :m, m:] = np.eye(m)
    for i in range(m):
        A[:, m:, i] = (a[2 * i] - a[2 * i + 1]) / (2 * FD_STEP)
        A[:, m:, m + i] = (a[2 * m + 2 * i] - a[2 * m + 2 * i + 1]) / (2 * FD_STEP)
    Bt = np.zeros((N, 2 * m, drive.unknown.size))
    Bt[:, m:] = input_matrix(drive, q)[:, ind]
    # the state-transition matrix Phi(t_k, t_0): RK4 on Phi' = A(t) Phi, A linear between samples
    Phi = np.empty((N, 2 * m, 2 * m))
    Phi[0] = np.eye(2 * m)
    for k in range(N - 1):
        h = t[k + 1] - t[k]
        A0, A1 = A[k], A[k + 1]
        Am = 0.5 * (A0 + A1)
        P = Phi[k]
        k1 = A0 @ P
        k2 = Am @ (P + 0.5 * h * k1)
        k3 = Am @ (P + 0.5 * h * k2)
        k4 = A1 @ (P + h * k3)
        Phi[k + 1] = P + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    G = np.linalg.solve(Phi, Bt)  # Phi(s, 0)^-1 B(s): (N, 2m, na)
    E_int = forces.error_bound()  # (Nf - 1, na) on the forces' own intervals
    k_of = np.clip(np.searchsorted(forces.t, t, side="right") - 1, 0, forces.t.size - 2)
    k_left = np.clip(np.searchsorted(forces.t, t, side="left") - 1, 0, forces.t.size - 2)
    E = np.maximum(E_int[k_of], E_int[k_left])  # (N, na): the larger of the intervals meeting t
    out = np.zeros((N, m))
    for k in range(1, N):
        H = np.abs(np.einsum("ab,gbc->gac", Phi[k, :m], G[: k + 1]))  # (k + 1, m, na)
        f = np.einsum("gac,gc->ga", H, E[: k + 1])
        out[k] = np.trapezoid(f, t[: k + 1], axis=0)
    return out


def integration_estimate(difference: np.ndarray) -> np.ndarray:
    """Richardson's estimate of RK4's error in a run from its difference with a run of twice its step (same
    samples): |q_h - q_2h| / (2^4 - 1)."""
    return np.abs(np.asarray(difference, dtype=float)) / 15.0


def roundoff_floor(steps: int, x: np.ndarray) -> np.ndarray:
    """What round-off may leave in coordinates x (N, m) [rad or m] after ``steps`` steps: per step the closure's
    tolerance and 64 eps of the coordinate's largest value (at least 1), (m,)."""
    scale = np.maximum(1.0, np.max(np.abs(np.asarray(x, dtype=float)), axis=0))
    return steps * (PROJECTION_TOL_M + 64.0 * np.finfo(float).eps * scale)


def step_counts(t: np.ndarray, dt: float | None) -> np.ndarray:
    """RK4 steps per sample interval: one (dt None) or the fewest of at most dt each."""
    gaps = np.diff(t)
    if dt is None:
        return np.ones(gaps.size, dtype=int)
    return np.maximum(1, np.ceil(gaps / dt - 1e-9)).astype(int)


__all__ = [
    "ChainDrive",
    "ChainSimulation",
    "SampledForces",
    "accelerations",
    "chain_drive",
    "deviation_bound",
    "independent_rows",
    "input_matrix",
    "integration_estimate",
    "project",
    "roundoff_floor",
    "simulate_chain",
    "step_counts",
]
