"""``pus3sp closed-chain --stream``: the same run in bounded memory (docs/closedchain.md).

The engine runs window by window (:func:`~pus3sp.closedchain.chunks.inverse_dynamics_in_chunks`, the window
chosen from the available memory); each chunk's rows are appended to the table (CSV, or a Parquet row group)
as it comes; summary.json is built from every chunk's summary (:func:`merge_summaries`: the same keys as a
run in one piece, and ``stream``), the sizing in one pass
(:class:`~pus3sp.closedchain.sizing.SizingAccumulator`), the printed ranges from running minima and maxima
and the figures from a decimated copy (:class:`~pus3sp.output.chain_figures.DecimatedSeries`). The output
folder is staged and moved into place whole, as in one piece.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from pus3sp.commands.closed_chain import (
    COLUMNS,
    SUMMARY,
    TABLES,
    build_summary,
    check_cells,
    column_dictionary,
    complete_summary,
    run_closed_chain,
    setup_run,
    table_columns,
    unbalanced_everywhere,
)


def run_command(args: argparse.Namespace) -> int:
    """Run ``pus3sp closed-chain``: with ``--stream`` in windows (:func:`run_closed_chain_streamed`), else in
    one piece (:func:`~pus3sp.commands.closed_chain.run_closed_chain`)."""
    return run_closed_chain_streamed(args) if getattr(args, "stream", False) else run_closed_chain(args)


def run_closed_chain_streamed(args: argparse.Namespace) -> int:
    """Run ``pus3sp closed-chain --stream`` (errors are raised; the CLI maps them to exit codes)."""
    from pus3sp.closedchain.chunks import chunk_size, inverse_dynamics_in_chunks
    from pus3sp.closedchain.loads import read_loads
    from pus3sp.closedchain.passive import passive_elements, passive_known_forces
    from pus3sp.closedchain.singular import SingularKind
    from pus3sp.closedchain.sizing import SizingAccumulator
    from pus3sp.output.atomic import OutputFolder, write_files
    from pus3sp.output.chain_figures import CHAIN_FIGURES, FIGURE_BUCKETS, DecimatedSeries, chain_figures
    from pus3sp.output.chain_report import RunningRanges, print_chain_report
    from pus3sp.output.tables import TableWriter

    setup = setup_run(args)
    chain, actuated, motion = setup.chain, setup.actuated, setup.motion
    fmt = getattr(args, "format", "csv")
    names = (TABLES[fmt], COLUMNS, SUMMARY, *CHAIN_FIGURES)
    window = chunk_size(chain, len(actuated))
    started = time.perf_counter()
    with OutputFolder(args.out, (*TABLES.values(), COLUMNS, SUMMARY, *CHAIN_FIGURES)) as stage:
        passive = None if getattr(args, "no_passive", False) else passive_elements(chain)
        known = passive_known_forces(chain, passive)
        link_loads = () if getattr(args, "loads", None) is None else read_loads(args.loads)
        chunks = inverse_dynamics_in_chunks(
            chain,
            motion,
            chunk_samples=window,
            unknown=actuated,
            wrench_joints="all",
            q0=setup.q0,
            tau_known=known,
            loads=link_loads,
        )
        sizing, figures = SizingAccumulator(), DecimatedSeries(len(motion))
        ranges = RunningRanges([lj.name for lj in chain.loops])
        parts: list[dict[str, Any]] = []
        dictionary: dict[str, dict[str, str]] | None = None
        balanced, worst = False, (-1.0, float("nan"))
        with TableWriter(stage / TABLES[fmt], fmt) as table:
            for forces in chunks:
                cols = table_columns(forces, None if known is None else known(forces.states))
                check_cells(cols, forces)
                if dictionary is None:
                    dictionary = column_dictionary(cols)
                table.write(cols, {n: (e["unit"], e["frame"], e["meaning"]) for n, e in dictionary.items()})
                balanced = balanced or not np.all(forces.singular == SingularKind.UNBALANCED.value)
                if forces.inconsistency is not None and forces.inconsistency.size:
                    k = int(np.argmax(forces.inconsistency))
                    if forces.inconsistency[k] > worst[0]:
                        worst = (float(forces.inconsistency[k]), float(forces.t[k]))
                parts.append(
                    build_summary(
                        forces, str(args.urdf), str(args.motion), setup.gravity, motion, getattr(args, "initial", None)
                    )
                )
                sizing.add(forces)
                ranges.add(cols)
                figures.add(forces)
        if not balanced:
            raise unbalanced_everywhere(actuated, *worst)
        summary = merge_summaries(parts)
        complete_summary(summary, sizing.result(), link_loads, passive, args, fmt)
        summary["stream"] = {
            "chunks": len(parts),
            "window_samples": window,
            "figures": f"drawn from a decimated copy: each of at most {FIGURE_BUCKETS} buckets of samples keeps its "
            "first and last sample and every curve's smallest and largest value",
        }
        write_files(
            stage,
            {
                COLUMNS: json.dumps(dictionary, indent=2) + "\n",
                **chain_figures(figures.series()),
                SUMMARY: json.dumps(summary, indent=2, allow_nan=False) + "\n",
            },
        )
    print_chain_report(
        ranges.result(), summary, [Path(args.out) / name for name in names], time.perf_counter() - started
    )
    return 0


def merge_summaries(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """One summary of a run from its chunks' :func:`~pus3sp.commands.closed_chain.build_summary` (in time order):
    counts summed, largest residuals and defects the largest, ``valid`` only if every chunk's is, instants and
    branch points in turn, the span from the first to the last; what no regular sample determines is what no
    chunk's regular samples do (the chunks that have one), its directions the first such chunk's; the assembly,
    the first chunk's; the free motions' holding forces the largest; the rest (the run's inputs) the first's."""
    first = parts[0]
    out = dict(first)
    with_regular = [p for p in parts if p["max_residuals"]["dynamics"] is not None]
    out["samples"] = sum(p["samples"] for p in parts)
    out["t_span_s"] = [first["t_span_s"][0], parts[-1]["t_span_s"][1]]
    for key in ("singularities", "branch_points"):
        out[key] = [entry for p in parts for entry in p[key]]
    for key in ("undetermined_cut_forces", "undetermined_joint_wrench_components"):
        common = (
            [name for name in with_regular[0][key] if all(name in p[key] for p in with_regular)] if with_regular else []
        )
        out[key] = common
    out["undetermined_directions"] = with_regular[0]["undetermined_directions"] if with_regular else []
    out["unbalanced_samples"] = sum(p["unbalanced_samples"] for p in parts)
    held: dict[tuple[str, ...], dict[str, Any]] = {}
    for p in parts:
        for free in p["free_motions"]:
            joints = tuple(free["joints"])
            if joints not in held or (free["max_holding_force"] or 0.0) > (held[joints]["max_holding_force"] or 0.0):
                held[joints] = free
    out["free_motions"] = list(held.values())
    out["closure_defect"] = dict(
        first["closure_defect"], position=_largest([p["closure_defect"]["position"] for p in parts])
    )
    out["valid"] = all(p["valid"] for p in parts)
    out["max_residuals"] = {key: _largest([p["max_residuals"][key] for p in parts]) for key in first["max_residuals"]}
    return out


def _largest(values: list[Any]) -> Any:
    """The largest of values, None among them left out (None where all are)."""
    given = [v for v in values if v is not None]
    return max(given) if given else None
