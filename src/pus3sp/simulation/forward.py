"""Forward dynamics of the 3PUS-S(P) with the force-triggered slide, integrated with events.

Model (all generalized quantities in v's space, nq = nv = 13, every joint 1-dof):

    M(q) a + nle(q, v) = tau + J(q)^T lambda,    J a + gamma(q, v) = 0      (three cut spherical joints)

solved by ``pin.constraintDynamics`` (ProximalSettings mu = 0, one iteration: the 9 loop rows are
independent on the simulated workspace). ``tau`` holds the actuator forces Fd_i on P1..P3, the
external load mapped by the platform frame Jacobian (tau_ext = J_Q^T [F; r x F], LOCAL_WORLD_ALIGNED
at Q), and, in the ``spring`` regime, the spring force F_spring(d) on the slide coordinate.

**The slide lock is exact, by a Schur complement on the slide coordinate.** constraintDynamics is
affine in tau, so a(tau + u e_s) = a(tau) + u g with g = (a(tau + c e_s) - a(tau)) / c (c = 100 N,
a second call). While the slide is blocked (``locked`` at d0 or at the ``end_stop``) the slide
force u = -a_s(tau) / g_s makes the slide acceleration exactly zero. This u is the required
locking force Fw_req. It includes the spring, and it is the quantity the joint law tests. No
redundant constraint rows, no proximal regularisation and no penalty stiffness are involved.

**Massless leaves.** The paper's rods are massless, so the U joints + rod branches have no inertia
and M is singular. :func:`regularised_mechanism` adds ``armature`` (default 1e-6, in kg or kg m^2)
to the dofs whose subtree carries no mass. Use the same regularised model for the inverse dynamics
of a round trip (``pus3sp.simulation.scenarios`` does): then the round trip is exact.

**Events** (``SimulationEvent``; located in time by the Illinois method on the step fraction,
re-integrating from the start of the step, to 1e-12 s):

* ``unlock``: locked, and Fw_req rises through F_pre. Also used for the release from the end
  stop (Fw_req falls below F_max), with ``regime_before = "end_stop"``. The state is continuous
  (v_s = 0 already).
* ``end_stop``: spring regime, d falls to d_end_stop with d' < 0.
* ``relock``: spring regime, d rises to d0 with d' > 0.

At ``end_stop`` and ``relock`` the slide hits a rigid stop. The impact is treated as perfectly
plastic (restitution 0) and momentum-consistent: the post-impact velocity is the M-orthogonal
projection of v- onto {J v = 0, v_s = 0}, so that

    M (v+ - v-) = G^T Lambda,  G = [J; e_s^T],  Lambda = -(G M^-1 G^T)^-1 G v-.

The generalized momentum changes only by the impulses of the loop closures and of the stop, and
the actuators and gravity (finite forces) contribute none. The kinetic energy lost,
1/2 v-^T M v- - 1/2 v+^T M v+ >= 0, is reported and kept in the energy balance. After the impact
the joint law picks the regime from Fw_req at the new state: at d0 it stays locked iff
Fw_req <= F_pre (the relock condition), otherwise the slide stays in the spring regime with v_s = 0.
Integrators never step across a load breakpoint. At each breakpoint the force-triggered conditions
are re-checked with the new loads; the case study's unlock at t = 2 s is found this way.

**Drift.** The closures are enforced at acceleration level only. After every accepted step and
every event the state is projected back onto the manifold: positions by Newton on the closure
(:func:`pus3sp.closedchain.kinematics.solve_closure`, the slide held when it is blocked) to
<= 1e-12 m, velocities by the M-orthogonal projection onto {J v = 0 (and v_s = 0 if blocked)}.
The result reports the drift before projection and the residual after it.

**Integrators** (see :mod:`pus3sp.simulation.integrators`): ``rk4`` uses a fixed step dt,
shortened only to land on breakpoints, events and t1. ``adaptive`` uses Dormand-Prince 5(4)
with error control; ``dt`` is its largest step.

Energy bookkeeping: the state carries W_act = int Fd . p' dt, W_ext = int tau_ext . v dt and
W_spring = int -F_spring d' dt (the work done on the spring). The balance
T + V + E_spring(d) - (T + V + E_spring)(t0) = W_act + W_ext - E_impact is reported per sample.
Here T = v^T M v / 2 (armature included), V is gravity's potential and
E_spring = F_pre x + K x^2 / 2 with x = d0 - d.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.one_state import constraint_jacobian, loop_residual, solve_closure
from pus3sp.closedchain.workspace import Workspace
from pus3sp.errors import ClosureError, InputError, SimulationError, StartStateError
from pus3sp.model.mechanism import Mechanism
from pus3sp.model.slide_law import Regime, SlideLaw
from pus3sp.resources import require_memory
from pus3sp.simulation.integrators import INTEGRATORS, StepControl, take_step
from pus3sp.simulation.loads import Drive

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
BYTES_PER_STEP = 5e3  # memory per recorded step (measured: about 3.3 kB)
DEFAULT_ARMATURE = 1e-6
MANIFOLD_TOL_M = 1e-9  # accepted start-state residual (position [m], velocity [m/s])
PROJECTION_TOL_M = 1e-12
EVENT_TIME_TOL_S = 1e-12
LOCK_PROBE_N = 100.0
N_ACC = 3  # work accumulators carried in the state: W_act, W_ext, W_spring


def regularised_mechanism(mech: Mechanism, armature: float = DEFAULT_ARMATURE) -> Mechanism:
    """A copy of ``mech`` whose massless leaf dofs get ``armature``, so that M is non-singular.

    Only dofs whose whole subtree has zero mass get the armature (the U joints of massless rods);
    the platform, slide and actuators are untouched. Returns ``mech`` itself when nothing is massless.
    """
    model = pin.Model(mech.chain.model)
    data = model.createData()
    pin.computeSubtreeMasses(model, data)
    arm = np.array(model.armature, dtype=float)
    changed = False
    for j in range(1, model.njoints):
        if data.mass[j] <= 0.0:
            arm[model.idx_vs[j] : model.idx_vs[j] + model.nvs[j]] = np.maximum(
                arm[model.idx_vs[j] : model.idx_vs[j] + model.nvs[j]], armature
            )
            changed = True
    if not changed:
        return mech
    model.armature = arm
    chain = dataclasses.replace(mech.chain, model=model)
    return dataclasses.replace(mech, chain=chain)


@dataclass(frozen=True)
class SimulationEvent:
    """A regime change of the slide.

    Attributes:
        t_s: time [s]; kind: "unlock", "relock" or "end_stop";
        regime_before, regime_after: slide regimes around the event;
        d_m: slide length at the event [m]; Fw_N: middle-leg force along w just after it [N];
        impulse_Ns: slide impulse of a stop impact, along +w on the platform [N s] (0 otherwise);
        energy_loss_J: kinetic energy dissipated by the impact [J].
    """

    t_s: float
    kind: str
    regime_before: str
    regime_after: str
    d_m: float
    Fw_N: float
    impulse_Ns: float = 0.0
    energy_loss_J: float = 0.0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Evaluation:
    """Dynamics at one (t, q, v): acceleration a (nv,), Fw [N], loop forces lam (9,) [N, on side 1,
    {O}], Fd (3,) [N], F_ext [N], tau_ext (nv,)."""

    a: np.ndarray
    Fw: float
    lam: np.ndarray
    Fd: np.ndarray
    F_ext: float
    tau_ext: np.ndarray


@dataclass(frozen=True)
class SimulationResult:
    """Samples of a simulation, at every accepted step and event (times may repeat at events).

    Arrays have N rows: t [s]; q, v (N, nv); regime (N,) str; d [m]; Fw [N] (middle-leg force on
    the platform along +w: lock force when blocked, spring force otherwise); Fd (N, 3) [N];
    F_ext [N]; lam (N, 9) loop forces [N]; loop_residual [m] and loop_velocity_residual [m/s]
    after projection; drift_before_projection [m]; E_kin, E_pot, E_spring [J]; W_act, W_ext,
    W_spring [J] (integrated work); E_impact [J] (cumulative impact loss); energy_residual [J].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    regime: np.ndarray
    d: np.ndarray
    Fw: np.ndarray
    Fd: np.ndarray
    F_ext: np.ndarray
    lam: np.ndarray
    loop_residual: np.ndarray
    loop_velocity_residual: np.ndarray
    drift_before_projection: np.ndarray
    E_kin: np.ndarray
    E_pot: np.ndarray
    E_spring: np.ndarray
    W_act: np.ndarray
    W_ext: np.ndarray
    W_spring: np.ndarray
    E_impact: np.ndarray
    energy_residual: np.ndarray
    events: tuple[SimulationEvent, ...]
    integrator: str
    steps_accepted: int
    steps_rejected: int
    dynamics_evaluations: int
    wall_time_s: float

    @property
    def config(self) -> np.ndarray:
        """The paper's configuration per sample: 1 = slide locked at d0, 2 = slide released."""
        return np.array([Regime(r).config for r in self.regime], dtype=int)

    @property
    def max_loop_residual(self) -> float:
        return float(np.max(self.loop_residual))


class ForwardModel:
    """Pinocchio data, constraint data and the joint law for one mechanism (not thread-safe)."""

    def __init__(self, mech: Mechanism, drive: Drive) -> None:
        self.mech = mech
        self.drive = drive
        self.law = SlideLaw.from_params(mech.params)
        self.model = mech.chain.model
        self.data = self.model.createData()
        self.cms = mech.chain.constraint_list()
        self.cds = mech.chain.create_constraint_datas()
        pin.initConstraintDynamics(self.model, self.data, self.cms, self.cds)
        self.settings = pin.ProximalSettings(1e-14, 0.0, 1)
        self.ws = Workspace.for_chain(mech.chain)
        self.s = int(mech.i_slide)
        self.i_p = np.asarray(mech.i_p)
        self.r_Q = np.asarray(drive.load_point_Q, dtype=float)
        self.n_eval = 0

    # -- dynamics -----------------------------------------------------------------------------------
    def _cd(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = pin.constraintDynamics(self.model, self.data, q, v, tau, self.cms, self.cds, self.settings)
        return np.array(a), np.array(self.data.lambda_c)

    def evaluate(self, t: float, q: np.ndarray, v: np.ndarray, regime: Regime) -> Evaluation:
        """Accelerations and forces at (t, q, v) in ``regime`` (see the module docstring)."""
        self.n_eval += 1
        model, data = self.model, self.data
        Fd = np.asarray(self.drive.actuator(t, q, v), dtype=float)
        F_w, F_O = self.drive.platform_load(t)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        fid = self.mech.platform_frame
        R = data.oMf[fid].rotation
        F = F_w * R[:, 2] + np.asarray(F_O, dtype=float)
        J6 = pin.getFrameJacobian(model, data, fid, LWA)
        tau_ext = J6.T @ np.concatenate([F, np.cross(R @ self.r_Q, F)])
        tau = tau_ext.copy()
        tau[self.i_p] += Fd
        if regime is Regime.SPRING:
            Fw = float(self.law.spring_force(self.mech.params.d0 + q[self.s]))
            tau[self.s] += Fw
            a, lam = self._cd(q, v, tau)
        else:
            a0, lam0 = self._cd(q, v, tau)
            tau[self.s] += LOCK_PROBE_N
            a1, lam1 = self._cd(q, v, tau)
            g, glam = (a1 - a0) / LOCK_PROBE_N, (lam1 - lam0) / LOCK_PROBE_N
            Fw = float(-a0[self.s] / g[self.s])
            a, lam = a0 + Fw * g, lam0 + Fw * glam
            a[self.s] = 0.0
        return Evaluation(a, Fw, lam, Fd, float(F_w), tau_ext)

    def rhs(self, t: float, x: np.ndarray, regime: Regime) -> np.ndarray:
        """x' for the state x = [q, v, W_act, W_ext, W_spring]."""
        nv = self.model.nv
        q, v = x[:nv], x[nv : 2 * nv]
        ev = self.evaluate(t, q, v, regime)
        w_spring = -ev.Fw * v[self.s] if regime is Regime.SPRING else 0.0
        return np.concatenate([v, ev.a, [ev.Fd @ v[self.i_p], ev.tau_ext @ v, w_spring]])

    # -- manifold -----------------------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def _G(self, q: np.ndarray, blocked: bool) -> np.ndarray:
        J = constraint_jacobian(self.mech.chain, self.ws, q)
        if not blocked:
            return J
        e = np.zeros((1, self.model.nv))
        e[0, self.s] = 1.0
        return np.vstack([J, e])

    def velocity_projection(self, q: np.ndarray, v: np.ndarray, blocked: bool) -> tuple[np.ndarray, np.ndarray]:
        """(v+, Lambda): the M-orthogonal projection of v onto {G v = 0} and its impulses G^T Lambda."""
        G = self._G(q, blocked)
        M = self.mass_matrix(q)
        MiGt = np.linalg.solve(M, G.T)
        lam = -np.linalg.solve(G @ MiGt, G @ v)
        return v + MiGt @ lam, lam

    def project(self, q: np.ndarray, v: np.ndarray, regime: Regime) -> tuple[np.ndarray, np.ndarray, float]:
        """Project (q, v) onto the manifold of ``regime``; returns (q, v, drift before) [m]."""
        q = q.copy()
        if regime is Regime.LOCKED:
            q[self.s] = 0.0
        elif regime is Regime.END_STOP:
            q[self.s] = self.law.d_end_stop - self.mech.params.d0
        drift = float(np.max(np.abs(loop_residual(self.mech.chain, self.ws, q))))
        if drift > PROJECTION_TOL_M:
            fixed = np.array([self.s]) if regime.blocked else np.array([], dtype=int)
            try:
                q = solve_closure(self.mech.chain, self.ws, q, fixed, tol=PROJECTION_TOL_M, max_iter=20)
            except ClosureError as exc:
                raise SimulationError(f"projection onto the loop closure failed: {exc}") from None
        v, _ = self.velocity_projection(q, v, regime.blocked)
        if regime.blocked:
            v[self.s] = 0.0
        return q, v, drift

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        return float(0.5 * v @ self.mass_matrix(q) @ v)

    def potential_energy(self, q: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def residuals(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """(max |phi(q)| [m], max |J v| [m/s])."""
        J = constraint_jacobian(self.mech.chain, self.ws, q)
        return float(np.max(np.abs(loop_residual(self.mech.chain, self.ws, q)))), float(np.max(np.abs(J @ v)))


def _event_values(fm: ForwardModel, t: float, x: np.ndarray, regime: Regime) -> np.ndarray:
    """Event functions of ``regime``, each > 0 while the regime holds (see the module docstring)."""
    nv = fm.model.nv
    d = fm.mech.params.d0 + x[fm.s]
    law = fm.law
    if regime is Regime.SPRING:
        return np.array([law.d0 - d, d - law.d_end_stop])
    Fw = fm.evaluate(t, x[:nv], x[nv : 2 * nv], regime).Fw
    return np.array([law.lock_margin(regime, Fw)])


def _event_kind(regime: Regime, k: int) -> str:
    if regime is Regime.SPRING:
        return "relock" if k == 0 else "end_stop"
    return "unlock"


def _clip_time(t: float, seg_end: float) -> float:
    """Stage times at the end of a segment use the left limit of the loads."""
    return min(t, math.nextafter(seg_end, -math.inf))


def simulate(
    mech: Mechanism,
    drive: Drive,
    q0: np.ndarray,
    v0: np.ndarray,
    t0: float,
    t1: float,
    *,
    integrator: str = "rk4",
    dt: float = 1e-3,
    rtol: float = 1e-9,
    atol: float = 1e-11,
    regime0: Regime | None = None,
    max_events: int = 200,
    max_steps: int = 2_000_000,
    progress: Callable[[float, float], None] | None = None,
) -> SimulationResult:
    """Integrate the mechanism from (q0, v0) at t0 to t1 under ``drive`` with the slide's joint law.

    Args:
        mech: the mechanism; use :func:`regularised_mechanism` if its rods are massless.
        q0, v0: start state on the constraint manifold (loop residual and |J v| <= 1e-9).
        integrator: "rk4" (fixed step ``dt``) or "adaptive" (Dormand-Prince 5(4), largest step ``dt``,
            tolerances ``rtol``/``atol`` on q [rad, m] and v).
        regime0: start regime; default: inferred from d and the joint law at t0.
        progress: called as progress(elapsed, total) [s of simulated time] after every accepted step.
        max_events: guard against chattering between regimes.

    Raises:
        StartStateError: shapes, non-finite values, a start state off the manifold (naming the
            residual), or a start regime the law forbids.
        SimulationError: too many events or steps, or the closure cannot be restored.
    """
    if integrator not in INTEGRATORS:
        raise InputError(f"integrator = {integrator!r}; choose one of {sorted(INTEGRATORS)}")
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise InputError(f"time window [t0, t1] = [{t0!r}, {t1!r}] s must be finite with t1 > t0")
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"dt = {dt!r} s must be a finite positive step")
    require_memory(
        (t1 - t0) / dt,
        BYTES_PER_STEP,
        f"a simulation of {(t1 - t0) / dt:.3g} steps (dt = {dt!r} s)",
        "use a larger --dt or a shorter window",
    )
    wall0 = time.perf_counter()
    fm = ForwardModel(mech, drive)
    nv = fm.model.nv
    q = np.array(q0, dtype=float)
    v = np.array(v0, dtype=float)
    for name, arr in (("q0", q), ("v0", v)):
        if arr.shape != (nv,):
            raise StartStateError(f"{name} has shape {arr.shape}, expected ({nv},)")
        if not np.all(np.isfinite(arr)):
            raise StartStateError(f"{name} has non-finite entries {arr.tolist()}")
    res_q, res_v = fm.residuals(q, v)
    if res_q > MANIFOLD_TOL_M or res_v > MANIFOLD_TOL_M:
        raise StartStateError(
            f"start state is off the constraint manifold: loop residual max|p1 - p2| = {res_q:.3e} m, "
            f"max|J v| = {res_v:.3e} m/s (tolerance {MANIFOLD_TOL_M:.0e})"
        )
    law = fm.law
    p = mech.params
    d_start = float(p.d0 + q[fm.s])
    if d_start > p.d0 + 1e-9 or d_start < law.d_end_stop - 1e-9:
        raise StartStateError(
            f"start slide length d = {d_start!r} m is outside the slide's travel [{law.d_end_stop!r}, {p.d0!r}] m"
        )
    events: list[SimulationEvent] = []
    if regime0 is None:
        regime0 = _infer_regime(fm, t0, q, v, events)
    regime = regime0
    if regime.blocked and abs(v[fm.s]) > 1e-9:
        raise StartStateError(f"regime {regime.value!r} needs slide velocity 0, got d' = {float(v[fm.s])!r} m/s")

    rec = _Recorder(fm, q, v)
    x = np.concatenate([q, v, np.zeros(N_ACC)])
    rec.add(t0, x, regime, 0.0, 0.0)
    bps = [*sorted(b for b in drive.breakpoints if t0 < b < t1), t1]
    ctl = StepControl(integrator, dt, rtol, atol)
    h = dt
    t = t0
    n_acc = n_rej = 0
    for seg_end in bps:
        while t < seg_end - EVENT_TIME_TOL_S:
            if n_acc + n_rej > max_steps:
                raise SimulationError(f"more than {max_steps} steps before t1 = {t1} s (stuck at t = {t} s)")
            h = min(h, seg_end - t)

            def f(tt: float, xx: np.ndarray, _reg: Regime = regime, _end: float = seg_end) -> np.ndarray:
                return fm.rhs(_clip_time(tt, _end), xx, _reg)

            x_new, err = take_step(ctl, f, t, x, h)
            if err > 1.0:
                n_rej += 1
                h = ctl.next_step(h, err)
                continue
            g0 = _event_values(fm, _clip_time(t, seg_end), x, regime)
            g1 = _event_values(fm, _clip_time(t + h, seg_end), x_new, regime)
            hit = np.nonzero((g0 > 0) & (g1 <= 0))[0]
            if hit.size:
                theta, k, x_ev = _locate(fm, ctl, f, t, x, h, regime, seg_end, hit)
                t = t + theta
                n_acc += 1
                regime, x = _handle_event(fm, t, x_ev, regime, k, events, rec)
                if len(events) > max_events:
                    raise SimulationError(f"more than {max_events} slide events by t = {t} s (chattering?)")
                h = ctl.after_event(h)
                continue
            n_acc += 1
            t = seg_end if abs(seg_end - (t + h)) <= EVENT_TIME_TOL_S else t + h
            qn, vn, drift = fm.project(x_new[:nv], x_new[nv : 2 * nv], regime)
            x = np.concatenate([qn, vn, x_new[2 * nv :]])
            rec.add(t, x, regime, drift, rec.E_impact)
            h = ctl.next_step(h, err)
            if progress is not None:
                progress(t - t0, t1 - t0)
        t = seg_end
        if seg_end < t1 and regime.blocked:  # the loads may have jumped: re-check the force law
            g = _event_values(fm, t, x, regime)
            if g[0] <= 0:
                regime, x = _handle_event(fm, t, x, regime, 0, events, rec)
    arrays = rec.arrays()
    return SimulationResult(
        **arrays,
        events=tuple(events),
        integrator=integrator,
        steps_accepted=n_acc,
        steps_rejected=n_rej,
        dynamics_evaluations=fm.n_eval,
        wall_time_s=time.perf_counter() - wall0,
    )


def _infer_regime(fm: ForwardModel, t0: float, q: np.ndarray, v: np.ndarray, events: list[SimulationEvent]) -> Regime:
    law, p = fm.law, fm.mech.params
    d = p.d0 + q[fm.s]
    if abs(v[fm.s]) <= 1e-9 and abs(d - p.d0) <= 1e-9:
        Fw = fm.evaluate(t0, q, v, Regime.LOCKED).Fw
        if law.lock_holds(Fw):
            return Regime.LOCKED
        events.append(SimulationEvent(t0, "unlock", Regime.LOCKED.value, Regime.SPRING.value, d, Fw))
        return Regime.SPRING
    if abs(v[fm.s]) <= 1e-9 and abs(d - law.d_end_stop) <= 1e-9:
        Fw = fm.evaluate(t0, q, v, Regime.END_STOP).Fw
        return Regime.END_STOP if law.end_stop_holds(Fw) else Regime.SPRING
    return Regime.SPRING


def _locate(
    fm: ForwardModel,
    ctl: StepControl,
    f,
    t: float,
    x: np.ndarray,
    h: float,
    regime: Regime,
    seg_end: float,
    hit: np.ndarray,
) -> tuple[float, int, np.ndarray]:
    """Earliest root among the triggered event functions: (step fraction theta [s], index, state)."""
    best: tuple[float, int, np.ndarray] | None = None
    for k in hit:

        def g(th: float, _k: int = int(k)) -> tuple[float, np.ndarray]:
            xt = take_step(ctl, f, t, x, th)[0] if th > 0 else x
            return float(_event_values(fm, _clip_time(t + th, seg_end), xt, regime)[_k]), xt

        lo, hi = 0.0, h
        g_lo, _ = g(lo)
        g_hi, x_hi = g(hi)
        side = 0
        for _ in range(100):
            if hi - lo <= EVENT_TIME_TOL_S:
                break
            th = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
            if not (lo < th < hi):
                th = 0.5 * (lo + hi)
            g_th, x_th = g(th)
            if g_th > 0:
                lo, g_lo = th, g_th
                if side == -1:
                    g_hi *= 0.5
                side = -1
            else:
                hi, g_hi, x_hi = th, g_th, x_th
                if side == 1:
                    g_lo *= 0.5
                side = 1
            if g_th == 0.0:
                break
        if best is None or hi < best[0]:
            best = (hi, int(k), x_hi)
    assert best is not None
    return best


def _handle_event(
    fm: ForwardModel, t: float, x: np.ndarray, regime: Regime, k: int, events: list[SimulationEvent], rec: _Recorder
) -> tuple[Regime, np.ndarray]:
    """Apply the event k of ``regime`` at time t: impact if any, new regime, projection, record."""
    nv = fm.model.nv
    law, p = fm.law, fm.mech.params
    kind = _event_kind(regime, k)
    q, v = x[:nv].copy(), x[nv : 2 * nv].copy()
    impulse = loss = 0.0
    if kind in ("relock", "end_stop"):
        at_d0 = kind == "relock"
        q[fm.s] = 0.0 if at_d0 else law.d_end_stop - p.d0
        blocked = Regime.LOCKED if at_d0 else Regime.END_STOP
        q, _, _ = fm.project(q, v, blocked)  # the slide exactly at the stop, the loops closed
        T_minus = fm.kinetic_energy(q, v)
        v, lam = fm.velocity_projection(q, v, blocked=True)
        v[fm.s] = 0.0
        impulse = float(lam[-1])
        loss = T_minus - fm.kinetic_energy(q, v)
        Fw = fm.evaluate(t, q, v, blocked).Fw
        new = law.regime_after_blocking(at_d0, Fw)
    else:
        new = Regime.SPRING
        Fw = fm.evaluate(t, q, v, new).Fw
    q, v, drift = fm.project(q, v, new)
    rec.E_impact += loss
    x = np.concatenate([q, v, x[2 * nv :]])
    events.append(
        SimulationEvent(float(t), kind, regime.value, new.value, float(p.d0 + q[fm.s]), float(Fw), impulse, float(loss))
    )
    rec.add(t, x, new, drift, rec.E_impact)
    return new, x


class _Recorder:
    """Collects samples; energies relative to the start."""

    def __init__(self, fm: ForwardModel, q0: np.ndarray, v0: np.ndarray) -> None:
        self.fm = fm
        self.rows: dict[str, list] = {
            k: []
            for k in (
                "t",
                "q",
                "v",
                "regime",
                "d",
                "Fw",
                "Fd",
                "F_ext",
                "lam",
                "loop_residual",
                "loop_velocity_residual",
                "drift_before_projection",
                "E_kin",
                "E_pot",
                "E_spring",
                "W_act",
                "W_ext",
                "W_spring",
                "E_impact",
                "energy_residual",
            )
        }
        self.E_impact = 0.0
        self._E0: float | None = None

    def add(self, t: float, x: np.ndarray, regime: Regime, drift: float, e_impact: float) -> None:
        fm, nv = self.fm, self.fm.model.nv
        q, v = x[:nv], x[nv : 2 * nv]
        ev = fm.evaluate(t, q, v, regime)
        rq, rv = fm.residuals(q, v)
        d = fm.mech.params.d0 + q[fm.s]
        T, V, Es = fm.kinetic_energy(q, v), fm.potential_energy(q), float(fm.law.spring_energy(d))
        if self._E0 is None:
            self._E0 = T + V + Es
        W = x[2 * nv :]
        r = self.rows
        for key, val in (
            ("t", t),
            ("q", q.copy()),
            ("v", v.copy()),
            ("regime", regime.value),
            ("d", d),
            ("Fw", ev.Fw),
            ("Fd", ev.Fd),
            ("F_ext", ev.F_ext),
            ("lam", ev.lam),
            ("loop_residual", rq),
            ("loop_velocity_residual", rv),
            ("drift_before_projection", drift),
            ("E_kin", T),
            ("E_pot", V),
            ("E_spring", Es),
            ("W_act", W[0]),
            ("W_ext", W[1]),
            ("W_spring", W[2]),
            ("E_impact", e_impact),
            ("energy_residual", T + V + Es - self._E0 - W[0] - W[1] + e_impact),
        ):
            r[key].append(val)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.array(v) for k, v in self.rows.items()}
        out["regime"] = np.array(self.rows["regime"], dtype=str)
        return out
