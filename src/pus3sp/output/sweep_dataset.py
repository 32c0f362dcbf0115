"""The output folder of a parameter sweep: a Parquet dataset written partition by partition, its spec,
summary and figures; :func:`run_sweep` computes a :class:`~pus3sp.studies.sweep.SweepSpec` into it.

:func:`run_sweep` runs the spec on an :class:`~pus3sp.studies.cluster.Engine`, many designs per task
(:func:`pus3sp.studies.sweep.partition_task`), and writes the output folder:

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
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pus3sp.errors import InputError, OutputError, Pus3spError
from pus3sp.motion.laws import CaseStudyLaw, MotionLaw
from pus3sp.output.atomic import output_error, write_atomic, write_bytes_atomic, write_text_atomic
from pus3sp.output.summary import provenance, summary_json
from pus3sp.params import RunConfig
from pus3sp.studies.cluster import Engine
from pus3sp.studies.sweep import DesignResult, SweepSpec, partition_task, resolve_parameter
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances

if TYPE_CHECKING:
    import pyarrow as pa

DATASET, SPEC, SUMMARY = "sweep.parquet", "sweep_spec.json", "summary.json"
LOCK = ".pus3sp-sweep.lock"
FORMAT = 1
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


def partition_names(n_designs: int, batch: int) -> list[str]:
    """The file names of a sweep's partitions in ``sweep.parquet/``, in design order (the only files a sweep
    writes there, besides the hidden temporaries of a partition being written)."""
    n_parts = math.ceil(n_designs / batch)
    return [_partition_name(i, n_parts) for i in range(n_parts)]


def _is_temporary(name: str, partitions: set[str]) -> bool:
    """A partition's hidden temporary (write_atomic's ``.NAME.XXXX.tmp``, never read as a partition)."""
    stem = name[1:].split(".parquet.", 1)[0] + ".parquet"
    return name.startswith(".") and name.endswith(".tmp") and stem in partitions


def check_partitions(folder: Path, partitions: Sequence[str]) -> None:
    """Raise where the dataset folder holds anything the sweep does not write (only its partitions and their
    temporaries belong there: any other file would be read into the dataset by a Parquet reader).

    Raises:
        InputError: naming the first foreign entry and the names that belong there.
    """
    allowed = set(partitions)
    try:
        names = sorted(p.name for p in folder.iterdir())
    except OSError as exc:
        raise output_error(folder, exc, "dataset folder cannot be read:") from None
    foreign = [n for n in names if n not in allowed and not _is_temporary(n, allowed)]
    if foreign:
        more = f" (and {len(foreign) - 1} more)" if len(foreign) > 1 else ""
        raise InputError(
            f"{str(folder / foreign[0])!r}{more} is not a partition of this sweep (it writes "
            f"{partitions[0]}{f' to {partitions[-1]}' if len(partitions) > 1 else ''} only): "
            "move it out of the dataset folder, or choose another folder"
        )


def _spec_partitions(out: Path) -> list[str]:
    """The partition names of the sweep in ``out``, from its ``sweep_spec.json``."""
    path = out / SPEC
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
        return partition_names(int(record["n_designs"]), int(record["batch"]))
    except FileNotFoundError:
        raise InputError(f"{str(out)!r} holds no sweep ({SPEC} is missing)") from None
    except (OSError, ValueError, KeyError, TypeError, ZeroDivisionError) as exc:
        raise InputError(f"{str(path)!r} cannot be read ({exc})") from None


def read_sweep(out: str | Path, columns: Sequence[str] | None = None) -> pa.Table:
    """The rows of a sweep's dataset (every finished partition the sweep's spec names), sorted by design index.

    Raises:
        InputError: no spec, no partition, a file in ``sweep.parquet/`` that the sweep did not write (named),
            or a design in more than one row.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    partitions = _spec_partitions(out)
    folder = out / DATASET
    if not folder.is_dir():
        raise InputError(f"{str(folder)!r} holds no partitions")
    check_partitions(folder, partitions)
    files = [folder / n for n in partitions if (folder / n).exists()]
    if not files:
        raise InputError(f"{str(folder)!r} holds no partitions")
    cols = None if columns is None else list(dict.fromkeys(["design", *columns]))
    table = pa.concat_tables([pq.read_table(f, columns=cols) for f in files]).sort_by("design")
    ids = table.column("design").to_numpy()
    twice = ids[1:][ids[1:] == ids[:-1]]
    if twice.size:
        raise InputError(f"{str(folder)!r} holds design {int(twice[0])} in more than one row: choose another folder")
    return table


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
    from pus3sp._version import __version__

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

    return summary_json(data)


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold the folder's lock: one sweep writes into a folder at a time (released even if killed)."""
    import fcntl

    try:
        fh = open(out / LOCK, "a")
    except OSError as exc:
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
    """Indices of the partitions already written whole: each holds exactly its own designs, once each (any
    other partition is computed again and replaced)."""
    import pyarrow.parquet as pq

    done = set()
    for index in range(n_parts):
        path = folder / _partition_name(index, n_parts)
        if not path.exists():
            continue
        try:
            ids = pq.read_table(path, columns=["design"]).column("design").to_numpy()
        except Exception:  # unreadable: computed again and replaced
            continue
        if np.array_equal(ids, np.arange(index * batch, min(n_designs, (index + 1) * batch))):
            done.add(index)
    return done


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
        raise output_error(out, exc, "output folder cannot be written:") from None
    with _locked(out):
        _prepare_folder(out, record, resume)
        folder = out / DATASET
        _remove_temporaries(folder)
        check_partitions(folder, partition_names(n, batch))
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

    names = list(spec.names)
    table = read_sweep(out, [*names, *CRITERIA, "feasible", "valid", "n_parallel", "error"])
    ids = table.column("design").to_numpy()
    if not np.array_equal(ids, np.arange(spec.n_designs)):  # read_sweep refused repeats: one is missing
        missing = np.setdiff1d(np.arange(spec.n_designs), ids)
        raise Pus3spError(f"{str(out / DATASET)!r} lacks design {int(missing[0])}: run again with --resume")
    feasible = table.filter(pc.field("feasible"))
    free = feasible.filter(pc.field("n_parallel") == 0)
    valid = table.filter(pc.field("valid"))

    def count(t: pa.Table) -> int:  # designs, not rows
        return int(np.unique(t.column("design").to_numpy()).size)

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
        "feasible": count(feasible),
        "infeasible": count(table) - count(feasible),
        "valid": count(valid),
        "singularity_free": count(free),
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

    files = [write_text_atomic(out / SUMMARY, _json(summary))]
    if figures:
        from pus3sp.output.sweep_figures import render_sweep_figures

        names = list(spec.names)
        table = read_sweep(out, [*names, "feasible", "peak_Fd_N", "n_parallel", "min_dist_parallel_s"])
        rendered = render_sweep_figures(table, names, axes, grid=spec.random is None)
        files += [write_bytes_atomic(out / name, data) for name, data in rendered.items()]
    return tuple(files)
