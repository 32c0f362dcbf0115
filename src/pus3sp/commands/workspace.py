"""``pus3sp workspace``: the orientation workspace mapped in both configurations, with the motion on it."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

from pus3sp.commands.common import progress_bar, run_config
from pus3sp.output.atomic import OutputFolder, write_files

NPZ, SCHEMA, SUMMARY = "workspace.npz", "workspace_schema.json", "summary.json"
FIG_SINGULAR_1 = "workspace_singular_config1.png"
FIG_SINGULAR_2 = "workspace_singular_config2.png"
FIG_LOCK = "workspace_lock_margin.png"


def run_workspace(args: argparse.Namespace) -> int:
    from pus3sp.dynamics.engines import inverse_dynamics
    from pus3sp.dynamics.kinematics import platform_kinematics
    from pus3sp.model.mechanism import build_mechanism
    from pus3sp.motion.laws import CaseStudyLaw
    from pus3sp.output.figures import render_workspace_lock_margin, render_workspace_singular
    from pus3sp.output.summary import provenance, summary_json
    from pus3sp.studies.workspace import (
        WorkspaceGrid,
        evaluate_poses,
        npz_bytes,
        orientation_angles,
        schema_json,
        workspace_map,
    )

    config = run_config(args.config)
    mech = build_mechanism(config.mechanism)
    law = CaseStudyLaw(config.case_study, mech.params)
    motion = law.sample()
    angles = orientation_angles(platform_kinematics(motion, mech.params).R)
    # by default the map covers the motion (with a 5 % margin) and at least 0.6 rad each way
    tilt_max = args.tilt_max or min(max(0.6, 1.05 * float(np.max(angles[:, 1]))), 1.5)
    torsion_max = args.torsion_max or min(max(0.6, 1.05 * float(np.max(np.abs(angles[:, 2])))), np.pi)
    grid = WorkspaceGrid.regular(
        mech, args.resolution, tilt_max=tilt_max, torsion_max=torsion_max, n_d=args.d_values, payload_kg=args.payload
    )
    folder = OutputFolder(args.out, (NPZ, SCHEMA, SUMMARY, FIG_SINGULAR_1, FIG_SINGULAR_2, FIG_LOCK))
    t0 = time.perf_counter()
    with folder as stage:
        with progress_bar("workspace map", unit="map") as update:
            update(0, 1)
            ws = workspace_map(mech, grid)
            update(1, 1)
        forces = inverse_dynamics(mech, law, engine="fast" if mech.params.m_rod == 0 else "reference")
        par = [s for s in forces.singularities if s.kind == "parallel"]
        crossings: list[dict[str, Any]] = []
        inst_angles = np.zeros((0, 3))
        if par:
            mo = law(np.array([s.t_s for s in par]))
            inst_angles = orientation_angles(platform_kinematics(mo, mech.params).R)
            on = evaluate_poses(mech, inst_angles[:, 0], inst_angles[:, 1], inst_angles[:, 2], mo.d, mo.config)
            crossings = [
                {
                    "t_s": s.t_s,
                    "config": s.config,
                    "azimuth_rad": float(a[0]),
                    "tilt_rad": float(a[1]),
                    "torsion_rad": float(a[2]),
                    "singularity": float(v),
                }
                for s, a, v in zip(par, inst_angles, on["singularity"])
            ]
        in_config = np.array([s.config for s in par], dtype=int)
        summary = {
            **provenance(forces.engine, config),
            "map": ws.summary(),
            "grid": {
                "resolution": args.resolution,
                "tilt_max_rad": tilt_max,
                "torsion_max_rad": torsion_max,
                "d_m": grid.d_m.tolist(),
                "config": grid.config.tolist(),
                "payload_kg": args.payload,
            },
            "motion": {
                "source": "case study",
                "samples": len(motion),
                "parallel_crossings": crossings,
                "note": "each crossing of the motion through the parallel-singular surface, with the map's "
                "singularity measure evaluated at that pose (zero on the surface)",
            },
        }
        rendered: dict[str, str | bytes] = {
            NPZ: npz_bytes(ws),
            SCHEMA: schema_json(ws),
            SUMMARY: summary_json(summary),
            FIG_SINGULAR_1: render_workspace_singular(ws, 0, angles[motion.config == 1], inst_angles[in_config == 1]),
            FIG_LOCK: render_workspace_lock_margin(ws, angles[motion.config == 1], inst_angles[in_config == 1]),
        }
        if grid.config.size > 1:
            rendered[FIG_SINGULAR_2] = render_workspace_singular(
                ws, 1, angles[motion.config == 2], inst_angles[in_config == 2]
            )
        write_files(stage, rendered)
    shape = grid.shape
    print(
        f"pus3sp workspace: {int(np.prod(shape))} poses ({shape[1]} azimuths x {shape[2]} tilts x {shape[3]} "
        f"torsions x {shape[0]} slide lengths) in {time.perf_counter() - t0:.1f} s"
    )
    for sl in summary["map"]["slices"]:
        print(
            f"  config {sl['config']}, d = {sl['d_m']:.4g} m: reachable {100 * sl['reachable_fraction']:.1f} %, "
            f"median cond {sl['cond_median']:.3g}"
            if sl["cond_median"] is not None
            else ""
        )
    for c in crossings:
        print(
            f"  the motion crosses the singular surface at t = {c['t_s']:.6f} s (config {c['config']}, torsion "
            f"{np.degrees(c['torsion_rad']):.2f} deg, tilt {np.degrees(c['tilt_rad']):.2f} deg)"
        )
    for name in rendered:
        print(f"  {Path(args.out) / name}")
    return 0
