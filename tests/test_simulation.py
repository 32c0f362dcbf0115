"""Forward simulation with the force-triggered slide (issue 5)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from pus3sp import cli
from pus3sp.dynamics.reference import inverse_dynamics
from pus3sp.errors import InputError as LoadError
from pus3sp.errors import StartStateError
from pus3sp.model.mechanism import build_mechanism
from pus3sp.model.slide_law import SlideLaw, classify_inverse_dynamics, classify_samples
from pus3sp.motion.euler import euler_series
from pus3sp.motion.laws import CaseStudyLaw, case_study_motion
from pus3sp.params import RunConfig
from pus3sp.simulation.forward import ForwardModel, Regime, regularised_mechanism, simulate
from pus3sp.simulation.loads import Drive, LoadProfile
from pus3sp.simulation.report import platform_rotations
from pus3sp.simulation.scenarios import (
    ShockSpec,
    case_study_state,
    reference_motion,
    run_replay,
    run_shock,
    shock_run,
)

CFG = RunConfig()
LAW = SlideLaw.from_params(CFG.mechanism)


@pytest.fixture(scope="module")
def replay():
    """The default window 1.9-2.5 s, RK4 with dt = 2 ms (coarse: the claim allows it)."""
    return run_replay(CFG, t0=1.9, t1=2.5, dt=2e-3, integrator="rk4")


@pytest.fixture(scope="module")
def hard_shock():
    """A 500 N pulse: unlock, end stop, release, relock, in 0.45 s."""
    return shock_run(CFG, ShockSpec(amplitude_N=500.0, t_end=0.45), slide="switchable", integrator="adaptive", dt=2e-3)


@pytest.fixture(scope="module")
def mech():
    return regularised_mechanism(build_mechanism(CFG.mechanism))


# -- joint law ------------------------------------------------------------------------------------


def test_law_characteristic_and_energy():
    assert LAW.d_end_stop == pytest.approx(0.15 - 80.0 / 600.0)
    assert LAW.static_length(19.0) == LAW.d0
    assert LAW.static_length(70.0) == pytest.approx(LAW.d0 - 30.0 / 600.0)
    assert LAW.static_length(500.0) == pytest.approx(LAW.d_end_stop)
    x = 0.05
    assert LAW.spring_energy(LAW.d0 - x) == pytest.approx(40.0 * x + 0.5 * 600.0 * x * x)
    # E is the work of the spring force over the deflection: int_0^x F_spring dx'
    xs = np.linspace(0.0, x, 2001)
    work = np.trapezoid(LAW.spring_force(LAW.d0 - xs), xs)
    assert LAW.spring_energy(LAW.d0 - x) == pytest.approx(work, rel=1e-9)


def test_relock_condition_of_the_law():
    assert LAW.relocks(39.0) and LAW.relocks(-500.0)  # any pull is held by the stop at d0
    assert not LAW.relocks(41.0)
    assert LAW.regime_after_blocking(True, 10.0) is Regime.LOCKED
    assert LAW.regime_after_blocking(True, 45.0) is Regime.SPRING
    assert LAW.regime_after_blocking(False, 130.0) is Regime.END_STOP
    assert LAW.regime_after_blocking(False, 110.0) is Regime.SPRING


def test_case_study_inverse_dynamics_is_consistent_with_the_law(mech):
    t = np.linspace(1.5, 2.5, 201)  # away from the parallel singularities
    mo = case_study_motion(CFG.case_study, CFG.mechanism, t)
    ft = inverse_dynamics(mech, CaseStudyLaw(CFG.case_study, CFG.mechanism), t)
    c = classify_inverse_dynamics(LAW, ft, mo)
    assert c.all_consistent, c.reason[~c.consistent]
    assert set(c.regime[t < 2.0]) == {"locked"}
    assert set(c.regime[t >= 2.0]) == {"spring"}
    assert np.all(c.margin_N[t < 2.0] > 20.0)  # Fw ~ 19 N < F_pre = 40 N
    # A locked sample whose locking force exceeds the preload violates the law.
    bad = classify_samples(LAW, [0.0], [LAW.d0], [0.0], [0.0], [45.0])
    assert not bad.consistent[0] and bad.first_violation() == 0.0


# -- replay round trip ----------------------------------------------------------------------------


def test_replay_round_trip_recovers_the_prescribed_motion(replay):
    sim = replay.sim
    ref = reference_motion(CFG, sim.t)
    assert np.max(np.abs(sim.d - ref.d)) <= 1e-4
    phi = euler_series(sim.t, platform_rotations(replay.mech, sim.q), ref.phi[0])
    assert np.max(np.abs(phi - ref.phi)) <= 1e-4
    assert sim.max_loop_residual <= 1e-9
    assert np.max(sim.loop_velocity_residual) <= 1e-9
    assert sim.t[0] == 1.9 and sim.t[-1] == pytest.approx(2.5)


def test_replay_finds_the_unlock_at_the_switch(replay):
    ev = replay.sim.events
    assert [e.kind for e in ev] == ["unlock"]
    assert ev[0].t_s == pytest.approx(2.0, abs=1e-12)
    assert ev[0].regime_before == "locked" and ev[0].regime_after == "spring"
    before = replay.sim.t < 2.0
    assert np.all(replay.sim.Fw[before] < LAW.F_pre)
    assert set(replay.sim.regime[before]) == {"locked"}


def test_replay_adaptive_integrator_agrees():
    r = run_replay(CFG, t0=1.95, t1=2.1, dt=1e-2, integrator="adaptive")
    ref = reference_motion(CFG, r.sim.t)
    assert np.max(np.abs(r.sim.d - ref.d)) <= 1e-6
    assert r.sim.events[0].kind == "unlock" and r.sim.events[0].t_s == pytest.approx(2.0, abs=1e-12)
    assert r.sim.steps_accepted < 60  # far fewer than a fixed 1 ms step would need


# -- events from a shock --------------------------------------------------------------------------


def test_shock_events_end_stop_release_relock(hard_shock):
    kinds = [e.kind for e in hard_shock.sim.events]
    assert kinds == ["unlock", "end_stop", "unlock", "relock"]
    unlock, stop, release, relock = hard_shock.sim.events
    spec = ShockSpec(amplitude_N=500.0)
    assert spec.t_start < unlock.t_s < spec.t_start + spec.duration
    assert stop.d_m == pytest.approx(LAW.d_end_stop, abs=1e-12)
    assert stop.impulse_Ns > 0 and stop.energy_loss_J > 0  # the stop pushes the platform out
    assert release.regime_before == "end_stop" and release.regime_after == "spring"
    assert relock.d_m == pytest.approx(LAW.d0, abs=1e-12) and relock.regime_after == "locked"
    assert relock.impulse_Ns < 0 and relock.energy_loss_J > 0  # the stop at d0 pulls the platform in
    sim = hard_shock.sim
    assert np.all(sim.d >= LAW.d_end_stop - 1e-12) and np.all(sim.d <= LAW.d0 + 1e-12)
    assert sim.max_loop_residual <= 1e-9


def test_relock_condition_holds_after_relock(hard_shock):
    sim = hard_shock.sim
    relock = hard_shock.sim.events[-1]
    after = sim.t >= relock.t_s
    assert set(sim.regime[after]) == {"locked"}
    assert np.all(sim.Fw[after] <= LAW.F_pre + 1e-6)  # the relock condition, checked after the event
    k = int(np.argmax(after))
    assert sim.v[k, build_mechanism(CFG.mechanism).i_slide] == 0.0
    assert sim.d[k] == LAW.d0


def test_impact_is_momentum_consistent(mech):
    """The plastic impact's velocity jump is M^-1 G^T Lambda and ends on {J v = 0, v_s = 0}."""
    q, v = case_study_state(mech, CFG, 2.2)  # spring regime, slide moving
    fm = ForwardModel(mech, Drive(lambda t, q, v: np.zeros(3), lambda t: (0.0, np.zeros(3))))
    v_plus, lam = fm.velocity_projection(q, v, blocked=True)
    G = fm._G(q, True)
    M = fm.mass_matrix(q)
    assert np.max(np.abs(G @ v_plus)) < 1e-10
    assert np.allclose(M @ (v_plus - v), G.T @ lam, atol=1e-9)
    assert fm.kinetic_energy(q, v_plus) <= fm.kinetic_energy(q, v)


def test_spring_energy_bookkeeping(hard_shock):
    sim = hard_shock.sim
    # work done on the spring (integrated with the state) equals its stored energy F_pre x + K x^2/2
    assert np.max(np.abs(sim.W_spring - sim.E_spring)) < 1e-8
    assert np.max(sim.E_spring) == pytest.approx(LAW.spring_energy(LAW.d_end_stop), rel=1e-9)
    # whole-system balance: T + V + E_spring - E0 = W_act + W_ext - impact losses
    assert np.max(np.abs(sim.energy_residual)) < 1e-6
    losses = sum(e.energy_loss_J for e in sim.events)
    assert sim.E_impact[-1] == pytest.approx(losses)


def test_locked_slide_takes_the_whole_axial_load():
    spec = ShockSpec(amplitude_N=500.0, t_end=0.05)
    locked = shock_run(CFG, spec, slide="locked", integrator="rk4", dt=1e-3)
    assert locked.sim.events == ()
    assert locked.peak_spring_energy_J == 0.0 and locked.max_travel_m == 0.0
    assert locked.peak_Fw_pulse_N > LAW.F_max  # the lock carries far more than the spring ever would


# -- bad input ------------------------------------------------------------------------------------


def test_non_finite_load_profile_is_rejected():
    t = np.linspace(0.0, 1.0, 5)
    Fd = np.zeros((5, 3))
    Fd[3, 1] = np.nan
    with pytest.raises(LoadError, match=r"Fd2_N = nan is not finite at sample 3 \(t = 0.75 s\)"):
        LoadProfile(t, Fd, np.zeros(5))


def test_start_state_off_the_manifold_is_rejected(mech):
    q, v = case_study_state(mech, CFG, 1.9)
    q = q.copy()
    q[mech.i_p[0]] += 1e-3
    drive = Drive(lambda t, q, v: np.zeros(3), lambda t: (0.0, np.zeros(3)))
    with pytest.raises(StartStateError, match=r"off the constraint manifold: loop residual .* = 1\.\d+e-03 m"):
        simulate(mech, drive, q, v, 1.9, 1.91)


def _cli(argv):
    return cli.main(argv)


def test_cli_bad_inputs_exit_nonzero(tmp_path, mech, capsys):
    loads = tmp_path / "loads.csv"
    loads.write_text("t_s,Fd1_N,Fd2_N,Fd3_N,F_ext_N\n1.9,1,2,3,0\n1.95,1,inf,3,0\n2.0,1,2,3,0\n")
    assert _cli(["simulate", "--out", str(tmp_path / "o1"), "--loads", str(loads), "--t1", "1.95"]) == 2
    err = capsys.readouterr().err
    assert "loads.csv: row 3, column Fd2_N: 'inf' is not a finite number" in err  # the file's row, strictly read
    q, v = case_study_state(mech, CFG, 1.9)
    q[mech.i_mid[0]] += 0.01
    start = tmp_path / "start.json"
    start.write_text(json.dumps({"q": q.tolist(), "v": v.tolist()}))
    assert _cli(["simulate", "--out", str(tmp_path / "o2"), "--start-state", str(start), "--t1", "1.95"]) == 2
    assert "off the constraint manifold" in capsys.readouterr().err
    assert not (tmp_path / "o2" / "simulation.csv").exists()


def test_cli_replay_writes_outputs(tmp_path):
    out = tmp_path / "sim"
    assert _cli(["simulate", "--out", str(out), "--t0", "1.98", "--t1", "2.04", "--dt", "2e-3"]) == 0
    with open(out / "simulation.csv") as fh:
        rows = list(csv.DictReader(fh))
    need = [
        "t_s",
        "config",
        "d_m",
        "d_ref_m",
        "phi1_rad",
        "phi2_rad",
        "phi3_rad",
        "phi1_ref_rad",
        "phi2_ref_rad",
        "phi3_ref_rad",
        "loop_residual_m",
    ]
    assert all(c in rows[0] for c in need)
    assert {r["config"] for r in rows if float(r["t_s"]) < 2.0} == {"1"}
    assert {r["config"] for r in rows if float(r["t_s"]) > 2.0} == {"2"}
    assert max(abs(float(r["d_m"]) - float(r["d_ref_m"])) for r in rows) <= 1e-4
    ev = json.loads((out / "events.json").read_text())
    assert ev["events"][0]["kind"] == "unlock" and math.isclose(ev["events"][0]["t_s"], 2.0)
    for png in ("tracking.png", "regime.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporary files


def test_the_simulation_table_has_a_column_dictionary_naming_every_column(tmp_path):
    from pus3sp.simulation.report import SIMULATION_COLUMNS

    out = tmp_path / "sim"
    assert _cli(["simulate", "--out", str(out), "--t0", "1.98", "--t1", "2.0", "--dt", "2e-3"]) == 0
    with open(out / "simulation.csv") as fh:
        header = fh.readline().strip().split(",")
    meta = json.loads((out / "simulation_columns.json").read_text())
    assert header == list(meta) == list(SIMULATION_COLUMNS)
    assert all(set(v) == {"unit", "frame", "description"} for v in meta.values())


def test_the_default_shock_scenario_the_spring_takes_the_load_off_the_middle_leg(measured):
    """The README's shock table (default 400 N, 30 ms pulse): with the switchable slide the middle leg's peak
    force during the pulse is far below the locked slide's (the spring yields above F_pre = 40 N, stroking
    ~0.12 m), while the plastic relock afterwards makes the run's peak driving force larger."""
    c = run_shock(CFG)
    sw, lk = c.switchable, c.locked
    for run, tag in ((sw, "switchable"), (lk, "locked")):
        measured(f"shock_Fw_pulse_{tag}", run.peak_Fw_pulse_N)
        for k in range(3):
            measured(f"shock_Fd{k + 1}_pulse_{tag}", run.peak_Fd_pulse_N[k])
        measured(f"shock_spring_J_{tag}", run.peak_spring_energy_J)
        measured(f"shock_travel_m_{tag}", run.max_travel_m)
        measured(f"shock_Fd_run_{tag}", float(np.max(run.peak_Fd_N)))
    assert sw.peak_Fw_pulse_N < 0.5 * lk.peak_Fw_pulse_N
    assert sw.max_travel_m > 0.05 and lk.max_travel_m == 0.0
    assert np.max(sw.peak_Fd_N) > np.max(lk.peak_Fd_N)
