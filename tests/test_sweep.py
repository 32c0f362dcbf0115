"""Parameter sweeps: the same rows on a Dask cluster as in one process, a resumed sweep equals an uninterrupted
one, every column means what the dictionary says, and a failing design is named, not a crash."""

from __future__ import annotations

import dataclasses
import re
from dataclasses import replace

import numpy as np
import pyarrow.parquet as pq
import pytest

from pus3sp.dynamics.batched import inverse_dynamics
from pus3sp.errors import InputError, OutputError
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.output.sweep_dataset import COLUMNS, DATASET, read_sweep, run_sweep
from pus3sp.params import CaseStudy, MechanismParams, RunConfig
from pus3sp.studies.cluster import connect
from pus3sp.studies.sweep import (
    SweepSpec,
    evaluate_design,
    min_distance,
    parse_axis,
    sweep,
    sweepable_parameters,
)

BASE = replace(RunConfig(), case_study=replace(RunConfig().case_study, dt=0.005))
FAST = replace(RunConfig(), case_study=replace(RunConfig().case_study, dt=0.02))


def _configs(values, key="a"):
    return [replace(BASE, mechanism=replace(BASE.mechanism, **{key: v})) for v in values]


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of two worker processes (shared by this module's tests)."""
    with connect(2) as engine:
        yield engine


def _spec(batch=2, **kw):
    axes = (parse_axis("a=0.18:0.22:3"), parse_axis("l1=0.05:0.32:3"))
    return SweepSpec(FAST, axes, batch=batch, **kw)


# --- the designs and their numbers -------------------------------------------------------------------


def test_sweep_over_two_processes_equals_the_serial_sweep(cluster):
    configs = _configs([0.18, 0.2, 0.22])
    assert sweep(configs, engine=cluster) == sweep(configs)


def test_the_papers_point_of_a_sweep_has_the_papers_singularities():
    (pt,) = sweep(_configs([0.2]))
    assert pt.parallel_s == pytest.approx([0.7295333420, 1.2704666580, 2.7302779258, 3.2697220742], abs=1e-9)
    assert pt.removable_s == pytest.approx([0.0, 1.0, 2.0, 3.0, 4.0], abs=1e-12)


def test_an_unreachable_point_is_named():
    pts = sweep(_configs([0.28, 0.07], key="l1"))
    assert pts[0].feasible and not pts[1].feasible
    assert re.match(r"UnreachablePoseError: leg \d cannot reach", pts[1].error)
    assert pts[1].peak_Fd_N is None and pts[1].n_parallel is None


def test_a_row_holds_the_peaks_of_the_well_conditioned_samples_and_the_distance_to_the_parallel_instants(mech):
    """Each number recomputed from the engine's trajectory by its definition in COLUMNS (the distance by brute
    force over every sample and instant)."""
    ft = inverse_dynamics(mech, CaseStudyLaw(BASE.case_study, mech.params))
    row = evaluate_design(BASE)
    wc = ft.well_conditioned()
    assert 0 < wc.sum() < len(ft)
    assert row.peak_Fd_N == np.max(np.abs(ft.Fd[wc]))
    assert row.peak_F4_N == np.max(np.linalg.norm(ft.F4_Q[wc], axis=1))
    assert row.rms_Fd_N == pytest.approx(np.sqrt(np.mean(ft.Fd[wc] ** 2)), rel=1e-14)
    ts = np.array(row.parallel_s)
    assert row.n_parallel == 4
    assert row.min_dist_parallel_s == np.min(np.abs(ft.t[:, None] - ts[None, :]))
    c1 = wc & (ft.config == 1)
    assert row.min_lock_margin_N == BASE.mechanism.F_pre - np.max(ft.F4_Q[c1, 2])
    assert row.n_well_conditioned == wc.sum() and row.n_samples == len(ft) and row.valid


def test_the_lock_margin_moves_one_for_one_with_the_preload():
    """In configuration 1 the slide is locked: the force it carries, Fw, does not depend on F_pre, so raising
    the preload by 7 N raises the margin F_pre - max Fw by exactly 7 N (to the round-off of the subtraction)."""
    low, high = (evaluate_design(replace(FAST, mechanism=replace(FAST.mechanism, F_pre=f))) for f in (30.0, 37.0))
    assert high.min_lock_margin_N - low.min_lock_margin_N == pytest.approx(7.0, abs=1e-12)


def test_the_distance_to_a_parallel_instant_is_the_motions_length_without_one():
    t = np.linspace(0.0, 4.0, 401)
    assert min_distance(t, ()) == 4.0
    assert min_distance(t, (0.7295,)) == pytest.approx(0.0005, abs=1e-12)
    assert min_distance(t, (4.0,)) == 0.0


def test_a_design_off_the_bounds_of_the_parameters_is_infeasible_with_the_reason():
    spec = SweepSpec(FAST, (parse_axis("a=-0.1:-0.1:1"),))
    (row,) = _rows_of(spec)
    assert not row.feasible and row.error.startswith("ParameterError: a = -0.1 must be > 0")


def _rows_of(spec):
    from pus3sp.studies.sweep import evaluate_batch

    return evaluate_batch(spec.base, spec.names, spec.values(0, spec.n_designs))


def test_every_float_parameter_of_the_mechanism_and_the_case_study_can_be_swept():
    names = sweepable_parameters()
    for cls in (MechanismParams, CaseStudy):
        for f in dataclasses.fields(cls):
            assert (f.name in names) == (f.name != "inertia"), f.name
    assert names["mechanism.a"] == ("mechanism", "a") and names["A3"] == ("case_study", "A3")


def test_the_grid_runs_in_c_order_with_the_first_parameter_slowest():
    spec = SweepSpec(FAST, (parse_axis("a=0.1:0.2:2"), parse_axis("l1=0.3:0.5:3")))
    assert spec.values(0, 6).tolist() == [[0.1, 0.3], [0.1, 0.4], [0.1, 0.5], [0.2, 0.3], [0.2, 0.4], [0.2, 0.5]]


def test_random_designs_depend_on_the_seed_and_the_index_only():
    spec = SweepSpec(FAST, (parse_axis("a=0.1:0.2", need_count=False), parse_axis("l1=0.3:0.5:3")), random=50, seed=7)
    whole = spec.values(0, 50)
    assert np.array_equal(whole, np.concatenate([spec.values(0, 13), spec.values(13, 50)]))
    assert np.all((whole[:, 0] >= 0.1) & (whole[:, 0] <= 0.2) & (whole[:, 1] >= 0.3) & (whole[:, 1] <= 0.5))
    assert not np.array_equal(whole, replace(spec, seed=8).values(0, 50))


# --- the dataset ------------------------------------------------------------------------------------


def test_a_two_worker_sweep_equals_the_serial_one_row_for_row(tmp_path, cluster):
    serial = run_sweep(_spec(), tmp_path / "serial", figures=False)
    parallel = run_sweep(_spec(), tmp_path / "parallel", engine=cluster, figures=False)
    assert serial.computed == parallel.computed == 9
    a, b = read_sweep(tmp_path / "serial"), read_sweep(tmp_path / "parallel")
    assert a.equals(b)
    assert a.column("design").to_pylist() == list(range(9))
    for name in ("part-000000.parquet", "part-000004.parquet"):
        assert (tmp_path / "serial" / DATASET / name).read_bytes() == (
            tmp_path / "parallel" / DATASET / name
        ).read_bytes()


def test_the_dataset_has_the_listed_columns_and_nulls_where_nothing_is_determined(tmp_path):
    run_sweep(_spec(), tmp_path, figures=False)
    table = pq.read_table(tmp_path / DATASET)
    assert set(COLUMNS) | {"a", "l1"} == set(table.column_names)
    rows = table.sort_by("design").to_pylist()
    infeasible = [r for r in rows if not r["feasible"]]
    assert infeasible and all(r["error"] and r["peak_Fd_N"] is None for r in infeasible)
    assert all(r["error"] == "" and np.isfinite(r["peak_Fd_N"]) for r in rows if r["feasible"])


def test_a_killed_sweep_keeps_its_partitions_and_resume_computes_only_the_rest(tmp_path):
    whole = run_sweep(_spec(), tmp_path / "whole", figures=False)
    calls = []

    def kill_after_two_partitions(done, total):
        calls.append(done)
        if len(calls) == 3:  # the first call reports 0 designs done
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(_spec(), tmp_path / "killed", progress=kill_after_two_partitions, figures=False)
    parts = sorted(p.name for p in (tmp_path / "killed" / DATASET).iterdir())
    assert parts == ["part-000000.parquet", "part-000001.parquet"]
    assert not (tmp_path / "killed" / "summary.json").exists()
    resumed = run_sweep(_spec(), tmp_path / "killed", resume=True, figures=False)
    assert (resumed.reused, resumed.computed) == (4, 5)
    assert read_sweep(tmp_path / "killed").equals(read_sweep(tmp_path / "whole"))
    for p in sorted((tmp_path / "whole" / DATASET).iterdir()):
        assert (tmp_path / "killed" / DATASET / p.name).read_bytes() == p.read_bytes(), p.name
    assert resumed.summary == whole.summary


def test_resume_onto_another_sweep_is_refused(tmp_path):
    run_sweep(_spec(), tmp_path, figures=False)
    other = SweepSpec(FAST, (parse_axis("a=0.18:0.22:4"), parse_axis("l1=0.05:0.32:3")), batch=2)
    with pytest.raises(InputError, match=r"--resume: the sweep in .* is not this one \(they differ in .*axes"):
        run_sweep(other, tmp_path, resume=True, figures=False)


def test_a_second_run_without_resume_keeps_the_finished_sweep(tmp_path):
    run_sweep(_spec(), tmp_path, figures=False)
    before = sorted(p.read_bytes() for p in (tmp_path / DATASET).iterdir())
    with pytest.raises(OutputError, match=r"holds a sweep already .* pass --resume"):
        run_sweep(_spec(), tmp_path, figures=False)
    assert sorted(p.read_bytes() for p in (tmp_path / DATASET).iterdir()) == before


def test_a_folder_of_other_files_is_not_written(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match=r"notes\.txt"):
        run_sweep(_spec(), tmp_path, figures=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_killed_writers_temporary_file_is_removed_by_the_next_run(tmp_path):
    run_sweep(_spec(), tmp_path, figures=False)
    stale = tmp_path / DATASET / ".part-000003.parquet.abc123.tmp"
    stale.write_bytes(b"half a file")
    run_sweep(_spec(), tmp_path, resume=True, figures=False)
    assert not stale.exists()


def test_the_summary_names_the_best_design_of_each_criterion(tmp_path):
    outcome = run_sweep(_spec(), tmp_path)
    table = read_sweep(tmp_path).to_pylist()
    feasible = [r for r in table if r["feasible"]]
    s = outcome.summary
    assert (s["designs"], s["feasible"], s["infeasible"]) == (9, len(feasible), 9 - len(feasible))
    best = min(feasible, key=lambda r: r["peak_Fd_N"])
    assert s["best"]["peak_Fd_N"]["design"] == best["design"]
    assert s["best"]["peak_Fd_N"]["parameters"] == {"a": best["a"], "l1": best["l1"]}
    assert s["best"]["min_lock_margin_N"]["value"] == max(r["min_lock_margin_N"] for r in feasible)
    assert s["versions"]["pyarrow"] and s["versions"]["dask"]
    kinds = [r["error"].split(":")[0] for r in table if not r["feasible"]]
    assert s["errors"] == {k: kinds.count(k) for k in kinds} and set(kinds) == {
        "ParameterError",
        "UnreachablePoseError",
    }
    for name in ("sweep_peak_force.png", "sweep_singularity_free.png", "sweep_pareto.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_case_study_parameter_cannot_be_swept_along_a_given_motion(tmp_path):
    law = CaseStudyLaw(FAST.case_study, FAST.mechanism)
    spec = SweepSpec(FAST, (parse_axis("A3=0.1:0.2:2"),))
    with pytest.raises(InputError, match="case-study parameters do not change a motion given as a law"):
        run_sweep(spec, tmp_path, law=law)


def test_a_given_motion_law_is_followed_by_every_design():
    """The law of the prototype's case study given explicitly gives the rows of the default (each design's own
    case study) for designs that share the motion (d0 unchanged)."""
    law = CaseStudyLaw(FAST.case_study, build_mechanism(FAST.mechanism).params)
    configs = [replace(FAST, mechanism=replace(FAST.mechanism, a=a)) for a in (0.19, 0.21)]
    assert sweep(configs, law=law) == sweep(configs)


@pytest.mark.parametrize("ordered", [True, False])
def test_the_engine_keeps_at_most_in_flight_tasks_submitted(cluster, ordered):
    """Bounded memory: when the first result arrives, no more than in_flight tasks have been taken from the
    input (plus the one submitted to replace it)."""
    pulled: list[int] = []

    def args():
        for k in range(40):
            pulled.append(k)
            yield (-k,)

    results = cluster.imap(abs, args(), in_flight=3) if ordered else cluster.imap_unordered(abs, args(), in_flight=3)
    first = next(results)
    assert len(pulled) <= 4
    rest = list(results)
    values = [first, *rest] if ordered else sorted(r for _, r in [first, *rest])
    assert values == list(range(40))
