"""Benchmark: one closed-loop inverse-dynamics sample against one ``pin.rnea`` call, in the same run.

    python scripts/benchmark.py                 # full: case study, 1e5 and 1e6 samples, --jobs scaling
    python scripts/benchmark.py --quick         # case study and 1e5 samples only

"Per sample" is the whole pipeline of the batched engine over the case-study trajectory (4001 samples):
motion law -> closed-loop state (platform and leg kinematics) -> forces (platform Newton-Euler, sliders)
-> diagnostics (conditioning, residuals, singular samples and instants), divided by the number of
samples; medians over repetitions. "Generic" is the closed-chain library's path on the same case study
(:func:`pus3sp.dynamics.reference.generic_inverse_dynamics`: the middle leg's joints as the independent
joints, the state completion by the generic warm-started Newton continuation, one RNEA pass, the batched
force solve and the generic singular classification), per sample, median over repetitions. The last line
is exactly ``per_sample_us=<x> rnea_us=<y> ratio=<x/y> generic_us=<z> generic_ratio=<z/y>``.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import sys
import tempfile
import time
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from pus3sp.dynamics import batched, reference
from pus3sp.dynamics.kinematics import tree_states
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.output.tables import stream_case_study_table
from pus3sp.params import RunConfig
from pus3sp.studies.long_run import iter_case_study


def _median_time(fn, repeat: int, number: int = 1) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def _config_with_samples(n: int) -> RunConfig:
    cfg = RunConfig()
    return replace(cfg, case_study=replace(cfg.case_study, dt=cfg.case_study.t_end / (n - 1)))


def _throughput(n: int, jobs: int) -> float:
    """Samples per second for a run of n samples, no output."""
    cfg = _config_with_samples(n)
    t0 = time.perf_counter()
    count = sum(len(chunk.motion) for chunk in iter_case_study(cfg, jobs=jobs))
    assert count == n
    return n / (time.perf_counter() - t0)


def _peak_memory(n: int) -> float:
    """Peak memory traced by Python's allocator during a serial run of n samples [MB] (a separate run:
    tracing slows numpy's allocations down, so it is not timed)."""
    tracemalloc.start()
    for _ in iter_case_study(_config_with_samples(n), jobs=1):
        pass
    peak = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    return peak


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="skip the 1e6-sample runs")
    parser.add_argument("--repeat", type=int, default=7, help="repetitions for the medians (default 7)")
    parser.add_argument(
        "--jobs", type=int, nargs="*", default=None, help="worker counts for the scaling table (default: 1 .. cores)"
    )
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    jobs_list = args.jobs or list(range(1, cores + 1))

    cfg = RunConfig()
    cs = cfg.case_study
    mech = build_mechanism(cfg.mechanism)

    law = CaseStudyLaw(cs, mech.params)
    motion = law.sample()
    n = len(motion)

    def pipeline():
        return batched.inverse_dynamics(mech, law)

    pipeline()
    per_sample_us = _median_time(pipeline, args.repeat) / n * 1e6

    model = mech.chain.model
    data = model.createData()
    q, v, a = tree_states(mech, motion.at(np.arange(300, 301)))
    q, v, a = q[0], v[0], a[0]
    rnea_us = _median_time(lambda: pin.rnea(model, data, q, v, a), args.repeat, number=20000) * 1e6

    t0 = time.perf_counter()
    reference.inverse_dynamics(mech, law)
    reference_us = (time.perf_counter() - t0) / n * 1e6

    def generic():
        return reference.generic_inverse_dynamics(mech, law)

    generic()
    generic_us = _median_time(generic, max(3, args.repeat // 2)) / n * 1e6

    print(
        f"pus3sp benchmark  {time.strftime('%Y-%m-%d')}  Python {platform.python_version()}  pin {pin.__version__}"
        f"  numpy {np.__version__}  {platform.machine()}  {cores} cores"
    )
    print(f"{'quantity':<58} {'value':>14}")
    print(f"{'pin.rnea, one call (median) [us]':<58} {rnea_us:14.3f}")
    print(f"{'batched engine, per case-study sample (median) [us]':<58} {per_sample_us:14.3f}")
    print(f"{'  ratio to one RNEA call':<58} {per_sample_us / rnea_us:14.2f}")
    print(f"{'reference path (Pinocchio per sample), per sample [us]':<58} {reference_us:14.1f}")
    print(f"{'  ratio to one RNEA call':<58} {reference_us / rnea_us:14.1f}")
    print(f"{'generic closed-chain path, per sample [us]':<58} {generic_us:14.1f}")
    print(f"{'  ratio to one RNEA call':<58} {generic_us / rnea_us:14.1f}")

    sizes = [100_001] if args.quick else [100_001, 1_000_001]  # dt = t_end / (n - 1) divides t_switch
    for size in sizes:
        for jobs in jobs_list:
            label = f"throughput, {size:.0e} samples, --jobs {jobs} [samples/s]"
            print(f"{label:<58} {_throughput(size, jobs):14.0f}")
        print(f"{f'  peak traced memory, {size:.0e} samples, serial [MB]':<58} {_peak_memory(size):14.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        size = sizes[0]
        t0 = time.perf_counter()
        stream_case_study_table(iter_case_study(_config_with_samples(size), jobs=1), Path(tmp) / "case_study.csv")
        rate = size / (time.perf_counter() - t0)
        print(f"{f'streamed to CSV, {size:.0e} samples, --jobs 1 [samples/s]':<58} {rate:14.0f}")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"{'peak RSS, this process / largest worker [MB]':<58} {rss:8.0f} / {child:.0f}")
    print(
        f"per_sample_us={per_sample_us:.3f} rnea_us={rnea_us:.3f} ratio={per_sample_us / rnea_us:.3f} "
        f"generic_us={generic_us:.3f} generic_ratio={generic_us / rnea_us:.3f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
