"""``pus3sp optimize``: a design search by differential evolution, its candidates on Dask."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import Any

from pus3sp.commands.common import run_config
from pus3sp.commands.sweep import design_progress, engine_from_args, motion_law

BEST, HISTORY, SUMMARY = "best.toml", "history.parquet", "summary.json"


def run_optimize_command(args: argparse.Namespace) -> int:
    from pus3sp.output.atomic import OutputFolder
    from pus3sp.output.sweep_figures import CONVERGENCE
    from pus3sp.studies.design import optimize_design, parse_bound

    config = run_config(args.config)
    law = motion_law(args)
    bounds = [parse_bound(text) for text in args.bounds]
    folder = OutputFolder(args.out, (BEST, HISTORY, SUMMARY, CONVERGENCE))
    t0 = time.perf_counter()
    with folder as stage:  # refuses a folder of other files before any computation
        with engine_from_args(args) as engine, design_progress("candidates") as progress:
            result = optimize_design(
                bounds,
                base=config,
                objective=args.objective,
                law=law,
                engine=engine,
                seed=args.seed,
                popsize=args.popsize,
                maxiter=args.maxiter,
                tol=args.tol,
                progress=progress,
            )
        names = write_search(stage, result, args, config)
    elapsed = time.perf_counter() - t0
    print(
        f"pus3sp optimize: {result.evaluations} designs over {result.generations} generations in {elapsed:.1f} s "
        f"({'converged' if result.converged else 'not converged'}: {result.message})"
    )
    if result.best is None:
        print(
            "  no candidate met every constraint (reachable, no parallel singularity, lock margin >= 0): "
            f"no {BEST} written; see {HISTORY}"
        )
    else:
        params = ", ".join(f"{k} = {v:.6g}" for k, v in result.best.items())
        print(f"  best {result.objective} = {result.best_value:.4f} N at {params}")
        assert result.constraints is not None
        print(f"  lock margin {result.constraints['lock_margin_N']:.4f} N, no parallel singularity along the motion")
    for name in names:
        print(f"  {Path(args.out) / name}")
    return 0


def write_search(stage: Path, result: Any, args: argparse.Namespace, config: Any) -> list[str]:
    """Write best.toml (if any), history.parquet, convergence.png and summary.json into ``stage``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from pus3sp.output.summary import provenance, summary_json
    from pus3sp.output.sweep_figures import CONVERGENCE, render_convergence
    from pus3sp.studies.design import config_toml

    names = []
    if result.best_config is not None:
        comment = (
            f"pus3sp optimize: the best design found, {result.objective} = {result.best_value!r} N\n"
            f"searched: {', '.join(args.bounds)}\nuse it with: pus3sp case-study --config {BEST}"
        )
        (stage / BEST).write_text(config_toml(result.best_config, comment), encoding="utf-8")
        names.append(BEST)
    pq.write_table(pa.table(result.history), stage / HISTORY)
    (stage / CONVERGENCE).write_bytes(render_convergence(result.history, result.objective))
    row = dataclasses.asdict(result.best_row) if result.best_row is not None else None
    summary = {
        "method": "differential evolution (scipy.optimize.differential_evolution, best1bin, latinhypercube init, "
        "deferred updating, no polish); constraints by feasibility rules",
        "objective": result.objective,
        "bounds": [str(b) for b in args.bounds],
        "constraints": ["reachable >= 0", "no_parallel = -n_parallel >= 0", "lock_margin_N = F_pre - max Fw >= 0"],
        "seed": args.seed,
        "popsize": args.popsize,
        "maxiter": args.maxiter,
        "tol": args.tol,
        "generations": result.generations,
        "evaluations": result.evaluations,
        "converged": result.converged,
        "message": result.message,
        "feasible_found": result.best is not None,
        "best": None
        if result.best is None
        else {"parameters": result.best, "value": result.best_value, "constraints": result.constraints, "row": row},
        **provenance("fast", config),
    }
    (stage / SUMMARY).write_text(summary_json(summary), encoding="utf-8")
    return [*names, HISTORY, CONVERGENCE, SUMMARY]
