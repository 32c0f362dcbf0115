"""Scaling of the Dask engine on this machine: designs per second of a sweep, the overhead of a task, long runs.

    python scripts/benchmark_sweep.py                 # 24 designs, 1e6-sample long runs, 5 repetitions
    python scripts/benchmark_sweep.py --quick         # without the long runs

Every figure is the median of --repeat repetitions, with the spread (min - max). The workers are started
(and warmed up: each imports pus3sp and builds a model) before the clock runs; their start-up time is
reported on its own line. Designs are the case study (4001 samples each) on the batched engine, written
into a Parquet dataset by ``run_sweep`` exactly as ``pus3sp sweep`` does.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from pus3sp.output.sweep_dataset import run_sweep
from pus3sp.params import RunConfig
from pus3sp.studies.cluster import Engine, connect, core_count
from pus3sp.studies.long_run import iter_case_study
from pus3sp.studies.sweep import SweepSpec, parse_axis


def _stats(values: list[float]) -> str:
    return f"{statistics.median(values):10.3f}   ({min(values):.3f} - {max(values):.3f})"


def _repeat(fn: Callable[[], float], repeat: int) -> list[float]:
    return [fn() for _ in range(repeat)]


def _noop(x: int) -> int:
    return x


def _warm_up(engine: Engine) -> None:
    spec = SweepSpec(RunConfig(), (parse_axis("a=0.2:0.2:1"),))
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(engine.slots):
            run_sweep(replace(spec, batch=1), Path(tmp) / str(k), engine=engine, figures=False)


def _sweep_rate(spec: SweepSpec, engine: Engine, out: Path, cpu: list[float] | None = None) -> float:
    """Designs per second (wall clock); ``cpu`` collects this process's CPU time per design [ms]."""
    t, c = time.perf_counter(), time.process_time()
    run_sweep(spec, out, engine=engine, figures=False)
    if cpu is not None:
        cpu.append((time.process_time() - c) / spec.n_designs * 1e3)
    return spec.n_designs / (time.perf_counter() - t)


def _task_overhead_ms(engine: Engine, tasks: int) -> float:
    t = time.perf_counter()
    for _ in engine.imap_unordered(_noop, ((k,) for k in range(tasks)), in_flight=4 * engine.slots):
        pass
    return (time.perf_counter() - t) / tasks * 1e3


def _long_run_rate(config: RunConfig, n: int, engine: Engine) -> float:
    t = time.perf_counter()
    for _ in iter_case_study(config, engine=engine):
        pass
    return n / (time.perf_counter() - t) / 1e3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--designs", type=int, default=24, help="designs per sweep (default: %(default)s)")
    parser.add_argument("--repeat", type=int, default=5, help="repetitions for the medians (default: %(default)s)")
    parser.add_argument("--tasks", type=int, default=400, help="empty tasks for the overhead (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="skip the long runs at 1e6 samples")
    args = parser.parse_args()
    import dask
    import numpy as np

    print(
        f"pus3sp sweep benchmark  {time.strftime('%Y-%m-%d')}  Python {platform.python_version()}  numpy "
        f"{np.__version__}  dask {dask.__version__}  {platform.machine()}  {core_count()} cores; "
        f"medians of {args.repeat} (min - max)"
    )
    spec = SweepSpec(RunConfig(), (parse_axis(f"a=0.16:0.24:{args.designs}"),))
    n_long = 1_000_001
    long_cfg = replace(RunConfig(), case_study=replace(RunConfig().case_study, dt=4.0 / (n_long - 1)))
    per_design: dict[int, float] = {}
    cpu_ms = [float("nan")]
    for workers in (1, 2):
        t0 = time.perf_counter()
        engine = connect(workers)
        _warm_up(engine)
        print(f"{f'start-up and warm-up of {workers} worker(s) [s]':<52} {time.perf_counter() - t0:10.3f}")
        with engine, tempfile.TemporaryDirectory() as tmp:
            folders = (Path(tmp) / str(k) for k in range(10**6))
            cpu: list[float] = []
            rates = _repeat(lambda e=engine, f=folders, c=cpu: _sweep_rate(spec, e, next(f), c), args.repeat)
            per_design[workers] = statistics.median(rates)
            label = f"sweep, {args.designs} designs, batch {spec.batch_size(4001)}, {workers} worker(s) [designs/s]"
            print(f"{label:<52} {_stats(rates)}")
            if workers == 1:  # everything runs in this process: its CPU time is the cost of a design
                cpu_ms[0] = statistics.median(cpu)
                print(f"{'  CPU time per design, this process [ms]':<52} {_stats(cpu)}")
            one = replace(spec, batch=1)
            rates = _repeat(lambda s=one, e=engine, f=folders: _sweep_rate(s, e, next(f)), args.repeat)
            print(f"{'  the same, batch 1 (a task per design) [designs/s]':<52} {_stats(rates)}")
            label = f"overhead of an empty task, {workers} worker(s) [ms]"
            print(f"{label:<52} {_stats(_repeat(lambda e=engine: _task_overhead_ms(e, args.tasks), args.repeat))}")
            if not args.quick:
                label = f"long run, 1e6 samples, {workers} worker(s) [1e3 samples/s]"
                rates = _repeat(lambda e=engine: _long_run_rate(long_cfg, n_long, e), args.repeat)
                print(f"{label:<52} {_stats(rates)}")
    speedup = per_design[2] / per_design[1]
    print(f"{'sweep speed-up, 2 workers over 1':<52} {speedup:10.2f}")
    study = 20**5
    core_hours = study * cpu_ms[0] / 1e3 / 3600
    print(
        f"a study of 20^5 = {study} designs: {core_hours:.0f} core-hours of CPU ({cpu_ms[0]:.0f} ms a design); "
        f"at this run's wall-clock rates {study / per_design[1] / 3600:.0f} h with 1 worker, "
        f"{study / per_design[2] / 3600:.0f} h with 2; {core_hours / 64:.1f} h on 64 free cores"
    )
    print(f"load average at the end (1, 5, 15 min): {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
