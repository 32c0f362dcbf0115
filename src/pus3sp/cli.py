"""Command line: ``pus3sp case-study | urdf | view | simulate``.

Exit codes: 0 success, 1 a simulation failed (``simulate``), 2 bad input (config, URDF, motion,
unreachable pose), 3 output not writable, 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

from pus3sp.closedchain.kinematics import ClosureError
from pus3sp.closedchain.loops import URDFError
from pus3sp.dynamics.kinematics import UnreachablePoseError
from pus3sp.dynamics.reference import SingularityError
from pus3sp.motion.samples import MotionError
from pus3sp.output.atomic import OutputError
from pus3sp.params import Config, ParameterError, load_config

INPUT_ERRORS = (ParameterError, URDFError, UnreachablePoseError, MotionError, ClosureError, SingularityError)
OPTIONAL_COMMANDS = ("pus3sp.viewer.command", "pus3sp.simulation.command")


def _progress_bar(done: int, total: int) -> None:
    if not sys.stderr.isatty():
        return
    width = 40
    k = int(width * done / total)
    sys.stderr.write(f"\r  inverse dynamics [{'#' * k}{'.' * (width - k)}] {done}/{total}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()


def _config(path: str | None) -> Config:
    return load_config(path) if path else Config()


def run_case_study_command(args: argparse.Namespace) -> int:
    from pus3sp.output.atomic import prepare_output_dir, write_outputs
    from pus3sp.output.figures import render_figures
    from pus3sp.output.report import print_report
    from pus3sp.output.summary import build_summary, summary_json
    from pus3sp.output.tables import render_case_study_table
    from pus3sp.studies.case_study import run_case_study, with_switch_values

    config = _config(args.config)
    if args.dt is not None:
        config = replace(config, case_study=replace(config.case_study, dt=float(args.dt)))
    if args.jobs < 1:
        raise ParameterError(f"--jobs {args.jobs}: must be >= 1")
    if args.engine == "reference" and (args.jobs > 1 or args.stream):
        raise ParameterError("--jobs and --stream need --engine fast (the batched engine)")
    if args.engine == "fast" and config.mechanism.m_rod != 0.0:
        raise ParameterError(f"--engine fast assumes massless rods, but m_rod = {config.mechanism.m_rod} kg; "
                             "use --engine reference")
    existed = Path(args.out).exists()
    out = prepare_output_dir(args.out)
    try:
        t0 = time.perf_counter()
        if args.stream:
            return _stream(config, out, args.jobs, t0)
        if args.engine == "fast":
            from pus3sp.studies.long_run import concatenate, iter_case_study

            result = with_switch_values(concatenate(list(iter_case_study(config, jobs=args.jobs))))
        else:
            result = run_case_study(config, progress=_progress_bar)
        summary = build_summary(result)
        elapsed = time.perf_counter() - t0
        rendered = {**render_case_study_table(result), "summary.json": summary_json(summary),
                    **render_figures(result)}
        files = write_outputs(out, rendered)
    except BaseException:
        if not existed and not any(out.iterdir()):
            out.rmdir()  # leave no trace of a failed run in a folder it created
        raise
    print_report(result, summary, files, elapsed)
    return 0


def _stream(config: Config, out: Path, jobs: int, t0: float) -> int:
    import json

    from pus3sp.output.atomic import write_text_atomic
    from pus3sp.output.tables import stream_case_study_table
    from pus3sp.studies.long_run import iter_case_study, n_samples

    csv_path, meta_path, instants = stream_case_study_table(iter_case_study(config, jobs=jobs), out)
    summary = {"samples": n_samples(config), "engine": "fast", "jobs": jobs,
               "singularities": [{"t_s": s.t_s, "kind": s.kind, "config": s.config,
                                  "inconsistency": s.inconsistency} for s in instants]}
    sum_path = write_text_atomic(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(f"pus3sp case study (streamed): {summary['samples']} samples in {time.perf_counter() - t0:.1f} s, "
          f"{len(instants)} singular instants")
    for p in (csv_path, meta_path, sum_path):
        print(f"  {p}")
    return 0


def run_urdf_command(args: argparse.Namespace) -> int:
    from pus3sp.model.urdf import mechanism_urdf
    from pus3sp.output.atomic import write_text_atomic

    text = mechanism_urdf(_config(args.config).mechanism)
    if args.output == "-":
        sys.stdout.write(text)
    else:
        print(f"wrote {write_text_atomic(Path(args.output), text)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pus3sp", description="Closed-chain inverse dynamics of the 3PUS-S(P) metamorphic parallel mechanism.")
    sub = parser.add_subparsers(dest="command", required=True)
    cs = sub.add_parser("case-study", help="the paper's case study: forces in both configurations",
                        description="Inverse dynamics along the paper's case-study motion (configuration 1 "
                                    "before t_switch = 2 s, configuration 2 after). Writes case_study.csv, "
                                    "case_study_columns.json, summary.json and the Figs. 3-7 PNGs.")
    cs.add_argument("--config", metavar="FILE", help="TOML file with [mechanism] and [case_study] tables")
    cs.add_argument("--out", metavar="DIR", default="out/case_study", help="output folder (default: %(default)s)")
    cs.add_argument("--dt", type=float, default=None, help="sample spacing [s] (default 1e-3, or the config's)")
    cs.add_argument("--engine", choices=("reference", "fast"), default="reference",
                    help="reference: Pinocchio RNEA + loop closures (any rod mass); fast: batched numpy "
                         "Newton-Euler of the platform, massless rods, same results (default: %(default)s)")
    cs.add_argument("--jobs", type=int, default=1, help="worker processes for --engine fast (default: 1)")
    cs.add_argument("--stream", action="store_true",
                    help="long runs: stream the CSV chunk by chunk with bounded memory (no figures; "
                         "summary.json lists the singular instants only)")
    cs.set_defaults(func=run_case_study_command)
    ur = sub.add_parser("urdf", help="write the URDF of a parameter set")
    ur.add_argument("--config", metavar="FILE")
    ur.add_argument("-o", "--output", default="-", help="file, or - for standard output")
    ur.set_defaults(func=run_urdf_command)
    for module in OPTIONAL_COMMANDS:
        try:
            importlib.import_module(module).register(sub)
        except ModuleNotFoundError as exc:
            if exc.name is None or not module.startswith(exc.name):
                raise
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except INPUT_ERRORS as exc:
        print(f"pus3sp: error: {exc}", file=sys.stderr)
        return 2
    except OutputError as exc:
        print(f"pus3sp: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print("pus3sp: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into e.g. `head`: stop quietly, as Unix tools do
        sys.stdout = open(os.devnull, "w")  # python would flush the broken stdout at exit
        return 0


if __name__ == "__main__":
    sys.exit(main())
