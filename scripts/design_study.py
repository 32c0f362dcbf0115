"""The design question of the paper's motion, answered with the package's own engines (docs/design.md).

    python scripts/design_study.py            # prints the numbers docs/design.md quotes (about a minute)

1. Lengths alone: the case study on a grid of a, b, l0, l1 (batched engine): where are the
   configuration-1 parallel instants of every reachable design?
2. The attachment twist beta: the prototype, beta = 10 deg (l1 = 0.28 and 0.32 m) and beta = 60 deg
   (l1 = 0.5 m): parallel instants, median and largest condition number, peak driving force over all
   samples and over the well-conditioned ones.
"""

from __future__ import annotations

import itertools
import math
import sys

import numpy as np

import pus3sp
from pus3sp.errors import ParameterError, UnreachablePoseError

CASE = pus3sp.CaseStudy(dt=0.002)
GRID = {
    "a": np.linspace(0.12, 0.30, 4),
    "b": np.linspace(0.15, 0.40, 4),
    "l0": np.linspace(0.40, 0.70, 3),
    "l1": np.linspace(0.20, 0.60, 4),
}
DESIGNS = {
    "prototype (beta = 0)": {},
    "beta = 10 deg": {"beta": math.radians(10)},
    "beta = 10 deg, l1 = 0.32 m": {"beta": math.radians(10), "l1": 0.32},
    "beta = 60 deg, l1 = 0.5 m": {"beta": math.radians(60), "l1": 0.5},
}


def forces(**kw: float) -> tuple[pus3sp.ForceTrajectory | None, str]:
    try:
        p = pus3sp.MechanismParams(**kw)
        return pus3sp.inverse_dynamics(pus3sp.build_mechanism(p), pus3sp.CaseStudyLaw(CASE, p), engine="fast"), ""
    except (ParameterError, UnreachablePoseError) as exc:
        return None, str(exc)


def main() -> int:
    instants, reachable = [], 0
    for values in itertools.product(*GRID.values()):
        f, _ = forces(**dict(zip(GRID, values)))
        if f is None:
            continue
        reachable += 1
        instants.append([s.t_s for s in f.singularities if s.kind == "parallel" and s.config == 1])
    first = [c[0] for c in instants if c]
    second = [c[1] for c in instants if len(c) > 1]
    print(
        f"lengths alone: {reachable} reachable designs of {math.prod(len(v) for v in GRID.values())}; "
        f"each has {sorted({len(c) for c in instants})} configuration-1 parallel instants, "
        f"at {min(first):.4f}-{max(first):.4f} s and {min(second):.4f}-{max(second):.4f} s"
    )
    for name, kw in DESIGNS.items():
        f, err = forces(**kw)
        if f is None:
            print(f"{name}: not feasible: {err}")
            continue
        par = [f"{s.t_s:.4f} s (config {s.config})" for s in f.singularities if s.kind == "parallel"]
        calm = f.well_conditioned()
        print(
            f"{name}: parallel instants {par or 'none'}; "
            f"removable {sum(s.kind == 'removable' for s in f.singularities)}; "
            f"median cond {np.median(f.cond):.1f}, max cond {np.max(f.cond):.3g}; peak |Fd| "
            f"{np.nanmax(np.abs(f.Fd)):.1f} N over all samples, {np.nanmax(np.abs(f.Fd[calm])):.2f} N well-conditioned"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
