"""A design search: the design that minimises the peak (or rms) driving force under constraints.

Method: differential evolution (``scipy.optimize.differential_evolution``, strategy ``best1bin``,
Storn and Price 1997), a derivative-free evolutionary method; the objective (a maximum over samples)
is not smooth, so no gradient polish follows (``polish=False``). Constraints, by Lampinen's
feasibility rules as scipy applies them (a feasible candidate beats an infeasible one; two infeasible
ones compare by their total violation):

* the design is computed along the whole motion (every pose reachable), with forces on some
  well-conditioned samples: ``reachable >= 0`` (0 or -1);
* no parallel singularity along the motion: ``-n_parallel >= 0``. (As every parallel instant the
  engine finds lies within the motion, a design with one has ``min_dist_parallel_s`` below half a
  sample step: "no parallel instant within a margin of the motion" is this constraint for any margin
  above that.)
* a non-negative lock margin, ``F_pre - max Fw >= 0`` over the well-conditioned samples of
  configuration 1 (the force-triggered slide stays locked).

Parallel: scipy evaluates each generation as one batch (``vectorized=True``, ``updating='deferred'``);
the batch is cut into tasks that run on the Dask :class:`~pus3sp.studies.cluster.Engine` (the same
one the sweeps use). The constraints and the objective of a candidate come from one evaluation
(:func:`pus3sp.studies.sweep.evaluate_design`), cached, so no design is computed twice. The search
is deterministic for a seed and does not depend on the number of workers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pus3sp.errors import InputError
from pus3sp.motion.laws import MotionLaw
from pus3sp.params import RunConfig
from pus3sp.studies.cluster import Engine
from pus3sp.studies.sweep import DesignResult, GridAxis, design_config, evaluate_batch, resolve_parameter
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances

#: Objectives: option value -> column of the design's row.
OBJECTIVES = {"peak_Fd": "peak_Fd_N", "rms_Fd": "rms_Fd_N"}
CONSTRAINTS = ("reachable", "no_parallel", "lock_margin_N")
#: The lock-margin constraint's value of a design without one (not computed) [N]: a large violation.
NO_MARGIN_N = -1e6


@dataclass(frozen=True)
class Bound:
    """A design parameter and its range LO < HI."""

    name: str
    lo: float
    hi: float


def parse_bound(text: str) -> Bound:
    """``NAME=LO:HI`` as a Bound.

    Raises:
        InputError: malformed, unknown name, not finite, or LO >= HI (bounds reversed or empty).
    """
    from pus3sp.studies.sweep import parse_axis

    axis: GridAxis = parse_axis(text, "--bounds", need_count=False)
    if axis.count is not None:
        raise InputError(f"--bounds {text!r}: expected NAME=LO:HI (a range, no COUNT)")
    if not axis.start < axis.stop:
        raise InputError(
            f"--bounds {text!r}: LO = {axis.start!r} must be below HI = {axis.stop!r}"
            + (" (the bounds are reversed)" if axis.start > axis.stop else "")
        )
    return Bound(axis.name, axis.start, axis.stop)


def constraint_values(r: DesignResult, objective: str) -> np.ndarray:
    """The constraints of :data:`CONSTRAINTS` for one design, each >= 0 when met, shape (3,)."""
    computed = r.feasible and getattr(r, OBJECTIVES[objective]) is not None
    return np.array(
        [
            0.0 if computed else -1.0,
            -float(r.n_parallel) if computed and r.n_parallel is not None else -1.0,
            float(r.min_lock_margin_N) if computed and r.min_lock_margin_N is not None else NO_MARGIN_N,
        ]
    )


@dataclass(frozen=True)
class SearchResult:
    """The outcome of :func:`optimize_design`.

    Attributes:
        names: the parameters searched; best: their values at the best design found (None: no
            candidate met every constraint); best_config: the best design's configuration;
        objective: the objective's name; best_value: its value at the best design [N];
        best_row: the best design's numbers; constraints: its constraint values (:data:`CONSTRAINTS`);
        generations, evaluations: generations run and designs computed; converged, message: scipy's word;
        history: one entry per candidate computed: ``generation`` (M,), ``objective`` (M,), the
            constraints, the parameters, ``feasible`` (M,) (every constraint met), ``error``.
    """

    names: tuple[str, ...]
    best: dict[str, float] | None
    best_config: RunConfig | None
    objective: str
    best_value: float | None
    best_row: DesignResult | None
    constraints: dict[str, float] | None
    generations: int
    evaluations: int
    converged: bool
    message: str
    history: dict[str, list[Any]]


class _Problem:
    """The designs of a search, evaluated batch by batch on an engine, cached by their exact values."""

    def __init__(
        self,
        base: RunConfig,
        names: tuple[str, ...],
        objective: str,
        law: MotionLaw | None,
        engine: Engine,
        tol: Tolerances,
        progress: Callable[[int, int], None] | None,
        budget: int,
        evaluate: Callable[..., list[DesignResult]],
    ) -> None:
        self.base, self.names, self.objective, self.law = base, names, objective, law
        self.engine, self.tol, self.progress, self.budget, self.evaluate_fn = engine, tol, progress, budget, evaluate
        self.cache: dict[bytes, tuple[DesignResult, np.ndarray]] = {}
        self.generation = 0
        self.history: dict[str, list[Any]] = {
            "generation": [],
            **{n: [] for n in names},
            "objective": [],
            **{c: [] for c in CONSTRAINTS},
            "feasible": [],
            "error": [],
        }

    def _rows(self, x: np.ndarray) -> np.ndarray:
        """x (N,) or (N, S) from scipy -> (S, N)."""
        return np.atleast_2d(np.asarray(x, dtype=float).T) if np.ndim(x) == 2 else np.atleast_2d(x)

    def evaluate(self, X: np.ndarray) -> list[tuple[DesignResult, np.ndarray]]:
        """(result, constraints) of each row of X (S, N); new rows run on the engine as one generation."""
        keys = [row.tobytes() for row in X]
        new = list(dict.fromkeys(k for k in keys if k not in self.cache))
        if new:
            rows = np.array([np.frombuffer(k, dtype=float) for k in new])
            n_tasks = max(1, min(len(new), self.engine.slots))
            chunks = [c for c in np.array_split(np.arange(len(new)), n_tasks) if c.size]
            args = ((self.base, self.names, rows[c], self.law, self.tol) for c in chunks)
            results = [r for part in self.engine.imap(self.evaluate_fn, args) for r in part]
            for k, row, r in zip(new, rows, results):
                c = constraint_values(r, self.objective)
                self.cache[k] = (r, c)
                value = getattr(r, OBJECTIVES[self.objective])
                h = self.history
                h["generation"].append(self.generation)
                for n, v in zip(self.names, row):
                    h[n].append(float(v))
                h["objective"].append(value)
                for name, cv in zip(CONSTRAINTS, c):
                    h[name].append(float(cv))
                h["feasible"].append(bool(np.all(c >= 0)))
                h["error"].append(r.error)
            probe = len(keys) == 1 and len(self.history["generation"]) == 1  # scipy's shape probe of the constraint
            if not probe:  # (population[0], evaluated before the initial population: it belongs to it)
                self.generation += 1
            if self.progress is not None:
                self.progress(min(len(self.history["generation"]), self.budget), self.budget)
        return [self.cache[k] for k in keys]

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """scipy's vectorized constraint: x (N, S) -> (3, S)."""
        out = np.array([c for _, c in self.evaluate(self._rows(x))]).T
        return out if np.ndim(x) == 2 else out[:, 0]

    def objective_values(self, x: np.ndarray) -> np.ndarray:
        """scipy's vectorized objective: x (N, S) -> (S,) [N] (inf where not computed)."""
        vals = [getattr(r, OBJECTIVES[self.objective]) for r, _ in self.evaluate(self._rows(x))]
        return np.array([np.inf if v is None else float(v) for v in vals])


def optimize_design(
    bounds: Sequence[Bound],
    *,
    base: RunConfig | None = None,
    objective: str = "peak_Fd",
    law: MotionLaw | None = None,
    engine: Engine | None = None,
    seed: int = 0,
    popsize: int = 15,
    maxiter: int = 30,
    tol: float = 1e-3,
    tolerances: Tolerances = DEFAULT_TOLERANCES,
    progress: Callable[[int, int], None] | None = None,
    evaluate: Callable[..., list[DesignResult]] = evaluate_batch,
) -> SearchResult:
    """Minimise ``objective`` over the ``bounds`` (the other parameters as in ``base``), by differential
    evolution on ``engine`` (default: this process); see the module docstring.

    ``popsize``: candidates per generation per parameter (scipy's meaning); ``maxiter``: generations
    after the initial one; ``tol``: scipy's relative convergence tolerance. ``progress(done, budget)``
    counts designs computed. ``evaluate``: the batch evaluator (the default computes the designs;
    tests may pass another with the same signature as :func:`pus3sp.studies.sweep.evaluate_batch`).

    Raises:
        InputError: no bounds, a parameter twice, an unknown objective, a case-study parameter along a
            given ``law``.
    """
    from scipy.optimize import NonlinearConstraint, differential_evolution

    if not bounds:
        raise InputError("a design search needs at least one --bounds NAME=LO:HI")
    if objective not in OBJECTIVES:
        raise InputError(f"--objective {objective!r}: valid objectives are {', '.join(OBJECTIVES)}")
    keys = [resolve_parameter(b.name, "--bounds") for b in bounds]
    if len(set(keys)) != len(keys):
        raise InputError(f"--bounds: a parameter is given more than once ({', '.join(b.name for b in bounds)})")
    if law is not None and any(section == "case_study" for section, _ in keys):
        raise InputError("--bounds: case-study parameters do not change a motion given as a law (--motion)")
    base = base or RunConfig()
    names = tuple(b.name for b in bounds)
    runner = engine or Engine()
    n_pop = max(5, popsize * len(names))  # scipy's population size
    problem = _Problem(base, names, objective, law, runner, tolerances, progress, n_pop * (maxiter + 1), evaluate)
    result = differential_evolution(
        problem.objective_values,
        [(b.lo, b.hi) for b in bounds],
        constraints=(NonlinearConstraint(problem.constraints, 0.0, np.inf),),
        strategy="best1bin",
        popsize=popsize,
        maxiter=maxiter,
        tol=tol,
        rng=np.random.default_rng(seed),
        polish=False,
        init="latinhypercube",
        updating="deferred",
        vectorized=True,
    )
    best_x = np.asarray(result.x, dtype=float)
    row, cons = problem.evaluate(best_x[None, :])[0]
    ok = bool(np.all(cons >= 0))
    value = getattr(row, OBJECTIVES[objective])
    return SearchResult(
        names=names,
        best={n: float(v) for n, v in zip(names, best_x)} if ok else None,
        best_config=design_config(base, names, best_x) if ok else None,
        objective=objective,
        best_value=None if (not ok or value is None) else float(value),
        best_row=row if ok else None,
        constraints={n: float(c) for n, c in zip(CONSTRAINTS, cons)} if ok else None,
        generations=int(result.nit),
        evaluations=len(problem.history["generation"]),
        converged=bool(result.success),
        message=str(result.message),
        history=problem.history,
    )


def config_toml(config: RunConfig, comment: str = "") -> str:
    """A configuration as TOML with [mechanism] and [case_study] tables (what ``--config`` reads)."""
    import dataclasses

    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    for section, obj in (("mechanism", config.mechanism), ("case_study", config.case_study)):
        lines += ["", f"[{section}]"] if lines else [f"[{section}]"]
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if f.name == "inertia":
                rows = ", ".join("[" + ", ".join(_toml_float(x) for x in row) + "]" for row in v)
                lines.append(f"{f.name} = [{rows}]")
            else:
                lines.append(f"{f.name} = {_toml_float(v)}")
    return "\n".join(lines) + "\n"


def _toml_float(x: float) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise InputError(f"{x!r} cannot be written to a configuration")
    return repr(x)  # repr round-trips a float exactly
