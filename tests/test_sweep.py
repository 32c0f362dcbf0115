"""Parameter sweeps: the same numbers over processes as serially, and a failing point is named."""

from __future__ import annotations

from dataclasses import replace

import pytest

from pus3sp.errors import InputError as SweepError
from pus3sp.params import RunConfig
from pus3sp.studies.sweep import sweep

BASE = replace(RunConfig(), case_study=replace(RunConfig().case_study, dt=0.005))


def _configs(values, key="a"):
    return [replace(BASE, mechanism=replace(BASE.mechanism, **{key: v})) for v in values]


def test_sweep_over_two_processes_equals_the_serial_sweep():
    configs = _configs([0.18, 0.2, 0.22])
    assert sweep(configs, jobs=2) == sweep(configs, jobs=1)


def test_the_papers_point_of_a_sweep_has_the_papers_singularities():
    (pt,) = sweep(_configs([0.2]))
    assert pt.parallel_s == pytest.approx([0.7295333420, 1.2704666580, 2.7302779258, 3.2697220742], abs=1e-9)
    assert pt.removable_s == pytest.approx([0.0, 1.0, 2.0, 3.0, 4.0], abs=1e-12)


def test_an_unreachable_point_is_named():
    with pytest.raises(SweepError, match=r"sweep point 1 .*UnreachablePoseError: leg \d cannot reach"):
        sweep(_configs([0.28, 0.07], key="l1"))
