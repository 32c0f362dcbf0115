"""Parameter sweeps: the case study for many configurations, serially or over processes.

Each configuration is computed by the batched engine (:mod:`pus3sp.dynamics.batched`) in one piece; the
result of a sweep does not depend on ``jobs`` (the same deterministic function per configuration,
results returned in input order).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pus3sp.dynamics.batched import inverse_dynamics
from pus3sp.errors import InputError
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.params import RunConfig


@dataclass(frozen=True)
class SweepPoint:
    """Headline numbers of one configuration's case study (regular samples, i.e. outside the parallel bands).

    peak_Fd_N: max |Fd_i| [N]; peak_F4_N: max |F4| [N]; peak_F_ext_N: max |F_ext| [N];
    parallel_s / removable_s: the singular instants [s]; min_cond / max_cond: of the wrench matrix.
    """

    config: RunConfig
    peak_Fd_N: float
    peak_F4_N: float
    peak_F_ext_N: float
    parallel_s: tuple[float, ...]
    removable_s: tuple[float, ...]
    min_cond: float
    max_cond: float


def evaluate(config: RunConfig) -> SweepPoint:
    """The case study of one configuration by the batched engine."""
    mech = build_mechanism(config.mechanism)
    ft = inverse_dynamics(mech, CaseStudyLaw(config.case_study, mech.params))
    ok = ft.singular != "parallel"
    return SweepPoint(
        config=config,
        peak_Fd_N=float(np.max(np.abs(ft.Fd[ok]))),
        peak_F4_N=float(np.max(np.linalg.norm(ft.F4_Q[ok], axis=1))),
        peak_F_ext_N=float(np.max(np.abs(ft.F_ext[ok]))),
        parallel_s=tuple(s.t_s for s in ft.singularities if s.kind == "parallel"),
        removable_s=tuple(s.t_s for s in ft.singularities if s.kind == "removable"),
        min_cond=float(np.min(ft.cond)),
        max_cond=float(np.max(ft.cond[ok])),
    )


def sweep(configs: Sequence[RunConfig], jobs: int = 1) -> list[SweepPoint]:
    """Evaluate every configuration; ``jobs`` > 1 uses that many worker processes. Input order is kept.

    A configuration that fails (e.g. an unreachable pose) raises its error, naming the configuration.
    """
    if jobs < 1:
        raise ValueError(f"jobs = {jobs} must be >= 1")
    if jobs == 1 or len(configs) <= 1:
        return [_evaluate_named(k, c) for k, c in enumerate(configs)]
    with mp.get_context("fork").Pool(min(jobs, len(configs))) as pool:
        return pool.starmap(_evaluate_named, list(enumerate(configs)))


def _evaluate_named(k: int, config: RunConfig) -> SweepPoint:
    try:
        return evaluate(config)
    except ValueError as exc:
        raise InputError(f"sweep point {k} ({config.mechanism}): {type(exc).__name__}: {exc}") from None
