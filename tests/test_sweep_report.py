"""What ``pus3sp sweep`` prints as its best design, and the units on its figures' axes."""

from __future__ import annotations

import json
import math

import pyarrow as pa
import pytest

from pus3sp import cli
from pus3sp.commands.sweep import best_design_line
from pus3sp.output.sweep_figures import sweep_figures
from pus3sp.studies.sweep import parameter_unit, sweepable_parameters

SI = {"m", "kg", "rad", "s", "N", "N/m", "m/s^2"}


def test_the_sweep_prints_the_best_singularity_free_design_not_a_lower_singular_one(tmp_path, capsys):
    """beta = 0 with l1 = 0.5 m crosses the zero-torsion singular surface and has the lower well-conditioned
    peak; beta = 60 deg (docs/design.md) is free of parallel singularities: the printed best is the latter."""
    config = tmp_path / "fast.toml"
    config.write_text("[case_study]\ndt = 0.02\n", encoding="utf-8")
    out = tmp_path / "sweep"
    argv = ["sweep", "--config", str(config), "--grid", f"beta=0:{math.pi / 3!r}:2", "--grid", "l1=0.5:0.5:1"]
    assert cli.main([*argv, "--workers", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    crossing, free = summary["best"]["peak_Fd_N"], summary["best_singularity_free"]["peak_Fd_N"]
    # the premise: the lowest peak overall belongs to the design that crosses a parallel singularity
    assert crossing["design"] == 0 and free["design"] == 1 and crossing["value"] < free["value"]
    assert f"best singularity-free design: 1 (beta = {math.pi / 3:.6g}, l1 = 0.5)" in printed
    assert f"peak |Fd| {free['value']:.4f} N" in printed
    assert f"{crossing['value']:.4f}" not in printed


def test_a_sweep_without_a_singularity_free_design_says_so():
    crossing = {"design": 3, "value": 12.5, "parameters": {"a": 0.2}}
    summary = {"best": {"peak_Fd_N": crossing}, "best_singularity_free": {"peak_Fd_N": None}}
    line = best_design_line(summary)
    assert line.startswith("no design is free of parallel singularities") and "12.5" not in line


def test_every_sweepable_parameter_has_an_si_unit():
    units = {name: parameter_unit(name) for name in sweepable_parameters()}
    assert set(units.values()) <= SI
    assert (units["a"], units["mechanism.m"], units["beta"], units["K"], units["A1"], units["t_switch"]) == (
        "m",
        "kg",
        "rad",
        "N/m",
        "rad",
        "s",
    )


@pytest.mark.parametrize("names", [("a", "l1"), ("beta",)])
def test_every_axis_of_the_sweep_figures_carries_its_unit(names):
    n = 4
    cols = {name: [0.1 * (k + 1) for k in range(n)] for name in names}
    table = pa.table(
        {
            **cols,
            "feasible": [True, True, True, False],
            "peak_Fd_N": [20.0, 21.0, 22.0, None],
            "n_parallel": [0, 2, 0, None],
            "min_dist_parallel_s": [4.0, 1e-3, 4.0, None],
        }
    )
    figures = sweep_figures(table, names)
    labels = [
        label
        for fig in figures.values()
        for ax in fig.axes
        for label in (ax.get_xlabel(), ax.get_ylabel())
        if label and ax.get_label() != "<colorbar>"
    ]
    assert labels and all(label.endswith("]") and label.rsplit("[", 1)[1][:-1] in SI for label in labels), labels
    peak = figures["sweep_peak_force.png"].axes[0]
    assert peak.get_xlabel() == f"{names[0]} [{parameter_unit(names[0])}]"
