"""A parameter sweep a researcher starts from: how the platform radius a moves the singularities and the peaks.

    python scripts/parameter_sweep.py                       # a = 0.16 .. 0.24 m, 9 points, 2 processes
    python scripts/parameter_sweep.py --key K --values 300 600 1200 --jobs 1

Each point is the paper's case study with one mechanism parameter changed, computed by the batched
engine (massless rods). Results do not depend on --jobs. Prints a table; --csv FILE also writes it.
"""

from __future__ import annotations

import argparse
import csv
import sys
from dataclasses import replace

import numpy as np

from pus3sp.errors import ParameterError
from pus3sp.output.atomic import write_atomic
from pus3sp.params import MechanismParams, RunConfig
from pus3sp.studies.sweep import SweepError, sweep


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--key", default="a", help="a MechanismParams field (default: a)")
    parser.add_argument("--values", type=float, nargs="+", default=list(np.linspace(0.16, 0.24, 9)))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--csv", metavar="FILE", help="also write the table as CSV")
    args = parser.parse_args()
    base = RunConfig()
    if args.key not in MechanismParams.__dataclass_fields__:
        print(f"unknown key {args.key!r}; valid: {sorted(MechanismParams.__dataclass_fields__)}", file=sys.stderr)
        return 2
    try:
        configs = [replace(base, mechanism=replace(base.mechanism, **{args.key: float(v)})) for v in args.values]
        points = sweep(configs, jobs=args.jobs)
    except (ParameterError, SweepError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    header = [args.key, "peak_Fd_N", "peak_F4_N", "peak_F_ext_N", "parallel_singularities_s", "max_cond"]
    rows = [
        [
            v,
            f"{pt.peak_Fd_N:.3f}",
            f"{pt.peak_F4_N:.3f}",
            f"{pt.peak_F_ext_N:.3f}",
            " ".join(f"{t:.6f}" for t in pt.parallel_s),
            f"{pt.max_cond:.1f}",
        ]
        for v, pt in zip(args.values, points)
    ]
    print("  ".join(f"{h:>14}" for h in header[:4]) + "  parallel singularities [s]")
    for r in rows:
        print("  ".join(f"{float(x):14.4f}" for x in r[:4]) + "  " + r[4])
    print("(peaks over regular samples: the flagged bands around parallel singularities are excluded)")
    if args.csv:

        def writer(tmp):
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(header)
                w.writerows(rows)

        write_atomic(args.csv, writer)
        print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
