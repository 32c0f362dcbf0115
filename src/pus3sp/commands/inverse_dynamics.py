"""``pus3sp inverse-dynamics --motion FILE``: the forces of any platform motion given as a CSV file."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from pus3sp.commands.common import progress_bar, run_config
from pus3sp.errors import MotionError, UnreachablePoseError
from pus3sp.output.atomic import OutputFolder, write_files

STEM = "inverse_dynamics"
SUMMARY = "summary.json"


def _known_names() -> list[str]:
    from pus3sp.output.figures import FIGURE_FORMATS, figure_names

    return [
        f"{STEM}.csv",
        f"{STEM}.parquet",
        f"{STEM}_columns.json",
        SUMMARY,
        *(n for fmt in FIGURE_FORMATS for n in figure_names(fmt)),
    ]


def run_inverse_dynamics(args: argparse.Namespace) -> int:
    from pus3sp.dynamics.engines import inverse_dynamics
    from pus3sp.model.mechanism import build_mechanism
    from pus3sp.motion.sampled import read_platform_motion
    from pus3sp.output.figures import render_figures
    from pus3sp.output.report import print_report
    from pus3sp.output.summary import build_summary, summary_json
    from pus3sp.output.tables import render_case_study_table
    from pus3sp.resources import require_memory
    from pus3sp.studies.case_study import CaseStudyResult

    config = run_config(args.config)
    engine = args.engine
    if engine == "fast" and config.mechanism.m_rod != 0.0:
        from pus3sp.errors import ParameterError

        raise ParameterError(
            f"--engine fast assumes massless rods, but m_rod = {config.mechanism.m_rod} kg; use --engine reference"
        )
    mech = build_mechanism(config.mechanism)
    law = read_platform_motion(args.motion, d0=mech.params.d0)
    n = len(law.samples)
    require_memory(
        n,
        8e3 if engine == "reference" else 4e3,
        f"--engine {engine} over {n:.3g} samples",
        "split the motion file, or use --engine fast",
    )
    fmt = getattr(args, "format", "csv")
    fig_fmt, dpi = getattr(args, "figure_format", "png"), getattr(args, "dpi", 110)
    folder = OutputFolder(args.out, _known_names())
    t0 = time.perf_counter()
    with folder as stage:
        with progress_bar(f"inverse dynamics ({engine} engine)") as update:
            try:
                forces = inverse_dynamics(mech, law, engine=engine, progress=update)
            except UnreachablePoseError as exc:
                raise MotionError(f"motion file {str(args.motion)!r}, line {exc.sample + 2}: {exc}") from None
        result = CaseStudyResult(config, mech, law.samples, forces)
        summary: dict[str, Any] = build_summary(result, claims=False)
        summary["motion"] = {
            "file": str(args.motion),
            "samples": n,
            "derivatives_from": law.derivatives_from,
            "switch_times_s": list(law.switch_times),
            "derivative_error_estimate": {
                "note": "largest |derivative of the degree-5 spline - derivative of the degree-3 spline| over the "
                "samples (0 when the file gives the derivatives): an upper estimate of the error the "
                "supplied derivatives bring",
                "phi_rate_rad_s": law.derivative_error["velocity"][:3].tolist(),
                "d_rate_m_s": float(law.derivative_error["velocity"][3]),
                "phi_accel_rad_s2": law.derivative_error["acceleration"][:3].tolist(),
                "d_accel_m_s2": float(law.derivative_error["acceleration"][3]),
            },
        }
        rendered: dict[str, str | bytes] = {
            **render_case_study_table(result, fmt, STEM),
            SUMMARY: summary_json(summary),
            **render_figures(result, fig_fmt, dpi),
        }
        write_files(stage, rendered)
    print_report(result, summary, [Path(args.out) / name for name in rendered], time.perf_counter() - t0)
    if law.derivatives_from == "spline":
        e = law.derivative_error
        print(
            f"derivatives from the quintic spline: estimated error <= {max(e['velocity'][:3]):.2g} rad/s, "
            f"{max(e['acceleration'][:3]):.2g} rad/s^2 (angles), {e['acceleration'][3]:.2g} m/s^2 (d)"
        )
    return 0
