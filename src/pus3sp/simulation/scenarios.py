"""Simulation scenarios: the case study replayed open loop, and a shock load on the platform.

``replay``: the case study's inverse-dynamics forces Fd_i(t) and F_ext(t) are applied open loop
from the case study's state at t0. The forces come from the same armature-regularised model as the
simulation, so the round trip is exact up to integration error. The forward simulation must then
reproduce the prescribed motion and find the unlock at t_switch by itself, from the joint law
(the required locking force jumps above F_pre when F_ext switches on). The loads are computed
segment by segment, so the jump at t_switch is a breakpoint of the profile. Before it, the
configuration-1 law is used up to and including t_switch (the left limit). The window must avoid
the parallel singularities, where the ideal forces do not exist; this is checked.

``shock``: the platform holds a static pose (the case study's pose at ``pose_time``). Each
actuator is a PD position servo with static feed-forward,
Fd = Fd_static + Kp (p_ref - p) - Kd p'. A half-sine force pulse F_O(t) acts at a point of the
platform rim. It is simulated twice, with the switchable slide and with the slide permanently locked
(F_pre = 1e12 N, F_max = 2e12 N: the lock always holds). The comparison gives the peak actuator forces, the peak loop
(rod) forces, the peak middle-leg force and the energy taken by the spring.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pus3sp.dynamics.kinematics import tree_states
from pus3sp.dynamics.reference import inverse_dynamics
from pus3sp.dynamics.results import ForceTrajectory
from pus3sp.errors import InputError
from pus3sp.model.mechanism import Mechanism, build_mechanism
from pus3sp.model.slide_law import LawClassification, SlideLaw, classify_inverse_dynamics
from pus3sp.motion.laws import CaseStudyLaw, MotionLaw
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import RunConfig
from pus3sp.resources import require_memory
from pus3sp.simulation.forward import SimulationResult, regularised_mechanism, simulate
from pus3sp.simulation.loads import Drive, LoadProfile

Progress = Callable[[float, float], None]

# ---------------------------------------------------------------------------------------------------
# replay
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReplayLoads:
    """The replayed loads and the inverse dynamics they came from (one ForceTrajectory per segment)."""

    profile: LoadProfile
    segments: tuple[ForceTrajectory, ...]
    motions: tuple[PlatformMotion, ...]


def replay_loads(mech: Mechanism, config: RunConfig, t0: float, t1: float, spacing: float) -> ReplayLoads:
    """Inverse-dynamics loads of the case study on [t0, t1], sampled every ``spacing`` [s].

    Raises:
        InputError: the window contains a parallel singularity (no finite forces exist there).
    """
    cs = config.case_study
    if not t0 < t1:
        raise InputError(f"window [t0, t1] = [{t0}, {t1}] s: t0 must be before t1")
    if not (0.0 <= t0 and t1 <= cs.t_end):
        raise InputError(f"window [t0, t1] = [{t0}, {t1}] s must lie inside the case study [0, {cs.t_end}] s")
    ts = cs.t_switch
    law = CaseStudyLaw(cs, config.mechanism)
    pieces: list[tuple[float, float, MotionLaw]] = []
    if t0 < ts:
        pieces.append((t0, min(t1, ts), law.with_config(1)))  # up to and including the switch: the left limit
    if t1 > ts:
        pieces.append((max(t0, ts), t1, law))
    require_memory(
        (t1 - t0) / spacing,
        8e3,
        f"the replayed loads at {(t1 - t0) / spacing:.3g} samples",
        "use a larger --dt or a shorter window",
    )
    ts_all, Fd_all, Fe_all, fts, mos = [], [], [], [], []
    for a, b, piece in pieces:
        n = max(2, math.ceil((b - a) / spacing - 1e-9) + 1)
        t = np.linspace(a, b, n)
        mo = piece(t)
        ft = inverse_dynamics(mech, piece, t)
        par = [s.t_s for s in ft.singularities if s.kind == "parallel"]
        if par or np.any(ft.singular == "parallel"):
            where = par[0] if par else float(t[np.argmax(ft.singular == "parallel")])
            raise InputError(
                f"window [{t0}, {t1}] s contains a parallel singularity at t = {where:.6f} s: the ideal "
                "driving forces do not exist there; choose a window that avoids it"
            )
        ts_all.append(t)
        Fd_all.append(ft.Fd)
        Fe_all.append(ft.F_ext)
        fts.append(ft)
        mos.append(mo)
    profile = LoadProfile(np.concatenate(ts_all), np.concatenate(Fd_all), np.concatenate(Fe_all))
    return ReplayLoads(profile, tuple(fts), tuple(mos))


def reference_motion(config: RunConfig, t: np.ndarray) -> PlatformMotion:
    """The case study's prescribed motion at the times t (right-continuous at the switch)."""
    return CaseStudyLaw(config.case_study, config.mechanism)(np.asarray(t, dtype=float))


def case_study_state(mech: Mechanism, config: RunConfig, t0: float) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) of the tree at t0 on the case study's motion (on the constraint manifold)."""
    q, v, _ = tree_states(mech, reference_motion(config, np.array([t0])))
    return q[0], v[0]


@dataclass(frozen=True)
class ReplayResult:
    """A replay run: the simulation, its inputs, and the law check of the inverse dynamics."""

    sim: SimulationResult
    loads: ReplayLoads
    law_check: tuple[LawClassification, ...]
    mech: Mechanism
    config: RunConfig


def run_replay(
    config: RunConfig | None = None,
    *,
    t0: float = 1.9,
    t1: float = 2.5,
    dt: float = 1e-3,
    integrator: str = "rk4",
    profile: LoadProfile | None = None,
    start: tuple[np.ndarray, np.ndarray] | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    progress: Progress | None = None,
) -> ReplayResult:
    """Replay the case study's inverse-dynamics loads open loop from its state at t0.

    Args:
        profile: loads to replay instead of the case study's (e.g. read from a file).
        start: (q0, v0) instead of the case study's state at t0.
        dt: rk4 step, or the adaptive integrator's largest step [s]. The case study's loads are
            sampled every dt/2, so rk4's stage times fall on the samples.
    """
    config = config or RunConfig()
    mech = regularised_mechanism(build_mechanism(config.mechanism))
    loads = replay_loads(mech, config, t0, t1, min(dt / 2, 5e-4) if integrator == "adaptive" else dt / 2)
    prof = profile or loads.profile
    q0, v0 = start if start is not None else case_study_state(mech, config, t0)
    sim = simulate(
        mech,
        Drive.from_profile(prof),
        q0,
        v0,
        t0,
        t1,
        integrator=integrator,
        dt=dt,
        rtol=rtol,
        atol=atol,
        progress=progress,
    )
    law = SlideLaw.from_params(config.mechanism)
    check = tuple(classify_inverse_dynamics(law, ft, mo) for ft, mo in zip(loads.segments, loads.motions))
    return ReplayResult(sim, loads, check, mech, config)


# ---------------------------------------------------------------------------------------------------
# shock
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ShockSpec:
    """A shock load on a platform held by PD position servos.

    Attributes:
        pose_time: the case study time whose pose is held (configuration 1) [s].
        amplitude_N: peak of the half-sine force pulse [N], along ``direction_O``.
        direction_O: unit direction of the pulse in {O}.
        point_Q: where it acts, in {Q} relative to Q [m].
        t_start, duration: pulse timing [s].
        Kp, Kd: servo gains per actuator [N/m, N s/m].
        t_end: end of the simulation [s].
    """

    pose_time: float = 0.25
    amplitude_N: float = 400.0
    direction_O: tuple[float, float, float] = (0.0, 0.0, -1.0)
    point_Q: tuple[float, float, float] = (0.05, 0.0, 0.0)
    t_start: float = 0.01
    duration: float = 0.03
    Kp: float = 2.0e5
    Kd: float = 2.0e3
    t_end: float = 0.6

    def force(self, t: float) -> float:
        s = (t - self.t_start) / self.duration
        return self.amplitude_N * math.sin(math.pi * s) if 0.0 <= s <= 1.0 else 0.0


def _static_pose(mech: Mechanism, config: RunConfig, t: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(q, Fd_static (3,), Fw_static) holding the case study's pose at time t at rest, slide locked."""
    cs = config.case_study
    m = CaseStudyLaw(cs, config.mechanism, force_config=1)(np.array([t]))
    still = PlatformMotion(m.t, m.phi, np.zeros((1, 3)), np.zeros((1, 3)), m.d, m.dd, m.ddd, m.config)
    q, _, _ = tree_states(mech, still)
    ft = inverse_dynamics(mech, still)
    return q[0], ft.Fd[0], float(ft.F4_Q[0, 2])


@dataclass(frozen=True)
class ShockRun:
    """One shock simulation and its peaks: Fd [N] per actuator (during the pulse and over the run),
    loop force magnitude [N] per loop, |Fw| [N], spring energy [J], slide travel [m], impact
    losses [J]. The run's peaks include the relock impact at d0 (rigid, plastic stop)."""

    label: str
    sim: SimulationResult
    peak_Fd_pulse_N: np.ndarray
    peak_Fw_pulse_N: float
    peak_Fd_N: np.ndarray
    peak_loop_force_N: np.ndarray
    peak_Fw_N: float
    peak_spring_energy_J: float
    max_travel_m: float
    impact_loss_J: float
    peak_servo_error_m: float


@dataclass(frozen=True)
class ShockComparison:
    switchable: ShockRun
    locked: ShockRun
    spec: ShockSpec
    Fd_static_N: np.ndarray
    Fw_static_N: float

    def table(self) -> list[dict]:
        """Rows of the comparison table (one per quantity)."""
        rows = []
        for k in range(3):
            rows.append(
                {
                    "quantity": f"peak |Fd{k + 1}| during the pulse [N]",
                    "switchable": float(self.switchable.peak_Fd_pulse_N[k]),
                    "locked": float(self.locked.peak_Fd_pulse_N[k]),
                }
            )
        rows.append(
            {
                "quantity": "peak |Fw| during the pulse [N]",
                "switchable": self.switchable.peak_Fw_pulse_N,
                "locked": self.locked.peak_Fw_pulse_N,
            }
        )
        for name, key in (
            ("peak |Fd1| over the run [N]", 0),
            ("peak |Fd2| over the run [N]", 1),
            ("peak |Fd3| over the run [N]", 2),
        ):
            rows.append(
                {
                    "quantity": name,
                    "switchable": float(self.switchable.peak_Fd_N[key]),
                    "locked": float(self.locked.peak_Fd_N[key]),
                }
            )
        for k in range(3):
            rows.append(
                {
                    "quantity": f"peak |lambda_{k + 1}| (loop {k + 1}) [N]",
                    "switchable": float(self.switchable.peak_loop_force_N[k]),
                    "locked": float(self.locked.peak_loop_force_N[k]),
                }
            )
        for name, attr in (
            ("peak |Fw| middle leg, run [N]", "peak_Fw_N"),
            ("peak spring energy [J]", "peak_spring_energy_J"),
            ("max slide travel d0 - d [m]", "max_travel_m"),
            ("impact loss [J]", "impact_loss_J"),
            ("peak servo error |p - p_ref| [m]", "peak_servo_error_m"),
        ):
            rows.append(
                {
                    "quantity": name,
                    "switchable": float(getattr(self.switchable, attr)),
                    "locked": float(getattr(self.locked, attr)),
                }
            )
        return rows


def _shock_run(
    label: str,
    mech: Mechanism,
    spec: ShockSpec,
    q0: np.ndarray,
    Fd_static: np.ndarray,
    integrator: str,
    dt: float,
    progress: Progress | None = None,
) -> ShockRun:
    p_ref = q0[mech.i_p].copy()
    i_p = mech.i_p
    direction = np.asarray(spec.direction_O, dtype=float)
    direction = direction / np.linalg.norm(direction)

    def actuator(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return Fd_static + spec.Kp * (p_ref - q[i_p]) - spec.Kd * v[i_p]

    def platform_load(t: float) -> tuple[float, np.ndarray]:
        return 0.0, spec.force(t) * direction

    drive = Drive(
        actuator,
        platform_load,
        load_point_Q=spec.point_Q,
        breakpoints=(spec.t_start, spec.t_start + spec.duration),
        name=f"shock-{label}",
    )
    sim = simulate(mech, drive, q0, np.zeros_like(q0), 0.0, spec.t_end, integrator=integrator, dt=dt, progress=progress)
    lam = sim.lam.reshape(-1, 3, 3)
    law = SlideLaw.from_params(mech.params)
    pulse = (sim.t >= spec.t_start) & (sim.t <= spec.t_start + spec.duration)
    return ShockRun(
        label,
        sim,
        np.max(np.abs(sim.Fd[pulse]), axis=0),
        float(np.max(np.abs(sim.Fw[pulse]))),
        np.max(np.abs(sim.Fd), axis=0),
        np.max(np.linalg.norm(lam, axis=2), axis=0),
        float(np.max(np.abs(sim.Fw))),
        float(np.max(sim.E_spring)),
        float(np.max(law.d0 - sim.d)),
        float(sim.E_impact[-1]),
        float(np.max(np.abs(sim.q[:, i_p] - p_ref))),
    )


SLIDE_MODES = ("switchable", "locked")


def shock_run(
    config: RunConfig | None = None,
    spec: ShockSpec | None = None,
    *,
    slide: str = "switchable",
    integrator: str = "adaptive",
    dt: float = 1e-3,
    progress: Progress | None = None,
) -> ShockRun:
    """One shock simulation; ``slide="locked"`` keeps the slide locked whatever the load
    (F_pre and F_max raised to 1e12 N, so the lock always holds)."""
    if slide not in SLIDE_MODES:
        raise InputError(f"slide = {slide!r}; choose one of {SLIDE_MODES}")
    config = config or RunConfig()
    spec = spec or ShockSpec()
    mech = regularised_mechanism(build_mechanism(config.mechanism))
    q0, Fd_static, _ = _static_pose(mech, config, spec.pose_time)
    if slide == "locked":
        mech = dataclasses.replace(mech, params=dataclasses.replace(mech.params, F_pre=1e12, F_max=2e12))
    return _shock_run(slide, mech, spec, q0, Fd_static, integrator, dt, progress)


def run_shock(
    config: RunConfig | None = None,
    spec: ShockSpec | None = None,
    *,
    integrator: str = "adaptive",
    dt: float = 1e-3,
    progress: Progress | None = None,
) -> ShockComparison:
    """The shock load with the switchable slide and with the slide permanently locked."""
    config = config or RunConfig()
    spec = spec or ShockSpec()
    mech = regularised_mechanism(build_mechanism(config.mechanism))
    _, Fd_static, Fw_static = _static_pose(mech, config, spec.pose_time)
    runs = [shock_run(config, spec, slide=m, integrator=integrator, dt=dt, progress=progress) for m in SLIDE_MODES]
    return ShockComparison(runs[0], runs[1], spec, Fd_static, Fw_static)
