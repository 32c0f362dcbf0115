"""Any sample spacing samples the instants that matter: the grid k dt before t_end, plus t_switch and t_end
exactly, nothing past t_end, the same samples for every engine and in chunks, and at the grid samples the
numbers of the usual run."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pus3sp import cli
from pus3sp.dynamics.results import SingularInstant, SingularKind
from pus3sp.dynamics.singularities import dedupe_instants
from pus3sp.motion.laws import SNAP_RTOL, CaseStudyLaw, FunctionLaw, sample_times_of
from pus3sp.params import MechanismParams, RunConfig
from pus3sp.studies.long_run import concatenate, iter_case_study

T_SWITCH, T_END = 2.0, 4.0  # the case study's defaults
ODD_DT = (0.003, 0.7, 0.0013)  # the issue's: none divides 2 s or 4 s
#: a usual run whose grid holds every sample of the run at ODD_DT (k 0.003 = 3k ms, k 0.7 = 700k ms,
#: k 0.0013 = 13k x 0.1 ms; 2 s and 4 s are on both)
USUAL = {0.003: 0.001, 0.7: 0.001, 0.0013: 0.0001}


def _expected(dt: float, t_end: float = T_END, instants: tuple[float, ...] = (T_SWITCH,)) -> np.ndarray:
    """The grid k dt strictly before t_end, joined with the instants and t_end (numpy only; valid where no
    grid point lies within the snap tolerance of an instant, as for every dt used with it here)."""
    k = np.arange(math.ceil(t_end / dt) + 1)
    grid = np.round(k * dt, 12)
    return np.union1d(grid[grid < t_end], [*instants, t_end])


# --- the samples ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [*ODD_DT, 2 / 3 + 1e-6, 0.37])
def test_a_spacing_that_divides_neither_instant_samples_the_grid_plus_both_exactly(dt):
    law = CaseStudyLaw(replace(RunConfig().case_study, dt=dt), MechanismParams())
    t = law.sample_times()
    np.testing.assert_array_equal(t, _expected(dt))
    assert t[0] == 0.0 and T_SWITCH in t and t[-1] == T_END and np.all(np.diff(t) > 0)
    assert law.samples.added_s == (T_SWITCH, T_END)
    assert law.n_samples == t.size


@pytest.mark.parametrize("dt", [1e-3, 8e-4, 0.01, 0.25, 2e-4])
def test_a_spacing_that_divides_both_instants_gives_the_uniform_grid_bit_for_bit(dt):
    """The former grid: np.round(k dt, 12) for k = 0 .. t_end / dt, nothing added."""
    law = CaseStudyLaw(replace(RunConfig().case_study, dt=dt), MechanismParams())
    n = round(T_END / dt)
    np.testing.assert_array_equal(law.sample_times(), np.round(np.arange(n + 1) * dt, 12))
    assert law.samples.added_s == ()


def test_a_grid_point_within_the_snap_tolerance_of_an_instant_becomes_it():
    """dt = 2/3 s + 1e-12 s: grid points 3 and 6 fall 3e-12 s and 6e-12 s past 2 s and 4 s, well inside
    SNAP_RTOL x t (2e-9 s and 4e-9 s): they are the instants, not samples next to them."""
    dt = 2 / 3 + 1e-12
    assert 6 * 1e-12 < SNAP_RTOL * T_SWITCH
    s = sample_times_of(0.0, T_END, dt, must_include=(T_SWITCH,))
    t = s.times()
    assert t.size == 7 and t[3] == T_SWITCH and t[6] == T_END
    np.testing.assert_array_equal(t[[1, 2, 4, 5]], np.round(np.array([1, 2, 4, 5]) * dt, 12))
    assert s.added_s == ()


def test_a_grid_point_just_outside_the_snap_tolerance_stays_beside_the_inserted_instant():
    """dt = 2/3 s + 1e-6 s: grid point 3 is 3e-6 s past 2 s (1.5e-6 relative, far above SNAP_RTOL): 2 s is
    inserted before it; grid point 6 would be past 4 s: it is not a sample, 4 s is."""
    dt = 2 / 3 + 1e-6
    t = sample_times_of(0.0, T_END, dt, must_include=(T_SWITCH,)).times()
    np.testing.assert_array_equal(t, _expected(dt))
    assert t.size == 8 and t[3] == T_SWITCH and t[4] == round(3 * dt, 12) and t[-2] == round(5 * dt, 12)


@pytest.mark.parametrize("chunk", [1, 7, 500, 1537, 1538, 1539, 3078])
def test_any_slice_of_the_samples_is_that_slice_of_all_of_them(chunk):
    """Chunks (a streamed run's) around the inserted 2 s (index 1539) and 4 s (the last, 3078) at dt = 1.3 ms."""
    law = CaseStudyLaw(replace(RunConfig().case_study, dt=0.0013), MechanismParams())
    whole = law.sample_times()
    pieces = [law.sample_slice(k, k + chunk) for k in range(0, law.n_samples, chunk)]
    np.testing.assert_array_equal(np.concatenate(pieces), whole)
    assert law.sample_slice(law.n_samples - 1, law.n_samples + 10).tolist() == [T_END]


def test_a_function_law_samples_its_switches_and_its_end_whatever_its_spacing():
    law = FunctionLaw(lambda t: None, (0.0, 1.0), dt=0.3, switches=(0.5,))  # type: ignore[arg-type,return-value]
    assert law.sample_times().tolist() == [0.0, 0.3, 0.5, 0.6, 0.9, 1.0]


def test_two_instants_too_close_to_be_two_samples_are_refused():
    from pus3sp.errors import MotionError

    with pytest.raises(MotionError, match=r"t = 2\.0 and 2\.000000000001 s are too close"):
        sample_times_of(0.0, 4.0, 0.003, must_include=(2.0, 2.000000000001))


def test_a_spacing_too_small_to_count_its_samples_is_refused_naming_it():
    from pus3sp.errors import MotionError

    with pytest.raises(MotionError, match=r"dt = 5e-324 s is too small for the span \[0\.0, 4\.0\] s"):
        sample_times_of(0.0, 4.0, 5e-324)


def test_instants_are_merged_by_the_spacing_where_they_lie_not_by_the_smallest_anywhere():
    """Two detections of one parallel instant 0.3 ms apart in a 1.3 ms interval are one instant, whether or
    not the samples elsewhere include an instant inserted 0.1 ms after its grid neighbour (a chunk without it
    must merge as the whole run does)."""
    grid = np.round(np.arange(10) * 0.0013, 12)
    with_insert = np.sort(np.append(grid, 0.0014))  # 0.1 ms after the grid point 0.0013
    found = [SingularInstant(t, SingularKind.PARALLEL, 1, 1.0) for t in (0.0070, 0.0073)]
    assert len(dedupe_instants(found, grid)) == len(dedupe_instants(found, with_insert)) == 1


def test_a_chunked_run_at_an_odd_spacing_equals_the_whole_run():
    """dt = 1.3 ms in chunks of 500 samples (boundaries around 2 s, the inserted switch, at index 1539):
    the same samples, forces and singular instants as one piece (chunks are computed by the same code)."""
    cfg = replace(RunConfig(), case_study=replace(RunConfig().case_study, dt=0.0013))
    whole = concatenate(list(iter_case_study(cfg, chunk=10_000)))
    chunked = concatenate(list(iter_case_study(cfg, chunk=500)))
    np.testing.assert_array_equal(chunked.motion.t, whole.motion.t)
    for name in ("Fd", "F4_Q", "cond"):
        np.testing.assert_array_equal(getattr(chunked.forces, name), getattr(whole.forces, name))
    np.testing.assert_array_equal(chunked.forces.singular, whole.forces.singular)
    assert [(s.t_s, s.kind) for s in chunked.forces.singularities] == [
        (s.t_s, s.kind) for s in whole.forces.singularities
    ]


def test_the_animation_frames_include_the_switch_and_end_there():
    from pus3sp.viewer.scene import case_study_trajectory

    _, traj = case_study_trajectory(RunConfig(), dt=0.7, forces=False)
    assert traj.t.tolist() == _expected(0.7).tolist() == [0.0, 0.7, 1.4, 2.0, 2.1, 2.8, 3.5, 4.0]


# --- the command line: every engine, streamed, against the usual run ---------------------------------------


def _run(base: Path, dt: float, engine: str, stream: bool = False) -> tuple[list[dict[str, str]], dict]:
    out = base / f"{dt}-{engine}{'-stream' if stream else ''}"
    argv = ["case-study", "--dt", str(dt), "--engine", engine, "--out", str(out), *(["--stream"] if stream else [])]
    assert cli.main(argv) == 0
    with open(out / "case_study.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return rows, json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Each issue's dt with each engine and streamed, and the usual runs (fast engine) they are checked against."""
    base = tmp_path_factory.mktemp("dt")
    odd = {
        (dt, how): _run(base, dt, "fast" if how == "stream" else how, how == "stream")
        for dt in ODD_DT
        for how in ("reference", "fast", "stream")
    }
    usual = {dt: _run(base, dt, "fast", stream=True) for dt in sorted(set(USUAL.values()))}
    return odd, usual


@pytest.mark.parametrize("dt", ODD_DT)
def test_every_engine_and_the_streamed_run_sample_0_2_and_4_s_and_nothing_past_4_s(runs, dt):
    odd, _ = runs
    times = {how: [float(r["t_s"]) for r in odd[dt, how][0]] for how in ("reference", "fast", "stream")}
    assert times["reference"] == times["fast"] == times["stream"] == _expected(dt).tolist()
    assert {0.0, T_SWITCH, T_END} <= set(times["fast"]) and max(times["fast"]) == T_END
    for how in times:
        summary = odd[dt, how][1]
        assert summary["samples_added_s"] == [T_SWITCH, T_END] and summary["samples"] == len(times[how])


@pytest.mark.parametrize("how", ["reference", "fast", "stream"])
@pytest.mark.parametrize("dt", ODD_DT)
def test_every_sample_of_an_odd_spacing_carries_the_numbers_of_the_usual_run_there(runs, dt, how):
    """Each sample (grid and added) is a sample of the usual run (USUAL): the same flag, the same empty
    fields, and the same forces within the engines' agreement bounds (test_fast_engine): 1e-13 cond
    max(1, |x|) on unflagged samples (round-off amplified by the conditioning), 1e-9 max(1, |x|) on the
    continuous limits at removable samples (finite differences of step Tolerances.fd_step_s)."""
    odd, usual = runs
    there = {r["t_s"]: r for r in usual[USUAL[dt]][0]}
    forces = [c for c in odd[dt, how][0][0] if c.endswith(("_N", "_N_Q", "_Nm_Q"))]
    for row in odd[dt, how][0]:
        ref = there[row["t_s"]]
        assert row["singular"] == ref["singular"], row["t_s"]
        for c in forces:
            if ref[c] == "" or row[c] == "":
                assert row[c] == ref[c], (row["t_s"], c)
                continue
            x = abs(float(ref[c]))
            bound = (1e-9 if row["singular"] else 1e-13 * float(ref["cond"])) * max(1.0, x)
            assert abs(float(row[c]) - float(ref[c])) <= bound, (row["t_s"], c)


@pytest.mark.parametrize("how", ["reference", "fast", "stream"])
@pytest.mark.parametrize("dt", ODD_DT)
def test_the_singular_instants_of_an_odd_spacing_are_the_usual_runs(runs, dt, how):
    """Each instant located between the odd samples is one of the usual run's, to 1e-10 s (both are
    bisected to Tolerances.instant_s = 1e-12 s and written to 12 significant digits); dt = 0.7 s steps over
    some (no sign change between its samples), the finer spacings find them all."""
    odd, usual = runs
    mine, ref = odd[dt, how][1]["singularities"], usual[USUAL[dt]][1]["singularities"]
    for s in mine:
        assert any(abs(s["t_s"] - r["t_s"]) <= 1e-10 and s["kind"] == r["kind"] for r in ref), s
    if dt < 0.01:
        assert len(mine) == len(ref)
