"""``pus3sp simulate --replay DIR``: a closed-chain run's forces drive its chain along its motion.

The run: the library four-bar (``fourbar_urdf(FourBarParams())``, crank actuated) with the crank driven by
q = pi t + 0.4 sin(2 pi t) [rad] over 0.5 s (101 samples, v and a given). Replayed with its own forces,
the crank must follow the law within the bound the replay derives (the force interpolation and the
integration), and within 1e-3 rad (issue 22's done-when); the same forces 10 % high must leave that bound
far behind (the check can fail). The prescribed crank angle is taken from the law itself, and the loop
closure of the simulated joints from the four-bar's planar geometry, both in numpy here.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from pus3sp.cli import main
from pus3sp.library import FourBarParams, fourbar_urdf
from pus3sp.simulation.closed_chain import SampledForces

P = FourBarParams()
W = 2 * math.pi


def _law(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return math.pi * t + 0.4 * np.sin(W * t), math.pi + 0.4 * W * np.cos(W * t), -0.4 * W**2 * np.sin(W * t)


def _write_csv(path: Path, cols: dict[str, np.ndarray]) -> Path:
    names = list(cols)
    n = len(next(iter(cols.values())))
    lines = [",".join(names)] + [",".join(repr(float(cols[c][k])) for c in names) for k in range(n)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {c: np.array([float(r[c]) if r[c] != "" else math.nan for r in rows]) for c in rows[0] if c != "singular"}


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """The four-bar's closed-chain run (its folder)."""
    root = tmp_path_factory.mktemp("replay")
    urdf = root / "fourbar.urdf"
    urdf.write_text(fourbar_urdf(P), encoding="utf-8")
    t = np.linspace(0.0, 0.5, 101)
    q, v, a = _law(t)
    motion = _write_csv(root / "crank.csv", {"t_s": t, "q_crank": q, "v_crank": v, "a_crank": a})
    out = root / "run"
    assert main(["closed-chain", "--model", str(urdf), "--motion", str(motion), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def replay(run) -> Path:
    out = run.parent / "replay"
    assert main(["simulate", "--replay", str(run), "--out", str(out)]) == 0
    return out


def _loop_gap(sim: dict[str, np.ndarray]) -> np.ndarray:
    """|C from the crank side - C from the rocker side| [m] of the simulated joints, from the four-bar's planar
    geometry (x-z plane, angles from +x towards +z; a joint value adds to its link's assembly angle)."""
    t2, t3, t4 = P.assembly()
    crank = t2 + sim["q_crank"]
    coupler = t3 + sim["q_crank"] + sim["q_coupler"]
    rocker = t4 + sim["q_rocker"]
    e = lambda a: np.stack([np.cos(a), np.sin(a)], axis=1)  # noqa: E731
    c1 = P.crank.length * e(crank) + P.coupler.length * e(coupler)
    c2 = np.array([P.ground, 0.0]) + P.rocker.length * e(rocker)
    return np.linalg.norm(c1 - c2, axis=1)


def test_closed_chain_summary_records_what_a_replay_needs(run):
    """summary.json ``inputs``: the model and motion files by absolute path with their SHA-256, and the options."""
    inputs = json.loads((run / "summary.json").read_text())["inputs"]
    model = run.parent / "fourbar.urdf"
    assert inputs["model"] == {"path": str(model.resolve()), "sha256": hashlib.sha256(model.read_bytes()).hexdigest()}
    assert inputs["motion"]["path"] == str((run.parent / "crank.csv").resolve())
    assert inputs["loads"] is None and inputs["initial"] is None and inputs["loops"] is None
    assert inputs["base"] == "fixed" and inputs["actuated"] is None and inputs["independent"] is None
    assert inputs["no_passive"] is False and inputs["static"] is False
    assert inputs["gravity_m_s2"] == [0.0, 0.0, -9.81]


def test_replay_follows_the_prescribed_crank_within_its_bound(replay):
    """The run's own forces drive the crank along the law: |simulated - law| below the derived bound at every
    sample, the bound below 1e-3 rad over the 0.5 s, and not vacuous (within 10x of the deviation it bounds:
    the interpolation error it propagates is what moves the crank)."""
    sim = _read_csv(replay / "simulation.csv")
    summary = json.loads((replay / "summary.json").read_text())
    dev = np.abs(sim["q_crank"] - _law(sim["t_s"])[0])
    bound = sim["bound_crank"]
    assert np.all(dev <= bound)
    assert np.max(bound) < 1e-3
    assert np.max(bound) < 10 * np.max(dev)
    assert summary["within_bound"] is True
    assert summary["deviation"]["joint"] == "crank"
    assert summary["deviation"]["max"] == pytest.approx(np.max(dev), rel=1e-5, abs=1e-15)
    parts = summary["deviation"]["from"]
    assert parts["force_interpolation"] + parts["integration"] + parts["roundoff"] == pytest.approx(
        summary["deviation"]["bound_there"], rel=1e-4
    )


def test_replayed_joints_keep_the_loop_closed(replay):
    """Every simulated sample closes the four-bar (planar geometry in numpy) to 1e-9 m, as the table says."""
    sim = _read_csv(replay / "simulation.csv")
    gap = _loop_gap(sim)
    assert np.max(gap) < 1e-9
    assert np.max(sim["loop_residual_m"]) < 1e-9


def test_replay_writes_its_column_dictionary_and_figure(replay):
    header = (replay / "simulation.csv").read_text().splitlines()[0].split(",")
    dictionary = json.loads((replay / "simulation_columns.json").read_text())
    assert list(dictionary) == header
    assert all(set(entry) == {"unit", "frame", "meaning"} for entry in dictionary.values())
    assert (replay / "tracking.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_torques_ten_percent_high_leave_the_bound_far_behind(run, tmp_path):
    """--torques with the run's crank torque times 1.1: exit 0 (a user's forces), the crank runs away from the law
    by more than 100 times the bound."""
    table = _read_csv(run / "inverse_dynamics.csv")
    torques = _write_csv(tmp_path / "high.csv", {"t_s": table["t_s"], "tau_crank": 1.1 * table["tau_crank"]})
    out = tmp_path / "high"
    assert main(["simulate", "--replay", str(run), "--torques", str(torques), "--out", str(out)]) == 0
    sim = _read_csv(out / "simulation.csv")
    summary = json.loads((out / "summary.json").read_text())
    dev = np.abs(sim["q_crank"] - _law(sim["t_s"])[0])
    assert np.max(dev) > 100 * np.max(sim["bound_crank"])
    assert summary["within_bound"] is False and summary["forces"]["own"] is False


def test_torques_with_bad_columns_are_exit_2_naming_them(run, tmp_path, capsys):
    torques = _write_csv(tmp_path / "bad.csv", {"t_s": np.linspace(0, 0.5, 11), "tau_crnak": np.zeros(11)})
    assert main(["simulate", "--replay", str(run), "--torques", str(torques), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "tau_crnak" in err and "tau_crank" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_torques_that_do_not_cover_the_motion_are_exit_2(run, tmp_path, capsys):
    t = np.linspace(0.0, 0.3, 31)
    torques = _write_csv(tmp_path / "short.csv", {"t_s": t, "tau_crank": np.zeros(t.size)})
    assert main(["simulate", "--replay", str(run), "--torques", str(torques), "--out", str(tmp_path / "o")]) == 2
    assert "covers t = 0.0 .. 0.3 s" in capsys.readouterr().err


def test_a_folder_that_is_no_closed_chain_run_is_exit_2(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["simulate", "--replay", str(empty), "--out", str(tmp_path / "o")]) == 2
    assert "is not a pus3sp closed-chain output folder" in capsys.readouterr().err
    assert main(["simulate", "--replay", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    assert "no such folder" in capsys.readouterr().err


def test_a_run_without_recorded_inputs_is_exit_2(run, tmp_path, capsys):
    old = tmp_path / "old"
    shutil.copytree(run, old)
    summary = json.loads((old / "summary.json").read_text())
    del summary["inputs"]
    (old / "summary.json").write_text(json.dumps(summary))
    assert main(["simulate", "--replay", str(old), "--out", str(tmp_path / "o")]) == 2
    assert "records no 'inputs'" in capsys.readouterr().err


def test_a_model_changed_since_the_run_is_exit_2(run, tmp_path, capsys):
    changed = tmp_path / "changed"
    shutil.copytree(run, changed)
    summary = json.loads((changed / "summary.json").read_text())
    summary["inputs"]["model"]["sha256"] = "0" * 64
    (changed / "summary.json").write_text(json.dumps(summary))
    assert main(["simulate", "--replay", str(changed), "--out", str(tmp_path / "o")]) == 2
    assert "has changed since the run" in capsys.readouterr().err


def test_torques_without_replay_is_exit_2(tmp_path, capsys):
    assert main(["simulate", "--torques", str(tmp_path / "x.csv"), "--out", str(tmp_path / "o")]) == 2
    assert "--replay" in capsys.readouterr().err


def test_cubic_force_interpolation_stays_within_its_error_bound():
    """u = sin(7 t) + t^3 sampled at 41 uneven times: the interpolant's error at 4000 points between them is within
    the per-interval bound, and the bound is within 10x of the error (u'''' is smooth, the bound tight)."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.02, 0.04, 41))
    f = lambda x: np.sin(7 * x) + x**3  # noqa: E731
    forces = SampledForces(t, f(t)[:, None])
    bound = forces.error_bound()[:, 0]
    tt = np.linspace(t[0], t[-1], 4000)
    err = np.abs(np.array([forces(x)[0] for x in tt]) - f(tt))
    k = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, t.size - 2)
    assert np.all(err <= bound[k] * (1 + 1e-9) + 1e-15)
    assert np.max(bound) < 10 * np.max(err)
    assert np.allclose([forces(x)[0] for x in t], f(t), rtol=0, atol=1e-14)


def test_forward_dynamics_under_the_computed_torques_gives_the_prescribed_accelerations():
    """The replay's constrained dynamics (KKT on the loop rows that are not redundant) at the states of an inverse
    dynamics, driven by its torques, returns the states' accelerations, to 1e-9 of their largest (the balance is
    met to round-off; measured 5e-15 of the largest: the margin covers a KKT system far worse conditioned)."""
    import pinocchio as pin

    from pus3sp.closedchain import JointMotion, load_closed_chain, trajectory_inverse_dynamics
    from pus3sp.simulation.closed_chain import accelerations, chain_drive

    chain = load_closed_chain(fourbar_urdf(P), assemble=True)
    chain.model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    t = np.linspace(0.0, 0.5, 26)
    forces = trajectory_inverse_dynamics(
        chain, JointMotion.from_function(["crank"], t, lambda tt: tuple(x[:, None] for x in _law(tt)))
    )
    st = forces.states
    drive = chain_drive(chain, np.array([chain.v_index("crank")]), st.q[0])
    assert drive.rows == 2  # the planar loop's normal row carries no equation
    a = accelerations(drive, st.q, st.v, st.t, forces.u)
    assert np.max(np.abs(a - st.a)) < 1e-9 * np.max(np.abs(st.a))


def test_replay_applies_the_run_s_loads_and_passive_forces(tmp_path):
    """A damped four-bar (0.3 N m s/rad at the rocker) with 20 N down on the coupler's far end, 0.3 s: the replay
    rebuilds both from the run's inputs and follows the crank within its bound. They matter: without them the
    crank torque differs by more than 10 % of its peak (measured 37 %; the x1.1 test shows what that does)."""
    text = fourbar_urdf(P)
    i = text.index('<joint name="rocker"')
    j = text.index("</joint>", i)
    urdf = tmp_path / "damped.urdf"
    urdf.write_text(text[:j] + '<dynamics damping="0.3" friction="0.0"/>' + text[j:], encoding="utf-8")
    loads = tmp_path / "loads.toml"
    loads.write_text(f'[[load]]\nlink = "coupler_link"\npoint = [{P.coupler.length}, 0, 0]\nforce = [0, 0, -20]\n')
    t = np.linspace(0.0, 0.3, 31)
    q, v, a = _law(t)
    motion = _write_csv(tmp_path / "crank.csv", {"t_s": t, "q_crank": q, "v_crank": v, "a_crank": a})
    base = ["closed-chain", "--model", str(urdf), "--motion", str(motion)]
    assert main([*base, "--loads", str(loads), "--out", str(tmp_path / "run")]) == 0
    assert main([*base, "--no-passive", "--out", str(tmp_path / "bare")]) == 0
    tau = _read_csv(tmp_path / "run" / "inverse_dynamics.csv")["tau_crank"]
    bare = _read_csv(tmp_path / "bare" / "inverse_dynamics.csv")["tau_crank"]
    assert np.max(np.abs(tau - bare)) > 0.1 * np.max(np.abs(tau))
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["passive"]["applied"] == ["rocker"]
    out = tmp_path / "replay"
    assert main(["simulate", "--replay", str(tmp_path / "run"), "--out", str(out)]) == 0
    sim = _read_csv(out / "simulation.csv")
    dev = np.abs(sim["q_crank"] - _law(sim["t_s"])[0])
    assert np.all(dev <= sim["bound_crank"]) and np.max(sim["bound_crank"]) < 1e-3
