"""``pus3sp sweep``: every design of a grid (or random designs) on Dask, into a Parquet dataset."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pus3sp.commands.common import run_config

if TYPE_CHECKING:
    from pus3sp.motion.laws import MotionLaw
    from pus3sp.studies.cluster import Engine


def say(text: str) -> None:
    """A message to the user (standard error, so standard output stays the report)."""
    print(f"pus3sp: {text}", file=sys.stderr)


def motion_law(args: argparse.Namespace) -> MotionLaw | None:
    """The motion every design follows: None for each design's own case study.

    TODO(issue 11): when the platform-motion CSV reader exists, add ``--motion FILE`` to the sweep and
    optimize parsers (cli.py, ``_add_sweep`` / ``_add_optimize``) and return its law here; run_sweep and
    optimize_design already take it (``law=``) and refuse case-study parameters along it.
    """
    return None


@contextmanager
def design_progress(desc: str = "designs") -> Iterator[Callable[[int, int], None]]:
    """A tqdm bar over designs on standard error (silent when it is not a terminal); yields the
    callback ``progress(done, total)``."""
    from tqdm import tqdm

    bars: list[tqdm] = []

    def update(done: int, total: int) -> None:
        if not bars:
            bars.append(
                tqdm(
                    total=total,
                    initial=done,
                    unit="design",
                    desc=desc,
                    file=sys.stderr,
                    disable=not sys.stderr.isatty(),
                    dynamic_ncols=True,
                )
            )
        else:
            bars[0].update(done - bars[0].n)

    try:
        yield update
    finally:
        for bar in bars:
            bar.close()


@contextmanager
def engine_from_args(args: argparse.Namespace) -> Iterator[Engine]:
    """The Dask engine of --workers / --scheduler / --timeout, announced on standard error."""
    from pus3sp.studies.cluster import capped_workers, connect

    workers = None if args.scheduler else capped_workers(args.workers, "--workers", say)
    with connect(workers, args.scheduler, timeout_s=args.timeout) as engine:
        say(f"running on {engine.description}")
        if engine.dashboard:
            say(f"Dask dashboard: {engine.dashboard}")
        yield engine


def best_design_line(summary: dict[str, Any]) -> str:
    """The printed best design of a sweep's ``summary.json``: the singularity-free design of lowest peak
    |Fd|, or that no design is free of parallel singularities (the lowest peak of a design that crosses one
    is made next to a pole and sizes nothing; ``best`` in summary.json keeps it)."""
    free = summary["best_singularity_free"]["peak_Fd_N"]
    if free is None:
        crossing = summary["best"]["peak_Fd_N"]
        return "no design is free of parallel singularities along the motion" + (
            "" if crossing is None else f" (the lowest peak |Fd| of one that crosses them: design {crossing['design']})"
        )
    params = ", ".join(f"{k} = {v:.6g}" for k, v in free["parameters"].items())
    return (
        f"best singularity-free design: {free['design']} ({params}), peak |Fd| {free['value']:.4f} N "
        f"over the well-conditioned samples"
    )


def run_sweep_command(args: argparse.Namespace) -> int:
    from pus3sp import interrupts
    from pus3sp.output.sweep_dataset import check_folder, run_sweep
    from pus3sp.studies.sweep import SweepSpec, parse_axis

    config = run_config(args.config)
    law = motion_law(args)
    axes = tuple(parse_axis(text, "--grid", need_count=args.random is None) for text in args.grid)
    spec = SweepSpec(config, axes, random=args.random, seed=args.seed, batch=args.batch)
    figure_axes = tuple(args.axes) if args.axes else None
    out = Path(args.out)
    check_folder(out)  # before starting workers
    t0 = time.perf_counter()
    with engine_from_args(args) as engine, design_progress() as progress:
        outcome = run_sweep(
            spec, out, law=law, engine=engine, resume=args.resume, progress=progress, figure_axes=figure_axes
        )
        interrupts.completed(out)  # summary and figures written: a signal from here on ends nothing early
    elapsed = time.perf_counter() - t0
    s = outcome.summary
    print(f"pus3sp sweep: {outcome.n_designs} designs of {', '.join(spec.names)} in {elapsed:.1f} s")
    if outcome.reused:
        print(f"  {outcome.reused} from the partitions of an earlier run, {outcome.computed} computed now")
    if outcome.computed:
        print(f"  {outcome.computed / elapsed:.2f} designs/s (start-up of the workers included)")
    print(
        f"  feasible {s['feasible']}, infeasible {s['infeasible']}, "
        f"free of parallel singularities {s['singularity_free']}"
    )
    print(f"  {best_design_line(s)}")
    print(f"  {out / 'sweep.parquet'}  (one row per design)")
    for f in outcome.files:
        print(f"  {f}")
    return 0
