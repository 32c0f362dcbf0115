"""The design search: on small problems whose answer an independent method gives, it finds that answer; the
constraints hold at what it returns; its best design is a configuration file the other commands read."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy.optimize import brentq, minimize_scalar

from pus3sp import cli
from pus3sp.errors import InputError
from pus3sp.params import RunConfig, load_config
from pus3sp.studies.cluster import connect
from pus3sp.studies.design import Bound, config_toml, optimize_design, parse_bound
from pus3sp.studies.sweep import evaluate_batch

# A3 = 0.2 < A1 / 2: phi1 + phi3 = A1 sin(pi t) + A3 sin(2 pi t) vanishes only at the removable instants
# t = 0, 1, 2, ... (cos(pi t) = -A1 / (2 A3) has no solution), so the motion crosses no parallel singularity.
BASE = replace(RunConfig(), case_study=replace(RunConfig().case_study, dt=0.02, A3=0.2))
A = Bound("a", 0.25, 0.40)


def _row(config, a):
    return evaluate_batch(config, ("a",), np.array([[a]]))[0]


def test_the_search_finds_the_minimum_of_the_peak_force_over_the_platform_radius():
    """Peak |Fd|(a) has one interior minimum on [0.25, 0.40] (near a = 0.336). A bounded scalar minimiser (Brent)
    on the same function gives it to 1e-7 m. Curvature there is about 110 N/m^2 (from a 0.005 m grid), so an
    objective within 1e-6 N of the minimum puts a within sqrt(2e-6 / 110) = 1.4e-4 m of it."""
    ref = minimize_scalar(
        lambda a: _row(BASE, a).peak_Fd_N, bounds=(0.30, 0.37), method="bounded", options={"xatol": 1e-7}
    )
    result = optimize_design([A], base=BASE, popsize=10, maxiter=60, tol=1e-8, seed=1)
    assert result.best is not None and result.converged
    assert result.best_value == pytest.approx(ref.fun, abs=1e-6)
    assert result.best["a"] == pytest.approx(ref.x, abs=2e-4)
    assert result.constraints["no_parallel"] == 0.0 and result.constraints["lock_margin_N"] >= 0


def test_an_active_lock_constraint_puts_the_answer_on_its_boundary():
    """With F_pre = 19 N the slide stays locked only where max Fw(a) <= 19 N, i.e. a >= a_c ~ 0.3704 m (max Fw
    falls with a), right of the unconstrained minimum: the answer is a_c, found independently as the root of
    the lock margin (Brent, to 1e-10 m). The search approaches it from the feasible side; the peak's slope there
    is about 4.4 N/m, so 1e-5 m of a is 4.4e-5 N."""
    config = replace(BASE, mechanism=replace(BASE.mechanism, F_pre=19.0))
    a_c = brentq(lambda a: _row(config, a).min_lock_margin_N, 0.36, 0.38, xtol=1e-10)
    result = optimize_design([A], base=config, popsize=10, maxiter=60, tol=1e-8, seed=1)
    assert result.best is not None
    assert 0.0 <= result.best["a"] - a_c < 1e-5
    assert result.constraints["lock_margin_N"] >= 0.0
    assert result.best_value == pytest.approx(_row(config, a_c).peak_Fd_N, abs=1e-4)


def test_no_design_meeting_the_constraints_gives_no_best_design():
    """A3 = pi/8 > A1 / 2: every design crosses parallel singularities (phi1 + phi3 changes sign away from the
    removable instants), whatever a."""
    config = replace(BASE, case_study=replace(BASE.case_study, A3=float(np.pi / 8)))
    result = optimize_design([Bound("a", 0.19, 0.21)], base=config, popsize=5, maxiter=2)
    assert result.best is None and result.best_config is None
    assert result.evaluations > 0 and not any(result.history["feasible"])
    assert all(c < 0 for c in result.history["no_parallel"])


def test_two_workers_give_the_search_of_one():
    kw = {"base": BASE, "popsize": 5, "maxiter": 3, "seed": 3}
    one = optimize_design([A], **kw)
    with connect(2) as engine:
        two = optimize_design([A], engine=engine, **kw)
    assert one.history == two.history and one.best == two.best


def test_the_history_counts_the_initial_population_as_generation_0():
    result = optimize_design([A], base=BASE, popsize=6, maxiter=2, seed=2)
    generations = np.array(result.history["generation"])
    assert np.sum(generations == 0) == 6  # popsize x 1 parameter
    assert set(generations) <= {0, 1, 2}


def test_each_candidate_is_computed_once():
    calls: list[int] = []

    def counting(base, names, values, law, tol):
        calls.append(len(values))
        return evaluate_batch(base, names, values, law, tol)

    result = optimize_design([A], base=BASE, popsize=5, maxiter=4, evaluate=counting)
    assert sum(calls) == result.evaluations == len(result.history["generation"])
    keys = [round(x, 15) for x in result.history["a"]]
    assert len(set(keys)) == len(keys)


def test_the_best_design_toml_reads_back_as_the_same_configuration(tmp_path):
    config = replace(BASE, mechanism=replace(BASE.mechanism, a=0.3362883925513318, l1=0.1 + 0.2))
    path = tmp_path / "best.toml"
    path.write_text(config_toml(config, "a comment\non two lines"))
    assert load_config(path) == config


def test_optimize_writes_its_files_and_a_config_the_case_study_reads(tmp_path, capsys):
    cfg = tmp_path / "base.toml"
    cfg.write_text("[case_study]\nA3 = 0.2\ndt = 0.02\n")
    out = tmp_path / "opt"
    argv = ["optimize", "--config", str(cfg), "--bounds", "a=0.25:0.40", "--workers", "1", "--out", str(out)]
    assert cli.main([*argv, "--popsize", "5", "--maxiter", "3"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["best.toml", "convergence.png", "history.parquet", "summary.json"]
    history = pq.read_table(out / "history.parquet")
    assert {"generation", "a", "objective", "reachable", "no_parallel", "lock_margin_N", "feasible"} <= set(
        history.column_names
    )
    best = load_config(out / "best.toml")
    assert 0.25 <= best.mechanism.a <= 0.40 and best.case_study.A3 == 0.2
    assert (
        cli.main(["case-study", "--config", str(out / "best.toml"), "--engine", "fast", "--out", str(tmp_path / "cs")])
        == 0
    )
    assert "best peak_Fd" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("a=0.3:0.2", r"LO = 0.3 must be below HI = 0.2 \(the bounds are reversed\)"),
        ("a=0.2:0.2", "LO = 0.2 must be below HI = 0.2"),
        ("a=0.2:0.3:4", "expected NAME=LO:HI"),
        ("a:0.2:0.3", "expected NAME=LO:HI"),
        ("radius=0.2:0.3", "unknown parameter 'radius'; valid parameters are a, b, l1"),
        ("a=0.2:inf", "HI 'inf' is not a finite number"),
    ],
)
def test_bad_bounds_are_named(text, reason):
    with pytest.raises(InputError, match=reason):
        parse_bound(text)


def test_bad_bounds_exit_2_with_the_reason(tmp_path, capsys):
    assert cli.main(["optimize", "--bounds", "a=0.3:0.2", "--workers", "1", "--out", str(tmp_path / "o")]) == 2
    assert "bounds are reversed" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
