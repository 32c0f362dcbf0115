"""Per-task costs and overheads of the local Dask engine, the figures a sweep's or a long run's scaling follows.

    python scripts/benchmark_jobs.py              # 5 repetitions of each figure
    python scripts/benchmark_jobs.py --repeat 3

Every figure is the median of --repeat repetitions with the spread (min - max); what each includes:

* start-up: ``connect(2)`` until a first (empty) task's result is back in this process: the scheduler,
  two worker processes started, their imports, one round trip;
* compute per chunk: ``chunk_task`` of a case-study chunk (20 000 samples, the default) in this process,
  warm (numba compiled, model built): the part workers take over;
* round trip per chunk: the same task on a warm worker, one task in flight, submit to result here;
  the overhead per chunk is the round trip minus the compute (scheduling, serialisation at both ends,
  the transfer over 127.0.0.1);
* CPU time of this process per chunk: its CPU time during that round trip (the LocalCluster's scheduler
  and the client run in this process, and it receives the result): the part that stays serial here
  whatever the number of workers;
* receive per chunk: unpickling one chunk's result here (part of the figure above), and the chunk's size;
* per design / per empty task of a sweep: ``partition_task`` of one case-study design in this process, and
  an empty task's round trip on the warm cluster with this process's CPU time during it (the overhead of
  any task, whatever it computes).
"""

from __future__ import annotations

import argparse
import os
import pickle
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import replace

from pus3sp.params import RunConfig
from pus3sp.studies.cluster import connect, core_count
from pus3sp.studies.long_run import DEFAULT_CHUNK, ChunkSpec, chunk_task, n_samples
from pus3sp.tolerances import DEFAULT_TOLERANCES


def _noop(x: int) -> int:
    return x


def _timed(fn: Callable[[], object]) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def _line(label: str, values: list[float], unit: str, scale: float = 1.0) -> None:
    v = [x * scale for x in values]
    print(f"{label:<58} {statistics.median(v):10.4g} {unit:<6} ({min(v):.4g} - {max(v):.4g})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    r = args.repeat
    cfg = RunConfig()
    long_cfg = replace(cfg, case_study=replace(cfg.case_study, dt=4.0 / 1_000_000))
    spec = ChunkSpec(100_000, 100_000 + DEFAULT_CHUNK, n_samples(long_cfg), 64)
    print(
        f"python scripts/benchmark_jobs.py ({time.strftime('%Y-%m-%d')}, Python {platform.python_version()}, "
        f"{core_count()} cores, load average {os.getloadavg()[0]:.1f}; medians of {r}, min - max)"
    )
    chunk_task(long_cfg, spec)  # warm: numba, the model
    compute = [_timed(lambda: chunk_task(long_cfg, spec)) for _ in range(r)]
    _line(f"compute per chunk of {DEFAULT_CHUNK} samples, this process", compute, "ms", 1e3)
    _line("  per sample", compute, "us", 1e6 / DEFAULT_CHUNK)
    blob = pickle.dumps(chunk_task(long_cfg, spec), protocol=pickle.HIGHEST_PROTOCOL)
    receive = [_timed(lambda: pickle.loads(blob)) for _ in range(r)]
    _line("receive per chunk (unpickle here)", receive, "ms", 1e3)
    print(f"{'  chunk result size':<58} {len(blob) / 1e6:10.4g} MB")

    import numpy as np

    from pus3sp.studies.sweep import SweepSpec, parse_axis, partition_task

    sweep = SweepSpec(cfg, (parse_axis("a=0.2:0.2:1"),))
    args_one = (cfg, sweep.names, np.arange(0, 1), sweep.values(0, 1), None, DEFAULT_TOLERANCES)
    partition_task(*args_one)
    design = [_timed(lambda: partition_task(*args_one)) for _ in range(r)]
    _line("compute per sweep design (4001 samples), this process", design, "ms", 1e3)

    startup, trip, empty, here, empty_here = [], [], [], [], []
    for k in range(r):
        t = time.perf_counter()
        eng = connect(2)
        assert eng.client is not None
        eng.client.submit(_noop, k, pure=False).result()
        startup.append(time.perf_counter() - t)
        for _ in range(eng.slots):  # warm both workers: imports, numba, the model
            eng.client.gather([eng.client.submit(chunk_task, long_cfg, spec, pure=False) for _ in range(eng.slots)])
        c = time.process_time()
        trip.append(_timed(lambda eng=eng: eng.client.submit(chunk_task, long_cfg, spec, pure=False).result()))
        here.append(time.process_time() - c)
        c = time.process_time()
        empty.append(_timed(lambda eng=eng, k=k: eng.client.submit(_noop, k, pure=False).result()))
        empty_here.append(time.process_time() - c)
        eng.close()
    _line("start-up of 2 local workers, to a first result", startup, "s")
    _line("round trip per chunk on a warm worker", trip, "ms", 1e3)
    over = [a - b for a, b in zip(sorted(trip), sorted(compute))]
    _line("  overhead per chunk (round trip - compute)", over, "ms", 1e3)
    _line("  CPU time of this process per chunk", here, "ms", 1e3)
    _line("round trip of an empty task on a warm worker", empty, "ms", 1e3)
    _line("  CPU time of this process per empty task", empty_here, "ms", 1e3)


if __name__ == "__main__":
    main()
