"""Long runs: chunked and parallel evaluation give the same numbers as one serial piece."""

from __future__ import annotations

import csv
from dataclasses import replace

import numpy as np
import pytest

from pus3sp import cli
from pus3sp.dynamics.batched import inverse_dynamics
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.params import RunConfig
from pus3sp.studies.long_run import chunk_specs, concatenate, iter_case_study

CFG = replace(RunConfig(), case_study=replace(RunConfig().case_study, dt=2e-3))
FIELDS = ("Fd", "rod_force", "F4_Q", "M4_Q", "F_ext", "cond", "singular")


@pytest.fixture(scope="module")
def whole(mech):
    cs = CFG.case_study
    return inverse_dynamics(mech, CaseStudyLaw(cs, mech.params))


def _same(a, b):
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name
    assert [(s.t_s, s.kind) for s in a.singularities] == [(s.t_s, s.kind) for s in b.singularities]


def test_chunks_cover_every_sample_once():
    specs = list(chunk_specs(10_001, chunk=3000))
    assert [(s.start, s.stop) for s in specs] == [(0, 3000), (3000, 6000), (6000, 9000), (9000, 10_001)]


def test_small_chunks_give_the_same_result_as_one_piece(whole):
    _same(concatenate(list(iter_case_study(CFG, chunk=333))).forces, whole)


def test_two_processes_give_the_same_result_as_one(whole):
    _same(concatenate(list(iter_case_study(CFG, chunk=500, jobs=2))).forces, whole)


def test_fast_engine_from_the_command_line_matches_the_reference(tmp_path):
    out_f, out_r = tmp_path / "f", tmp_path / "r"
    assert cli.main(["case-study", "--dt", "0.02", "--engine", "fast", "--jobs", "2", "--out", str(out_f)]) == 0
    assert cli.main(["case-study", "--dt", "0.02", "--out", str(out_r)]) == 0
    rows = [list(csv.DictReader(open(p / "case_study.csv"))) for p in (out_f, out_r)]
    for rf, rr in zip(*rows):
        assert rf["singular"] == rr["singular"]
        assert float(rf["Fd1_N"]) == pytest.approx(float(rr["Fd1_N"]), rel=1e-9, abs=1e-9)


def test_streamed_csv_equals_the_in_memory_csv(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert cli.main(["case-study", "--dt", "0.02", "--engine", "fast", "--stream", "--out", str(a)]) == 0
    assert cli.main(["case-study", "--dt", "0.02", "--engine", "fast", "--out", str(b)]) == 0
    assert (a / "case_study.csv").read_text() == (b / "case_study.csv").read_text()


def test_jobs_with_the_reference_engine_is_an_input_error(tmp_path, capsys):
    assert cli.main(["case-study", "--jobs", "2", "--out", str(tmp_path)]) == 2
    assert "--engine fast" in capsys.readouterr().err


def test_a_chunk_edge_inside_a_flagged_band_widens_its_margin(mech):
    """Chunk boundaries at the parallel singularity t = 0.7295 s with a 2-sample margin: the window grows
    until its edges leave the high-conditioning region, and the flags equal those of one piece."""
    cfg = replace(RunConfig(), case_study=replace(RunConfig().case_study, dt=1e-4, t_end=3.0))
    cs = cfg.case_study
    one = inverse_dynamics(mech, CaseStudyLaw(cs, mech.params))
    assert np.sum(one.singular == "parallel") > 10
    _same(concatenate(list(iter_case_study(cfg, chunk=7295, margin=2))).forces, one)


def test_the_chunks_of_an_enormous_run_are_produced_one_at_a_time():
    """t_end = 1e9 s at dt = 1 ms is 1e12 samples: the chunks come lazily, nothing holds them all."""
    import itertools

    specs = chunk_specs(10**12 + 1)
    first = list(itertools.islice(specs, 3))
    assert [(s.start, s.stop) for s in first] == [(0, 20_000), (20_000, 40_000), (40_000, 60_000)]


def test_a_chunk_window_stops_growing_at_its_bound_in_an_ill_conditioned_design():
    """A design whose cond stays above the band threshold everywhere (zero torsion all along, A1 = A3 = 0):
    each chunk's window grows to at most 2 MAX_MARGIN + chunk samples, so time and memory stay linear."""
    from pus3sp.studies.long_run import MAX_MARGIN, ChunkSpec, compute_chunk

    cfg = replace(RunConfig(), case_study=replace(RunConfig().case_study, A1=0.0, A3=0.0, dt=1e-4))
    spec = ChunkSpec(10_000, 12_000, 40_001, 2)
    result = compute_chunk(cfg, spec)
    assert len(result.motion) == 2000
    assert MAX_MARGIN == 20_000
