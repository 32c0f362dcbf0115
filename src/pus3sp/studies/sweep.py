"""Parameter sweeps: the inverse dynamics of many designs, in batches on Dask, into a Parquet dataset.

A *design* is the base :class:`~pus3sp.params.RunConfig` with some parameters changed (any float field
of :class:`~pus3sp.params.MechanismParams` or :class:`~pus3sp.params.CaseStudy`, see
:func:`sweepable_parameters`). Every design is computed by the batched engine
(:func:`pus3sp.dynamics.batched.inverse_dynamics`) along a motion law: the design's own case study by
default, or one :class:`~pus3sp.motion.laws.MotionLaw` for all designs. :func:`evaluate_design` turns
the forces into one row of headline numbers (:data:`COLUMNS`); a design that cannot be computed
(an unreachable pose, a non-physical parameter) gets ``feasible = False`` and the reason, never a
crash.

:func:`run_sweep` runs a :class:`SweepSpec` (a full grid, or N random designs in a box) on an
:class:`~pus3sp.studies.cluster.Engine`, many designs per task, and writes the output folder:

* ``sweep.parquet/`` a Parquet dataset, one file ``part-NNNNNN.parquet`` per task (a fixed range of
  design indices), each written atomically as its task finishes; rows sorted by design index;
* ``sweep_spec.json`` what the sweep is (written first: a resumed run must match it);
* ``summary.json`` and the figures, written atomically once every partition exists.

A sweep's folder grows partition by partition, so it is not swapped in whole as the other commands'
folders are (:class:`~pus3sp.output.atomic.OutputFolder`): a killed sweep keeps its finished
partitions and ``resume=True`` computes only the missing ones. Each partition depends only on the
spec and its index, never on the number of workers or the order in which tasks finish, so a resumed
sweep gives the same dataset as an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pus3sp.closedchain.singular import SingularKind
from pus3sp.dynamics.batched import inverse_dynamics
from pus3sp.errors import InputError, OutputError, Pus3spError
from pus3sp.motion.laws import CaseStudyLaw, MotionLaw
from pus3sp.params import CaseStudy, MechanismParams, RunConfig
from pus3sp.studies.cluster import Engine
from pus3sp.studies.long_run import cached_mechanism
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances

if TYPE_CHECKING:
    import pyarrow as pa

DATASET, SPEC, SUMMARY = "sweep.parquet", "sweep_spec.json", "summary.json"
LOCK = ".pus3sp-sweep.lock"
FORMAT = 1
#: Samples per task the default batch size aims at (about 10 s of the batched engine on one core).
TASK_SAMPLES = 400_000

_SECTIONS: dict[str, type] = {"mechanism": MechanismParams, "case_study": CaseStudy}

#: The columns of ``sweep.parquet`` besides the swept parameters (one column each, float64, SI units).
COLUMNS: dict[str, str] = {
    "design": "design index: the position in the grid (C order, the first --grid slowest) or in the random draw",
    "feasible": "true when the design was computed along the whole motion (every pose reachable)",
    "valid": "true when the result passes its own checks (ForceTrajectory.is_valid: closure and dynamics residuals)",
    "peak_Fd_N": "max |Fd_i| over the three actuators and the well-conditioned samples [N]",
    "peak_F4_N": "max |F4| (the middle leg's force on the platform) over the well-conditioned samples [N]",
    "rms_Fd_N": "root mean square of Fd_i over the three actuators and the well-conditioned samples [N]",
    "n_parallel": "number of parallel-singularity instants along the motion",
    "parallel_s": "the parallel-singularity instants [s]",
    "removable_s": "the removable singular instants [s] (a finite force limit exists there)",
    "min_dist_parallel_s": "the smallest time from any sample of the motion to a parallel instant [s]; the "
    "motion's full length when there is none",
    "min_lock_margin_N": "F_pre - max Fw over the well-conditioned samples of configuration 1 [N]; negative: "
    "the force-triggered slide would unlock",
    "n_samples": "samples of the motion",
    "n_well_conditioned": "samples with forces and wrench-matrix condition number below "
    "Tolerances.well_conditioned_cond (the ones the peaks, the rms and the lock margin use)",
    "error": "empty, or why the design could not be computed",
}

#: Criteria of the best designs in ``summary.json``: column -> "min" or "max".
CRITERIA = {
    "peak_Fd_N": "min",
    "peak_F4_N": "min",
    "rms_Fd_N": "min",
    "min_dist_parallel_s": "max",
    "min_lock_margin_N": "max",
}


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


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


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
        if not re.fullmatch(_NUMBER, part) or not math.isfinite(float(part)):
            raise InputError(f"{option} {text!r}: {label} {part!r} is not a finite number")
        nums.append(float(part))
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
    """The headline numbers of one design (see :data:`COLUMNS`; None where not determined)."""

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


# --- the dataset ----------------------------------------------------------------------------------


def schema(names: Sequence[str]) -> pa.Schema:
    """The Arrow schema of ``sweep.parquet`` for swept parameters ``names`` (descriptions in the metadata)."""
    import pyarrow as pa

    types: dict[str, Any] = {
        "design": pa.int64(),
        **{n: pa.float64() for n in names},
        "feasible": pa.bool_(),
        "valid": pa.bool_(),
        "peak_Fd_N": pa.float64(),
        "peak_F4_N": pa.float64(),
        "rms_Fd_N": pa.float64(),
        "n_parallel": pa.int32(),
        "parallel_s": pa.list_(pa.float64()),
        "removable_s": pa.list_(pa.float64()),
        "min_dist_parallel_s": pa.float64(),
        "min_lock_margin_N": pa.float64(),
        "n_samples": pa.int64(),
        "n_well_conditioned": pa.int64(),
        "error": pa.string(),
    }
    docs = {**COLUMNS, **{n: f"swept parameter {n} (SI units, see pus3sp.params)" for n in names}}
    required = {"design", "feasible", "valid", "error", *names}
    fields = [pa.field(n, t, nullable=n not in required, metadata={"description": docs[n]}) for n, t in types.items()]
    return pa.schema(fields, metadata={"pus3sp.format": str(FORMAT)})


def results_table(
    names: Sequence[str], designs: np.ndarray, values: np.ndarray, results: Sequence[DesignResult]
) -> pa.Table:
    """Rows of a sweep as an Arrow table (sorted by design index; None becomes null, never NaN)."""
    import pyarrow as pa

    order = np.argsort(designs, kind="stable")
    designs, values = designs[order], values[order]
    results = [results[i] for i in order]
    cols: dict[str, Any] = {"design": designs.astype(np.int64)}
    for j, n in enumerate(names):
        cols[n] = values[:, j].astype(float)
    for f in dataclasses.fields(DesignResult):
        cols[f.name] = [getattr(r, f.name) for r in results]
    sch = schema(names)
    return pa.table({n: cols[n] for n in sch.names}, schema=sch)


def read_sweep(out: str | Path, columns: Sequence[str] | None = None) -> pa.Table:
    """The rows of a sweep's dataset (every finished partition), sorted by design index."""
    import pyarrow.parquet as pq

    files = sorted((Path(out) / DATASET).glob("part-*.parquet"))
    if not files:
        raise InputError(f"{str(Path(out) / DATASET)!r} holds no partitions")
    cols = None if columns is None else list(dict.fromkeys(["design", *columns]))
    import pyarrow as pa

    table = pa.concat_tables([pq.read_table(f, columns=cols) for f in files])
    return table.sort_by("design")


# --- running a sweep ------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes:
        out: the output folder; n_designs: designs of the spec; computed: designs computed by this run;
        reused: designs found in partitions of an earlier run; summary: the summary (as written);
        files: the files written at the end (summary and figures).
    """

    out: Path
    n_designs: int
    computed: int
    reused: int
    summary: dict[str, Any]
    files: tuple[Path, ...]


def motion_description(law: MotionLaw | None, base: RunConfig) -> dict[str, Any]:
    """What the motion of a sweep is, for its spec and summary."""
    if law is None:
        return {"law": "case_study", "note": "each design's own case study ([case_study] of the design)"}
    t = law.sample_times()
    return {
        "law": type(law).__name__,
        "t_span_s": list(law.t_span),
        "samples": len(t),
        "source": getattr(law, "source", None),
    }


def _samples_per_design(law: MotionLaw | None, base: RunConfig) -> int:
    if law is None:
        return CaseStudyLaw(base.case_study, base.mechanism).n_samples
    return len(law.sample_times())


def spec_record(
    spec: SweepSpec, law: MotionLaw | None, batch: int, tol: Tolerances = DEFAULT_TOLERANCES
) -> dict[str, Any]:
    """The content of ``sweep_spec.json``: everything the dataset's rows depend on."""
    from pus3sp import __version__

    return {
        "format": FORMAT,
        **spec.to_dict(),
        "n_designs": spec.n_designs,
        "batch": batch,
        "motion": motion_description(law, spec.base),
        "tolerances": dataclasses.asdict(tol),
        "pus3sp": __version__,
    }


def _json(data: dict[str, Any]) -> str:
    from pus3sp.output.summary import summary_json

    return summary_json(data)


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold the folder's lock: one sweep writes into a folder at a time (released even if killed)."""
    import fcntl

    try:
        fh = open(out / LOCK, "a")
    except OSError as exc:
        from pus3sp.output.atomic import output_error

        raise output_error(out / LOCK, exc, "cannot create") from None
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise OutputError(
                f"another sweep is writing into {str(out)!r}: wait for it or choose another folder"
            ) from None
        yield
    finally:
        fh.close()


def sweep_file_names() -> set[str]:
    """Every name a sweep writes into its folder."""
    from pus3sp.output.sweep_figures import SWEEP_FIGURES

    return {DATASET, SPEC, SUMMARY, LOCK, *SWEEP_FIGURES}


def check_folder(out: Path) -> None:
    """Raise where ``out`` is a file or a folder holding files a sweep does not write."""
    from pus3sp.output.atomic import output_error

    if out.exists() and not out.is_dir():
        raise OutputError(f"output folder {str(out)!r} cannot be written: it is a file")
    if out.is_dir():
        try:
            foreign = sorted(p.name for p in out.iterdir() if p.name not in sweep_file_names())
        except OSError as exc:
            raise output_error(out, exc, "output folder cannot be read:") from None
        if foreign:
            raise OutputError(
                f"output folder {str(out)!r} holds files a sweep does not write ({', '.join(foreign[:5])}): "
                "choose an empty or new folder"
            )


def _prepare_folder(out: Path, record: dict[str, Any], resume: bool) -> None:
    """Check the folder's spec against ``record`` (or write it); raise where it holds another sweep."""
    from pus3sp.output.atomic import output_error, write_text_atomic

    try:
        (out / DATASET).mkdir(exist_ok=True)
    except OSError as exc:
        raise output_error(out, exc, "output folder cannot be written:") from None
    spec_path = out / SPEC
    done = list((out / DATASET).glob("part-*.parquet"))
    if spec_path.exists():
        try:
            old = json.loads(spec_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise OutputError(f"{str(spec_path)!r} cannot be read ({exc}): choose another folder") from None
        if not resume:
            raise OutputError(
                f"output folder {str(out)!r} holds a sweep already ({len(done)} of its partitions done): pass "
                "--resume to finish it, or choose another folder"
            )
        new = json.loads(_json(record))
        diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        if diff:
            raise InputError(
                f"--resume: the sweep in {str(out)!r} is not this one (they differ in {', '.join(diff)}); "
                "give the same options as the run that started it, or choose another folder"
            )
    elif done:
        raise OutputError(f"{str(out / DATASET)!r} holds partitions but no {SPEC}: choose another folder")
    else:
        write_text_atomic(spec_path, _json(record))


def _remove_temporaries(folder: Path) -> None:
    """Temporary files of a killed run (write_atomic's hidden ``.NAME.XXXX.tmp``); safe under the lock."""
    for p in folder.glob(".*.tmp"):
        p.unlink(missing_ok=True)


def _partition_name(index: int, n_parts: int) -> str:
    return f"part-{index:0{max(6, len(str(n_parts - 1)))}d}.parquet"


def _finished(folder: Path, n_parts: int, batch: int, n_designs: int) -> set[int]:
    """Indices of the partitions already written whole (row count checked against the spec)."""
    import pyarrow.parquet as pq

    done = set()
    for index in range(n_parts):
        path = folder / _partition_name(index, n_parts)
        if not path.exists():
            continue
        try:
            rows = pq.read_metadata(path).num_rows
        except Exception:  # unreadable: computed again and replaced
            continue
        if rows == min(batch, n_designs - index * batch):
            done.add(index)
    return done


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


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    law: MotionLaw | None = None,
    engine: Engine | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    figures: bool = True,
    figure_axes: tuple[str, str] | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> SweepOutcome:
    """Compute every design of ``spec`` on ``engine`` (default: this process) into the folder ``out``.

    See the module docstring for the folder. ``progress(done, total)`` is called with design counts
    as partitions finish (an exception it raises stops the sweep; finished partitions stay).
    ``figure_axes``: the two parameters of the figures (default: the first two swept).

    Raises:
        InputError: ``resume`` onto a different sweep, a case-study parameter swept along a given
            ``law``, unknown ``figure_axes``.
        OutputError: the folder cannot be written, holds other files, or holds a sweep (without
            ``resume``).
    """
    from pus3sp.output.atomic import write_atomic

    if law is not None:
        fixed = [n for n in spec.names if resolve_parameter(n)[0] == "case_study"]
        if fixed:
            raise InputError(
                f"--grid {', '.join(fixed)}: case-study parameters do not change a motion given as a law (--motion)"
            )
    if figure_axes is not None:
        for axis in figure_axes:
            if axis not in spec.names:
                raise InputError(f"figure axis {axis!r} is not a swept parameter ({', '.join(spec.names)})")
    out = Path(out)
    n = spec.n_designs
    batch = spec.batch_size(_samples_per_design(law, spec.base))
    n_parts = math.ceil(n / batch)
    record = spec_record(spec, law, batch, tol)
    check_folder(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from pus3sp.output.atomic import output_error

        raise output_error(out, exc, "output folder cannot be written:") from None
    with _locked(out):
        _prepare_folder(out, record, resume)
        folder = out / DATASET
        _remove_temporaries(folder)
        done = _finished(folder, n_parts, batch, n)
        reused = sum(min(batch, n - i * batch) for i in done)
        todo = [i for i in range(n_parts) if i not in done]
        finished = reused
        if progress is not None:
            progress(finished, n)
        runner = engine or Engine()
        names = spec.names

        def task_args(i: int) -> tuple[Any, ...]:
            k0, k1 = i * batch, min(n, (i + 1) * batch)
            return (spec.base, names, np.arange(k0, k1), spec.values(k0, k1), law, tol)

        tasks = (task_args(i) for i in todo)  # results are small: keep the workers busy with 4 tasks each
        for j, results in runner.imap_unordered(partition_task, tasks, in_flight=4 * runner.slots):
            i = todo[j]
            k0, k1 = i * batch, min(n, (i + 1) * batch)
            table = results_table(names, np.arange(k0, k1), spec.values(k0, k1), results)
            _write_partition(write_atomic, folder / _partition_name(i, n_parts), table)
            finished += k1 - k0
            if progress is not None:
                progress(finished, n)
        summary = build_sweep_summary(out, spec, law, batch)
        files = _write_results(out, spec, summary, figures, figure_axes)
    return SweepOutcome(out, n, n - reused, reused, summary, files)


def _write_partition(write_atomic: Callable[..., Path], path: Path, table: pa.Table) -> None:
    import pyarrow.parquet as pq

    write_atomic(path, lambda tmp: pq.write_table(table, tmp))


# --- summary ----------------------------------------------------------------------------------------


def build_sweep_summary(out: Path, spec: SweepSpec, law: MotionLaw | None, batch: int) -> dict[str, Any]:
    """``summary.json`` of a finished sweep: the grid, counts, the best designs by each criterion, versions."""
    import pyarrow.compute as pc

    from pus3sp.output.summary import provenance

    names = list(spec.names)
    table = read_sweep(out, [*names, *CRITERIA, "feasible", "valid", "n_parallel", "error"])
    feasible = table.filter(pc.field("feasible"))
    free = feasible.filter(pc.field("n_parallel") == 0)
    errors: dict[str, int] = {}
    for e in table.filter(~pc.field("feasible")).column("error").to_pylist():
        kind = str(e).split(":", 1)[0]
        errors[kind] = errors.get(kind, 0) + 1

    def best_of(t: pa.Table, column: str, sense: str) -> dict[str, Any] | None:
        t = t.filter(pc.is_valid(t.column(column)))
        if t.num_rows == 0:
            return None
        values = t.column(column).to_numpy()
        k = int(np.argmin(values) if sense == "min" else np.argmax(values))  # first (lowest design) of ties
        row = {c: t.column(c)[k].as_py() for c in t.column_names}
        return {
            "design": row["design"],
            "value": row[column],
            "sense": sense,
            "parameters": {n: row[n] for n in names},
            "peak_Fd_N": row["peak_Fd_N"],
            "min_dist_parallel_s": row["min_dist_parallel_s"],
            "min_lock_margin_N": row["min_lock_margin_N"],
        }

    prov = provenance("fast", spec.base)
    prov["versions"].update(_library_versions())
    return {
        "designs": spec.n_designs,
        "feasible": feasible.num_rows,
        "infeasible": table.num_rows - feasible.num_rows,
        "valid": int(pc.sum(table.column("valid")).as_py() or 0),
        "singularity_free": free.num_rows,
        "errors": errors,
        "grid": {
            "parameters": names,
            "axes": [
                {**a.to_dict(), **({"values": a.values().tolist()} if spec.random is None else {})} for a in spec.axes
            ],
            "random": spec.random,
            "seed": spec.seed if spec.random is not None else None,
        },
        "batch": batch,
        "partitions": math.ceil(spec.n_designs / batch),
        "motion": motion_description(law, spec.base),
        "best": {c: best_of(feasible, c, s) for c, s in CRITERIA.items()},
        "best_singularity_free": {c: best_of(free, c, s) for c, s in CRITERIA.items() if c != "min_dist_parallel_s"},
        "note": "peaks, rms and lock margin over the well-conditioned samples (cond < "
        f"{DEFAULT_TOLERANCES.well_conditioned_cond:g}); ties go to the lowest design index",
        "columns": COLUMNS,
        **prov,
    }


def _library_versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("dask", "distributed", "pyarrow", "scipy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:  # pragma: no cover
            out[name] = "missing"
    return out


def _write_results(
    out: Path, spec: SweepSpec, summary: dict[str, Any], figures: bool, axes: tuple[str, str] | None
) -> tuple[Path, ...]:
    from pus3sp.output.atomic import write_bytes_atomic, write_text_atomic

    files = [write_text_atomic(out / SUMMARY, _json(summary))]
    if figures:
        from pus3sp.output.sweep_figures import render_sweep_figures

        names = list(spec.names)
        table = read_sweep(out, [*names, "feasible", "peak_Fd_N", "n_parallel", "min_dist_parallel_s"])
        rendered = render_sweep_figures(table, names, axes, grid=spec.random is None)
        files += [write_bytes_atomic(out / name, data) for name, data in rendered.items()]
    return tuple(files)
