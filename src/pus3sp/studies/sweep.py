"""Parameter sweeps: the inverse dynamics of many designs, in batches on Dask.

A *design* is the base :class:`~pus3sp.params.RunConfig` with some parameters changed (any float field
of :class:`~pus3sp.params.MechanismParams` or :class:`~pus3sp.params.CaseStudy`, see
:func:`sweepable_parameters`). Every design is computed by the batched engine
(:func:`pus3sp.dynamics.batched.inverse_dynamics`) along a motion law: the design's own case study by
default, or one :class:`~pus3sp.motion.laws.MotionLaw` for all designs. :func:`evaluate_design` turns
the forces into one row of headline numbers (:class:`DesignResult`); a design that cannot be computed
(an unreachable pose, a non-physical parameter) gets ``feasible = False`` and the reason, never a
crash. A :class:`SweepSpec` (a full grid, or N random designs in a box) says which designs; one
task of a sweep (:func:`partition_task`) computes a fixed range of them.

The output folder of a sweep (its Parquet dataset written partition by partition, resumable, the
summary and figures) is :mod:`pus3sp.output.sweep_dataset`, whose :func:`~pus3sp.output.sweep_dataset.run_sweep`
runs a spec on a :class:`~pus3sp.studies.cluster.Engine`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pus3sp.closedchain.numbers import PLAIN_NUMBER, plain_number
from pus3sp.closedchain.singular import SingularKind
from pus3sp.dynamics.batched import inverse_dynamics
from pus3sp.errors import InputError, Pus3spError
from pus3sp.motion.laws import CaseStudyLaw, MotionLaw
from pus3sp.params import LIMITS, CaseStudy, MechanismParams, RunConfig
from pus3sp.studies.cluster import Engine
from pus3sp.studies.long_run import cached_mechanism
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances

#: Samples per task the default batch size aims at (about 10 s of the batched engine on one core).
TASK_SAMPLES = 400_000

_SECTIONS: dict[str, type] = {"mechanism": MechanismParams, "case_study": CaseStudy}

# --- parameters -----------------------------------------------------------------------------------


def sweepable_parameters() -> dict[str, tuple[str, str]]:
    """Every parameter a sweep may change: name -> (section, field).

    The float fields of MechanismParams and CaseStudy, read from the dataclasses (so a field added
    there is sweepable at once). A name is also accepted qualified, e.g. ``mechanism.a``.
    """
    out: dict[str, tuple[str, str]] = {}
    for section, cls in _SECTIONS.items():
        for f in dataclasses.fields(cls):
            default = f.default
            if isinstance(default, float) and not isinstance(default, bool):
                out.setdefault(f.name, (section, f.name))
                out[f"{section}.{f.name}"] = (section, f.name)
    return out


#: The unit of every float field of :class:`~pus3sp.params.CaseStudy` (the mechanism's are in
#: :data:`pus3sp.params.LIMITS`).
CASE_STUDY_UNITS = {"A1": "rad", "A2": "rad", "A3": "rad", "t_switch": "s", "t_end": "s", "depth": "m", "dt": "s"}


def parameter_unit(name: str) -> str:
    """The SI unit of a sweepable parameter (``"m"``, ``"kg"``, ``"rad"``, ...)."""
    section, name = resolve_parameter(name)
    return LIMITS[name][1] if section == "mechanism" else CASE_STUDY_UNITS[name]


def _valid_names() -> str:
    return ", ".join(n for n in sweepable_parameters() if "." not in n)


def resolve_parameter(name: str, what: str = "--grid") -> tuple[str, str]:
    """(section, field) of a parameter name.

    Raises:
        InputError: an unknown name (the message lists the valid ones).
    """
    known = sweepable_parameters()
    if name not in known:
        raise InputError(f"{what}: unknown parameter {name!r}; valid parameters are {_valid_names()}")
    return known[name]


def design_config(base: RunConfig, names: Sequence[str], values: Sequence[float] | np.ndarray) -> RunConfig:
    """``base`` with each parameter of ``names`` set to its value.

    Raises:
        ParameterError: a value the mechanism or the case study refuses (e.g. rods too short).
    """
    changes: dict[str, dict[str, Any]] = {"mechanism": {}, "case_study": {}}
    for name, value in zip(names, values):
        section, key = resolve_parameter(name)
        changes[section][key] = float(value)
    mech = replace(base.mechanism, **changes["mechanism"]) if changes["mechanism"] else base.mechanism
    cs = replace(base.case_study, **changes["case_study"]) if changes["case_study"] else base.case_study
    return RunConfig(mechanism=mech, case_study=cs)


@dataclass(frozen=True)
class GridAxis:
    """One swept parameter: ``count`` values from ``start`` to ``stop`` (both included), evenly spaced.

    ``count`` is None for a range alone (``NAME=LO:HI``: a box side for random designs or a search).
    """

    name: str
    start: float
    stop: float
    count: int | None = None

    def values(self) -> np.ndarray:
        """The grid values, shape (count,)."""
        if self.count is None:
            raise InputError(f"--grid {self.name}: a grid needs NAME=START:STOP:COUNT")
        return np.linspace(self.start, self.stop, self.count)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "start": self.start, "stop": self.stop, "count": self.count}


def parse_axis(text: str, option: str = "--grid", need_count: bool = True) -> GridAxis:
    """``NAME=START:STOP:COUNT`` (or ``NAME=LO:HI`` where ``need_count`` is False) as a GridAxis.

    Raises:
        InputError: the text is malformed, the name unknown, a number not finite, COUNT < 1, or
            COUNT = 1 with START != STOP.
    """
    form = "NAME=START:STOP:COUNT" if need_count else "NAME=LO:HI"
    name, eq, rest = text.partition("=")
    name = name.strip()
    parts = rest.split(":")
    if not eq or not name or len(parts) not in ((3,) if need_count else (2, 3)):
        raise InputError(f"{option} {text!r}: expected {form}, e.g. a=0.18:0.22:5")
    resolve_parameter(name, option)
    nums = []
    for label, part in zip(("START", "STOP") if need_count else ("LO", "HI"), parts[:2]):
        part = part.strip()
        value = plain_number(part)
        if value is None:
            raise InputError(f"{option} {text!r}: {label} {part!r} is not a finite number ({PLAIN_NUMBER})")
        nums.append(value)
    count: int | None = None
    if len(parts) == 3:
        c = parts[2].strip()
        if not re.fullmatch(r"[-+]?\d+", c):
            raise InputError(f"{option} {text!r}: COUNT {c!r} is not a whole number")
        count = int(c)
        if count < 1:
            raise InputError(f"{option} {text!r}: COUNT = {count} must be >= 1")
        if count == 1 and nums[0] != nums[1]:
            raise InputError(f"{option} {text!r}: COUNT = 1 needs START = STOP (one value: {name}=V:V:1)")
    return GridAxis(name, nums[0], nums[1], count)


# --- the designs of a sweep ---------------------------------------------------------------------


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep computes: the designs and how they are cut into tasks.

    Attributes:
        base: the configuration every design starts from.
        axes: the swept parameters (names must differ).
        random: None for the full grid (the product of the axes' values, C order), or the number of
            designs drawn uniformly in the box of the axes' [start, stop] ranges (COUNT unused).
        seed: the random draw's seed (design k's values depend on the seed and k alone).
        batch: designs per task (and per Parquet partition); None: about :data:`TASK_SAMPLES`
            samples per task, at least 16 tasks where there are that many designs.
    """

    base: RunConfig = field(default_factory=RunConfig)
    axes: tuple[GridAxis, ...] = ()
    random: int | None = None
    seed: int = 0
    batch: int | None = None

    def __post_init__(self) -> None:
        if not self.axes:
            raise InputError("a sweep needs at least one --grid NAME=START:STOP:COUNT")
        keys = [resolve_parameter(a.name) for a in self.axes]
        dupes = sorted({a.name for a, k in zip(self.axes, keys) if keys.count(k) > 1})
        if dupes:
            raise InputError(f"--grid: parameter(s) {dupes} given more than once")
        if self.random is not None:
            if self.random < 1:
                raise InputError(f"--random {self.random}: the number of designs must be >= 1")
        else:
            for a in self.axes:
                if a.count is None:
                    raise InputError(f"--grid {a.name}: a full grid needs NAME=START:STOP:COUNT (or give --random N)")
        if self.batch is not None and self.batch < 1:
            raise InputError(f"--batch {self.batch}: designs per task must be >= 1")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    @property
    def n_designs(self) -> int:
        if self.random is not None:
            return int(self.random)
        return math.prod(int(a.count or 1) for a in self.axes)

    def batch_size(self, samples_per_design: int) -> int:
        """Designs per task (see :attr:`batch`)."""
        if self.batch is not None:
            return int(self.batch)
        return max(1, min(TASK_SAMPLES // max(1, samples_per_design), math.ceil(self.n_designs / 16)))

    def values(self, k0: int, k1: int) -> np.ndarray:
        """The parameter values of designs k0 <= k < k1, shape (k1 - k0, len(axes))."""
        k1 = min(k1, self.n_designs)
        n, p = max(0, k1 - k0), len(self.axes)
        if self.random is not None:
            bits = np.random.PCG64(self.seed)
            bits.advance(k0 * p)  # design k uses draws k p ... k p + p - 1, whatever the batch
            u = np.random.Generator(bits).random((n, p))
            lo = np.array([a.start for a in self.axes])
            hi = np.array([a.stop for a in self.axes])
            return lo + (hi - lo) * u
        idx = np.unravel_index(np.arange(k0, k1), tuple(int(a.count or 1) for a in self.axes))
        return np.stack([a.values()[i] for a, i in zip(self.axes, idx)], axis=1)

    def to_dict(self) -> dict[str, Any]:
        return {
            "parameters": list(self.names),
            "axes": [a.to_dict() for a in self.axes],
            "random": self.random,
            "seed": self.seed if self.random is not None else None,
            "base": {
                "mechanism": dataclasses.asdict(self.base.mechanism),
                "case_study": dataclasses.asdict(self.base.case_study),
            },
        }


# --- one design -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class DesignResult:
    """The headline numbers of one design (the columns of
    :data:`pus3sp.output.sweep_dataset.COLUMNS`; None where not determined)."""

    feasible: bool
    valid: bool = False
    peak_Fd_N: float | None = None
    peak_F4_N: float | None = None
    rms_Fd_N: float | None = None
    n_parallel: int | None = None
    parallel_s: tuple[float, ...] | None = None
    removable_s: tuple[float, ...] | None = None
    min_dist_parallel_s: float | None = None
    min_lock_margin_N: float | None = None
    n_samples: int | None = None
    n_well_conditioned: int | None = None
    error: str = ""


def evaluate_design(
    config: RunConfig, law: MotionLaw | None = None, tol: Tolerances = DEFAULT_TOLERANCES
) -> DesignResult:
    """One design's inverse dynamics along ``law`` (default: its case study) by the batched engine.

    Never raises for a design that cannot be computed: the result has ``feasible = False`` and the
    reason (an error of another kind than pus3sp's own is reported as unexpected).
    """
    try:
        mech = cached_mechanism(config.mechanism)
        motion = CaseStudyLaw(config.case_study, mech.params) if law is None else law
        ft = inverse_dynamics(mech, motion, tol=tol)
    except Pus3spError as exc:
        return DesignResult(feasible=False, error=f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # one design must not stop a sweep of millions; say it is not ours
        return DesignResult(feasible=False, error=f"unexpected error (please report it): {type(exc).__name__}: {exc}")
    wc = ft.well_conditioned(tol)
    parallel = tuple(float(s.t_s) for s in ft.singularities if s.kind is SingularKind.PARALLEL)
    removable = tuple(float(s.t_s) for s in ft.singularities if s.kind is SingularKind.REMOVABLE)
    fd = ft.Fd[wc]
    c1 = wc & (ft.config == 1)
    return DesignResult(
        feasible=True,
        valid=bool(ft.is_valid(tol)),
        peak_Fd_N=float(np.max(np.abs(fd))) if fd.size else None,
        peak_F4_N=float(np.max(np.linalg.norm(ft.F4_Q[wc], axis=1))) if fd.size else None,
        rms_Fd_N=float(np.sqrt(np.mean(fd**2))) if fd.size else None,
        n_parallel=len(parallel),
        parallel_s=parallel,
        removable_s=removable,
        min_dist_parallel_s=min_distance(ft.t, parallel),
        min_lock_margin_N=float(config.mechanism.F_pre - np.max(ft.F4_Q[c1, 2])) if c1.any() else None,
        n_samples=len(ft),
        n_well_conditioned=int(np.sum(wc)),
    )


def min_distance(t: np.ndarray, instants: Sequence[float]) -> float:
    """The smallest |t_k - t_s| over the samples t (N,) [s] (sorted) and the instants; t[-1] - t[0] if none."""
    if not instants:
        return float(t[-1] - t[0])
    ts = np.asarray(instants, dtype=float)
    k = np.clip(np.searchsorted(t, ts), 1, len(t) - 1)
    return float(np.min(np.minimum(np.abs(t[k] - ts), np.abs(t[k - 1] - ts))))


def evaluate_batch(
    base: RunConfig,
    names: tuple[str, ...],
    values: np.ndarray,
    law: MotionLaw | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> list[DesignResult]:
    """The designs ``base`` + ``names`` = each row of ``values`` (B, P): one task of a sweep."""
    out = []
    for row in values:
        try:
            config = design_config(base, names, row)
        except Pus3spError as exc:
            out.append(DesignResult(feasible=False, error=f"{type(exc).__name__}: {exc}"))
            continue
        out.append(evaluate_design(config, law, tol))
    return out


def sweep(
    configs: Sequence[RunConfig],
    *,
    law: MotionLaw | None = None,
    engine: Engine | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> list[DesignResult]:
    """Evaluate every configuration (one task each) on ``engine`` (default: this process); input order is kept."""
    runner = engine or Engine()
    return list(runner.imap(_evaluate_one, ((c, law, tol) for c in configs)))


def _evaluate_one(config: RunConfig, law: MotionLaw | None, tol: Tolerances) -> DesignResult:
    return evaluate_design(config, law, tol)


def partition_task(
    base: RunConfig,
    names: tuple[str, ...],
    designs: np.ndarray,
    values: np.ndarray,
    law: MotionLaw | None,
    tol: Tolerances,
) -> list[DesignResult]:
    """One task of :func:`run_sweep`: the designs of one partition."""
    return evaluate_batch(base, names, values, law, tol)
