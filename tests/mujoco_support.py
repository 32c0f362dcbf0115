"""MuJoCo as an independent simulator of the exported 3PUS-S(P): the harness of
tests/test_mujoco_crosscheck.py, and the numbers of docs/mujoco.md::

    PYTHONPATH=src python tests/mujoco_support.py                  # forward drift, forces, mj_inverse
    PYTHONPATH=src python tests/mujoco_support.py --convergence    # drift against the time step

Both sides compute with the same model: the exported file (:func:`pus3sp.commands.mjcf.mechanism_mjcf`,
massless bodies regularised to 1e-6 kg / 1e-9 kg m^2) and :func:`pus3sp.closedchain.mjcf.regularise_inertias`
of the URDF chain, whose inverse dynamics give the forces.

MuJoCo's equality constraints are soft. At a state with constraint violation r, velocity J v and a
constraint force f, its solver imposes (MuJoCo's documentation, "Soft constraints"; MuJoCo 4 includes
the velocity-product term gamma = Jdot v in the reference acceleration, checked in the tests):

    J qacc + gamma = -b J v - k r - R f,   b = 2 / (dmax tc),   k = d(r) / (dmax^2 tc^2 zeta^2),
    R = (1 - d) / d * D                    (D: MuJoCo's diagonal estimate of J M^-1 J^T)

with solref = (tc, zeta) and solimp = (dmin, dmax, width, midpoint, power), d(0) = dmin. Hence:

* at a consistent state (r = 0, J v = 0) with our driving forces, f = (A + R)^-1 A lambda, i.e.
  f - lambda = -(A + R)^-1 R lambda (A = J M^-1 J^T, lambda our cut forces): the loop forces are off
  by a fraction ~ (1 - d)/d of themselves;
* along a simulation, the loop gap obeys r'' + b r' + k r = -R f, an overdamped filter (zeta = 1,
  d <= 1) whose impulse response is positive: |r| <= max |R f| / k_min, k_min = dmin / (dmax tc zeta)^2;
* mj_inverse with a consistent acceleration sees no violation (J qacc + gamma = 0 = aref): f = 0, and
  its generalized forces are those of the open tree.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from pus3sp.closedchain.formats.mjcf_write import regularise_inertias
from pus3sp.closedchain.one_state import solve_at
from pus3sp.closedchain.workspace import Workspace
from pus3sp.commands.mjcf import mechanism_mjcf
from pus3sp.dynamics.kinematics import platform_kinematics, platform_tree_state, tree_configurations
from pus3sp.dynamics.reference import inverse_dynamics
from pus3sp.model.mechanism import Mechanism, build_mechanism
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.params import CaseStudy

MJ_SOLREF = (0.02, 1.0)  # MuJoCo's default (timeconst [s], dampratio)
MJ_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)  # MuJoCo's default (dmin, dmax, width [m], midpoint, power)

#: Intervals of the case study between its singular instants (removable at t = 0, 1, 2, 3, 4 s, where
#: the platform is at home; parallel at 0.7295, 1.2705, 2.7303, 3.2697 s), where the platform's wrench
#: matrix is well-conditioned (cond < 300), by configuration. An open-loop forward simulation cannot
#: cross a parallel singularity (the forces that would drive it through do not exist).
WINDOWS = {
    1: ((0.01, 0.71), (0.75, 0.97), (1.03, 1.25), (1.29, 1.99)),
    2: ((2.01, 2.71), (2.75, 2.97), (3.03, 3.24), (3.29, 3.99)),
}


@dataclass(frozen=True)
class Settings:
    """How MuJoCo simulates: its integrator, time step and equality softness.

    Attributes:
        integrator: ``"Euler"`` (MuJoCo's default, semi-implicit) or ``"RK4"``.
        dt: time step [s]; timeconst, solimp: equality solref[0] [s] and solimp (None: MuJoCo's).
        midpoint: the forces of each step are those of its midpoint (for RK4; Euler uses the step's start).
    """

    name: str
    integrator: str
    dt: float
    timeconst: float | None = None
    solimp: tuple[float, float, float, float, float] | None = None
    midpoint: bool = False

    @property
    def tc(self) -> float:
        return MJ_SOLREF[0] if self.timeconst is None else self.timeconst

    @property
    def imp(self) -> tuple[float, float, float, float, float]:
        return MJ_SOLIMP if self.solimp is None else self.solimp


DEFAULT = Settings("MuJoCo's defaults", "Euler", 0.002)
TIGHT = Settings("tightened", "RK4", 2e-4, 4e-4, (0.9999, 0.9999, 0.001, 0.5, 2.0), midpoint=True)


def regularised(mech: Mechanism) -> Mechanism:
    """The mechanism with the inertias of the exported file (what MuJoCo simulates)."""
    return dataclasses.replace(mech, chain=regularise_inertias(mech.chain)[0])


def mujoco_model(mech: Mechanism, config: int, settings: Settings = DEFAULT) -> mujoco.MjModel:
    """The exported file of ``config`` in MuJoCo, with the integrator and equality softness of ``settings``."""
    m = mujoco.MjModel.from_xml_string(mechanism_mjcf(mech, config))
    m.opt.timestep = settings.dt
    m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{settings.integrator.upper()}")
    m.eq_solref[:, 0] = settings.tc
    m.eq_solimp[:] = settings.imp
    return m


def law_of(mech: Mechanism, config: int) -> CaseStudyLaw:
    return CaseStudyLaw(CaseStudy(), mech.params).with_config(config)


@dataclass(frozen=True)
class States:
    """Consistent states of the regularised mechanism along the case study and our forces there.

    Attributes (N samples): t; q, v, a (N, 13); u (N, 4): Fd1..3 and the slide's force (locking force
    Fw in configuration 1, F_ext in configuration 2); lam (N, 9): cut forces on the rod tips, world
    axes; gamma (N, 9): the cut points' drift; J (N, 9, 13); tau_known (N, 13): the spring.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    lam: np.ndarray
    gamma: np.ndarray
    J: np.ndarray
    tau_known: np.ndarray


def states(mech_r: Mechanism, config: int, t: np.ndarray) -> States:
    """Our inverse dynamics of the regularised mechanism at the times t, with the kinematics."""
    mo = law_of(mech_r, config)(np.asarray(t, dtype=float))
    ws = Workspace.for_chain(mech_r.chain)
    q, _, pk = tree_configurations(mech_r, mo)
    n, nv = len(mo), mech_r.chain.model.nv
    out = {k: np.empty((n, nv)) for k in ("v", "a", "tau_known")}
    u, lam, gamma, J = np.empty((n, 4)), np.empty((n, 9)), np.empty((n, 9)), np.empty((n, 9, nv))
    for k in range(n):
        state, a = platform_tree_state(mech_r, ws, q[k], pk.omega[k], pk.alpha[k], pk.dQ[k], pk.ddQ[k])
        tau_known = np.zeros(nv)  # the spring (configuration 2) is a known generalized force on the slide
        if config == 2:
            tau_known[mech_r.i_slide] = mech_r.slide_law.spring_force(float(mo.d[k]))
        sol = solve_at(state, a, mech_r.i_unknown, tau_known=tau_known)
        assert sol.unique and state.v is not None and state.gamma is not None
        out["v"][k], out["a"][k], out["tau_known"][k] = state.v, a, tau_known
        u[k], lam[k], gamma[k], J[k] = sol.u, sol.lam, state.gamma, state.J
    return States(np.asarray(t, float), q, out["v"], out["a"], u, lam, gamma, J, out["tau_known"])


def set_state(m: mujoco.MjModel, d: mujoco.MjData, mech: Mechanism, config: int, q, v, u) -> None:
    """MuJoCo's state (q, v) and our driving forces u (Fd1..3, and F_ext on the slide in configuration 2)."""
    d.qpos[:] = q
    d.qvel[:] = v
    d.ctrl[:] = u[:3]
    d.qfrc_applied[:] = 0.0
    if config == 2:  # F_ext acts along w at Q: a generalized force on the slide only
        d.qfrc_applied[mech.i_slide] = u[3]


# ---------------------------------------------------------------------------------------------------
# Forces at consistent states
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ForceCheck:
    """MuJoCo's equality forces at our consistent states against our forces.

    Attributes (N samples, rows: 9 connect rows [+ 1 slide lock in configuration 1]):
        f_mujoco, f_ours: (N, rows) [N]; f_law: the soft-constraint law's prediction (N, rows);
        relative_softness: ||A^-1 R||_2 per sample (the first-order size of f - lambda relative to lambda).
    """

    f_mujoco: np.ndarray
    f_ours: np.ndarray
    f_law: np.ndarray
    relative_softness: np.ndarray


def mass_matrix(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M


def force_check(mech: Mechanism, config: int, st: States, settings: Settings = DEFAULT) -> ForceCheck:
    m = mujoco_model(mech, config, settings)
    d = mujoco.MjData(m)
    rows = 10 if config == 1 else 9
    f_mj, f_ours, f_law = (np.empty((len(st.t), rows)) for _ in range(3))
    soft = np.empty(len(st.t))
    for k in range(len(st.t)):
        set_state(m, d, mech, config, st.q[k], st.v[k], st.u[k])
        mujoco.mj_forward(m, d)
        G = d.efc_J.reshape(d.nefc, m.nv)[:rows]
        A = G @ np.linalg.solve(mass_matrix(m, d), G.T)
        R = np.diag(d.efc_R[:rows])
        lam = st.lam[k] if config == 2 else np.concatenate([st.lam[k], [st.u[k, 3]]])
        f_mj[k], f_ours[k] = d.efc_force[:rows], lam
        f_law[k] = lam - np.linalg.solve(A + R, R @ lam)
        soft[k] = np.linalg.norm(np.linalg.solve(A, R), 2)
    return ForceCheck(f_mj, f_ours, f_law, soft)


# ---------------------------------------------------------------------------------------------------
# Forward simulation
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ForwardRun:
    """A MuJoCo simulation of the exported file driven by our inverse-dynamics forces, open loop.

    Attributes:
        rot_err: max angle between MuJoCo's platform orientation and the prescribed one [rad];
        d_err: max |d_mujoco - d_prescribed| [m] (configuration 1: the locked slide's gap);
        gap: max |p1 - p2| component over the three cuts (MuJoCo's efc_pos) [m];
        bound_rot, bound_d: the derived bounds on rot_err and d_err (see :func:`forward_run`);
        bound_gap: max |R f| / k_min, the bound on the gap from the soft-constraint law [m];
        T: the window's length [s].
    """

    config: int
    window: tuple[float, float]
    settings: Settings
    rot_err: float
    d_err: float
    gap: float
    bound_rot: float
    bound_d: float
    bound_gap: float
    T: float


class _ForwardDynamics:
    """a (nv,) of the regularised mechanism under generalized forces tau, by pin.constraintDynamics
    (configuration 1: the slide locked by a Schur complement on it, as pus3sp.simulation.forward does)."""

    def __init__(self, mech_r: Mechanism, config: int) -> None:
        chain = mech_r.chain
        self.model, self.data = chain.model, chain.model.createData()
        self.cms, self.cds = chain.constraint_list(), chain.create_constraint_datas()
        pin.initConstraintDynamics(self.model, self.data, self.cms, self.cds)
        self.settings = pin.ProximalSettings(1e-14, 0.0, 1)
        self.slide = mech_r.i_slide if config == 1 else None

    def _fd(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.array(pin.constraintDynamics(self.model, self.data, q, v, tau, self.cms, self.cds, self.settings))

    def __call__(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        a = self._fd(q, v, tau)
        if self.slide is not None:
            e = np.zeros(self.model.nv)
            e[self.slide] = 1.0
            g = self._fd(q, v, tau + e) - a
            a = a - a[self.slide] / g[self.slide] * g
        return a


def _hold_bound(
    mech_r: Mechanism, config: int, st: States, at: np.ndarray, u: np.ndarray, dt: float, T: float
) -> tuple[float, float]:
    """The midpoint-hold error bound on the platform angle [rad] and on d [m].

    Forces held at u_k = u(t_k + dt/2) over [t_k, t_k + dt] differ from u(t) by
    u' (t - t_mid) + u'' (t - t_mid)^2 / 2. Through the (linear in u) response B of the accelerations,
    the linear term leaves no velocity error per step and a position error B u' dt^3 / 12; the
    quadratic one a velocity error B u'' dt^3 / 24 per step, which accumulates. With non-amplifying
    error dynamics over the window: |e(T)| <= dt^2 (T max|B u'| / 12 + T^2 max|B u''| / 48).
    B u' and B u'' are differences of constrained accelerations (of the platform's angular
    acceleration J_w a, of the slide's a_s) for the forces of neighbouring steps, evaluated at the
    states ``st`` (those of the steps ``at``).
    """
    model = mech_r.chain.model
    data = model.createData()
    forward = _ForwardDynamics(mech_r, config)
    idx = mech_r.i_unknown
    rate = {"rot": [0.0, 0.0], "d": [0.0, 0.0]}
    for i, k in enumerate(at):
        if not 0 < k < len(u) - 1:
            continue
        q, v = st.q[i], st.v[i]
        pin.computeJointJacobians(model, data, q)
        Jw = pin.getFrameJacobian(model, data, mech_r.platform_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[3:]
        acc = []
        for uk in (u[k - 1], u[k], u[k + 1]):
            tau = st.tau_known[i].copy()
            tau[idx[:3]] += uk[:3]
            if config == 2:
                tau[mech_r.i_slide] += uk[3]
            acc.append(forward(q, v, tau))
        first = (acc[2] - acc[0]) / (2 * dt)
        second = (acc[2] - 2 * acc[1] + acc[0]) / dt**2
        for key, x1, x2 in (
            ("rot", np.linalg.norm(Jw @ first), np.linalg.norm(Jw @ second)),
            ("d", abs(first[mech_r.i_slide]), abs(second[mech_r.i_slide])),
        ):
            rate[key] = [max(rate[key][0], x1), max(rate[key][1], x2)]
    rot = dt**2 * (T * rate["rot"][0] / 12 + T**2 * rate["rot"][1] / 48)
    dd = dt**2 * (T * rate["d"][0] / 12 + T**2 * rate["d"][1] / 48)
    return rot, dd


def _euler_bound(mech_r: Mechanism, config: int, t: np.ndarray, dt: float, T: float) -> tuple[float, float]:
    """The semi-implicit Euler error bound on the platform angle [rad] and on d [m].

    v_{n+1} = v_n + dt a_n, q_{n+1} = q_n + dt v_{n+1}, started on the exact state: each step's
    position is off by <= dt^2/2 max|a|, its velocity by <= dt^2/2 max|a'|; with non-amplifying error
    dynamics, |e(T)| <= dt/2 (T max|a| + T^2/2 max|a'|), with a the platform's angular acceleration
    (and d'') along the prescribed motion.
    """
    mo = law_of(mech_r, config)(t)
    alpha = platform_kinematics(mo, mech_r.params).alpha
    jerk = np.linalg.norm(np.diff(alpha, axis=0), axis=1) / np.diff(t)
    rot = dt / 2 * (T * np.max(np.linalg.norm(alpha, axis=1)) + T**2 / 2 * np.max(jerk))
    ddd = np.abs(np.diff(mo.ddd)) / np.diff(t)
    dd = dt / 2 * (T * np.max(np.abs(mo.ddd)) + T**2 / 2 * np.max(ddd)) if config == 2 else 0.0
    return rot, dd


def forward_run(mech: Mechanism, config: int, window: tuple[float, float], settings: Settings) -> ForwardRun:
    """Simulate ``window`` of the case study in MuJoCo from the prescribed state at its start, driven by our
    forces (open loop: motors Fd_i, and F_ext on the slide in configuration 2), and compare.

    The derived bounds: rot_err <= E + E_soft and d_err <= E_d (+ the lock's gap in configuration 1),
    E the integration error (:func:`_euler_bound` for Euler, :func:`_hold_bound` for RK4 with midpoint
    forces, whose own truncation error is O(dt^4)); E_soft = 3 g / sigma_min, the platform rotation
    that gaps <= g at the three cuts allow (sigma_min: the smallest singular value of the map from a
    platform rotation about S to the displacements of A_1..A_3), g the larger of the gap bound and
    the gap. The gap bounds (the loops' and the lock's) follow from the continuous-time soft-constraint
    law, valid for timeconst >> dt (MuJoCo's default: 10 dt); at timeconst = 2 dt the discrete
    stabilisation sets the gap instead (it is then ~1e-10 m, a few times the continuous bound).
    """
    mech_r = regularised(mech)
    t0, t1 = window
    dt = settings.dt
    n = round((t1 - t0) / dt)
    t = t0 + dt * np.arange(n + 1)
    T = n * dt
    tf = t[:n] + (dt / 2 if settings.midpoint else 0.0)
    loads = inverse_dynamics(mech_r, law_of(mech, config), tf)
    u = np.column_stack([loads.Fd, loads.F_ext if config == 2 else np.zeros(n)])
    at = np.arange(0, n + 1, max(1, n // 200))  # the steps whose states the bounds are evaluated at
    st = states(mech_r, config, t[at])
    mo = law_of(mech, config)(t)
    R_ref = platform_kinematics(mo, mech.params).R
    m = mujoco_model(mech, config, settings)
    d = mujoco.MjData(m)
    set_state(m, d, mech, config, st.q[0], st.v[0], u[0])
    mujoco.mj_forward(m, d)
    R_rows = d.efc_R[:9].copy()  # at the consistent start: d = dmin, the largest R
    lock_R = float(d.efc_R[9]) if config == 1 else 0.0
    platform = m.body("platform").id
    rot, derr, gap = 0.0, 0.0, 0.0
    for k in range(n):
        set_state(m, d, mech, config, d.qpos.copy(), d.qvel.copy(), u[k])
        mujoco.mj_step(m, d)
        R = d.xmat[platform].reshape(3, 3)
        rot = max(rot, float(np.linalg.norm(pin.log3(R_ref[k + 1].T @ R))))
        derr = max(derr, abs(float(d.qpos[mech.i_slide]) + mech.params.d0 - float(mo.d[k + 1])))
        gap = max(gap, float(np.max(np.abs(d.efc_pos[:9]))))
    dmin, dmax = settings.imp[0], settings.imp[1]
    k_min = dmin / (dmax * settings.tc * MJ_SOLREF[1]) ** 2
    bound_gap = float(np.max(np.abs(st.lam) * R_rows) / k_min)
    if settings.midpoint:
        e_rot, e_d = _hold_bound(mech_r, config, st, at, u, dt, T)
    else:
        e_rot, e_d = _euler_bound(mech_r, config, t, dt, T)
    e_soft = 3 * max(gap, bound_gap) / _rotation_sensitivity(mech_r, st.q)
    lock = float(np.max(np.abs(st.u[:, 3])) * lock_R / k_min) if config == 1 else 0.0
    return ForwardRun(config, window, settings, rot, derr, gap, e_rot + e_soft, e_d + lock, bound_gap, T)


def _rotation_sensitivity(mech_r: Mechanism, q: np.ndarray) -> float:
    """min over the samples of sigma_min of delta_theta -> (delta_theta x (A_i - S)), i = 1..3 [m]."""
    model = mech_r.chain.model
    data = model.createData()
    S = np.array([0.0, 0.0, mech_r.params.l0])
    worst = math.inf
    for qk in q[:: max(1, len(q) // 50)]:
        pin.framesForwardKinematics(model, data, qk)
        arms = [data.oMf[model.getFrameId(f"platform_A{i}")].translation - S for i in (1, 2, 3)]
        M = np.vstack([-pin.skew(r) for r in arms])
        worst = min(worst, float(np.linalg.svd(M, compute_uv=False)[-1]))
    return worst


# ---------------------------------------------------------------------------------------------------
# mj_inverse
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class InverseCheck:
    """mj_inverse at our consistent states (N samples).

    Attributes:
        loop_force: max |efc_force| of the connects [N]; open_tree: max |qfrc_inverse - (RNEA - spring)| [N];
        actuator_error: per sample, max over P1..P3 of |qfrc_inverse - Fd| [N] (mj_inverse alone);
        Fd_max: per sample max |Fd| [N];
        u_lsq, lam_lsq: (N, 4), (N, 9) from mj_inverse + efc_J + least squares; cond: of [S^T J^T].
    """

    loop_force: float
    open_tree: float
    actuator_error: np.ndarray
    Fd_max: np.ndarray
    u_lsq: np.ndarray
    lam_lsq: np.ndarray
    cond: np.ndarray


def inverse_check(mech: Mechanism, config: int, st: States) -> InverseCheck:
    mech_r = regularised(mech)
    model = mech_r.chain.model
    data = model.createData()
    m = mujoco_model(mech, config)
    d = mujoco.MjData(m)
    n = len(st.t)
    act_err, fd_max, cond = np.empty(n), np.empty(n), np.empty(n)
    u_lsq, lam_lsq = np.empty((n, 4)), np.empty((n, 9))
    loop, tree = 0.0, 0.0
    S = np.zeros((4, m.nv))
    S[np.arange(4), mech_r.i_unknown] = 1.0
    for k in range(n):
        set_state(m, d, mech, config, st.q[k], st.v[k], np.zeros(4))
        d.qacc[:] = st.a[k]
        mujoco.mj_inverse(m, d)
        J = d.efc_J.reshape(d.nefc, m.nv)[:9]
        loop = max(loop, float(np.max(np.abs(d.efc_force[:9]))))
        rnea = pin.rnea(model, data, st.q[k], st.v[k], st.a[k]) - st.tau_known[k]
        tree = max(tree, float(np.max(np.abs(d.qfrc_inverse - rnea))))
        act_err[k] = float(np.max(np.abs(d.qfrc_inverse[mech_r.i_p] - st.u[k, :3])))
        fd_max[k] = float(np.max(np.abs(st.u[k, :3])))
        # the closed chain's balance, with MuJoCo's own tree forces and Jacobian:
        tau_tree = d.qfrc_inverse + d.efc_J.reshape(d.nefc, m.nv).T @ d.efc_force  # constraint part (~0) back in
        A = np.hstack([S.T, J.T])
        x, *_ = np.linalg.lstsq(A, tau_tree, rcond=None)
        u_lsq[k], lam_lsq[k] = x[:4], x[4:]
        s = np.linalg.svd(A, compute_uv=False)
        cond[k] = s[0] / s[-1]
    return InverseCheck(loop, tree, act_err, fd_max, u_lsq, lam_lsq, cond)


# ---------------------------------------------------------------------------------------------------
# The report of docs/mujoco.md
# ---------------------------------------------------------------------------------------------------


def _samples(config: int, step: float = 0.01) -> np.ndarray:
    return np.concatenate([np.arange(a, b + 1e-12, step) for a, b in WINDOWS[config]])


def convergence(mech: Mechanism) -> None:
    """Drift against the step on one window: Euler at MuJoCo's default softness (first order until the
    softness takes over), RK4 with midpoint forces and timeconst = 2 dt (second order: the force hold)."""
    print("\n## Drift against the time step, configuration 1, window 1.03-1.25 s")
    print("| integrator | softness | dt [s] | max rotation error [rad] | max loop gap [m] |")
    print("|---|---|---|---|---|")
    cases = [Settings("Euler", "Euler", dt) for dt in (2e-3, 1e-3, 5e-4, 2.5e-4)]
    cases += [Settings("RK4", "RK4", dt, 2 * dt, TIGHT.solimp, midpoint=True) for dt in (4e-4, 2e-4, 1e-4)]
    for c in cases:
        r = forward_run(mech, 1, (1.03, 1.25), c)
        soft = "default" if c.timeconst is None else f"timeconst {c.tc:g} s, d = {c.imp[0]}"
        print(f"| {c.integrator} | {soft} | {c.dt:g} | {r.rot_err:.2e} | {r.gap:.2e} |", flush=True)


def main() -> int:
    mech = build_mechanism()
    if "--convergence" in sys.argv:
        convergence(mech)
        return 0
    mech_r = regularised(mech)
    print("## Forward: our driving forces as MuJoCo motor controls, open loop from the prescribed start state")
    print(
        "| config | window [s] | settings | max rotation error [rad] (bound) | max d error [m] (bound) "
        "| max loop gap [m] (bound) |"
    )
    print("|---|---|---|---|---|---|")
    for config in (1, 2):
        for window in WINDOWS[config]:
            for settings in (DEFAULT, TIGHT):
                r = forward_run(mech, config, window, settings)
                print(
                    f"| {config} | {window[0]:.2f}-{window[1]:.2f} | {settings.name} "
                    f"| {r.rot_err:.2e} ({r.bound_rot:.1e}) | {r.d_err:.2e} ({r.bound_d:.1e}) "
                    f"| {r.gap:.2e} ({r.bound_gap:.1e}) |",
                    flush=True,
                )
    print("\n## Loop forces at the same consistent states: MuJoCo's efc_force against our cut forces")
    print(
        "| config | solimp d (dmin = dmax) | max abs(f_mujoco - lambda) [N] | max abs(lambda) [N] "
        "| max abs(f_mujoco - law) [N] |"
    )
    print("|---|---|---|---|---|")
    for config in (1, 2):
        st = states(mech_r, config, _samples(config, 0.02))
        for dimp in (None, 0.99, 0.999, 0.9999):
            imp = None if dimp is None else (dimp, dimp, 0.001, 0.5, 2.0)
            fc = force_check(mech, config, st, Settings("s", "Euler", 0.002, None, imp))
            label = "0.9 (default 0.9-0.95)" if dimp is None else f"{dimp}"
            print(
                f"| {config} | {label} | {np.max(np.abs(fc.f_mujoco[:, :9] - fc.f_ours[:, :9])):.2e} "
                f"| {np.max(np.abs(fc.f_ours[:, :9])):.1f} | {np.max(np.abs(fc.f_mujoco - fc.f_law)):.1e} |"
            )
    print("\n## mj_inverse at the same states")
    for config in (1, 2):
        st = states(mech_r, config, _samples(config, 0.01))
        ic = inverse_check(mech, config, st)
        worst = int(np.argmax(ic.actuator_error))
        du = np.max(np.abs(ic.u_lsq - st.u))
        dl = np.max(np.abs(ic.lam_lsq - st.lam))
        print(
            f"config {config}: {len(st.t)} samples; max |efc_force| = {ic.loop_force:.1e} N; "
            f"|qfrc_inverse - open-tree RNEA| <= {ic.open_tree:.1e} N; mj_inverse alone off the driving forces "
            f"by up to {ic.actuator_error[worst]:.1f} N (|Fd| = {ic.Fd_max[worst]:.1f} N at t = {st.t[worst]:.2f} s); "
            f"mj_inverse + efc_J + least squares vs ours: {du:.1e} N (u), {dl:.1e} N (lambda), "
            f"cond <= {ic.cond.max():.0f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
