#!/usr/bin/env python3
"""Animate your own platform motion of the 3PUS-S(P) with the pus3sp meshcat viewer.

A starting point: edit ``my_motion`` (a motion as a function of time) or ``my_samples`` (a motion
given as sampled arrays), then run

    python scripts/animate_trajectory.py                      # live viewer on 127.0.0.1, Ctrl-C to stop
    python scripts/animate_trajectory.py --html motion.html   # offline page
    python scripts/animate_trajectory.py --source samples --no-forces

Conventions (see ``pus3sp.motion.samples``): Z-Y-Z Euler angles phi (N, 3) [rad] with
R = Rz(phi1) Ry(phi2) Rz(phi3) from {Q} to {O}; slide length d (N,) [m] from S to Q;
config 1 (slide locked, d must stay d0) or 2 (slide free). Inverse dynamics needs the first and
second time derivatives too: give them analytically, or let ``motion_from_samples`` estimate them.

Mind the conditioning: with zero torsion (phi1 + phi3 = 0) the platform's wrench matrix of this
mechanism is near-singular (1-norm condition number 5000-7000), so every sample is flagged as lying
in a parallel-singularity band. Both examples keep a torsion of TORSION_RAD = 0.3 rad, which gives a
condition number of about 23 throughout. The script prints the median and largest condition number
and how many force arrows the page hides, and why (the page's legend says the same).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import FunctionLaw, MotionLaw
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import MechanismParams, load_config
from pus3sp.tolerances import DEFAULT_TOLERANCES
from pus3sp.viewer import (
    MeshcatServer,
    SceneOptions,
    ViewTrajectory,
    build_scene,
    recording_visualizer,
    trajectory_from_motion,
    write_html,
)

TORSION_RAD = 0.3  # phi1 + phi3: away from the near-singular zero-torsion surface of this mechanism


def my_motion(t: np.ndarray, mech: MechanismParams) -> PlatformMotion:
    """Example: a slow cone motion in configuration 1 for 2 s, then a slide stroke in configuration 2.

    The platform normal circles at 15 deg from z_O (precession phi1 = w t, phi3 = TORSION_RAD - w t: a
    constant torsion phi1 + phi3 keeps the wrench matrix well-conditioned). Vectorised over t (N,) [s];
    returns angles and slide length with exact derivatives.
    """
    t = np.asarray(t, dtype=float)
    w, amp = np.pi / 2, np.radians(15.0)
    one = np.ones_like(t)
    phi = np.stack([w * t, amp * one, TORSION_RAD - w * t], axis=1)
    dphi = np.stack([w * one, 0 * one, -w * one], axis=1)
    ddphi = np.zeros_like(phi)
    config = np.where(t >= 2.0, 2, 1)
    x = np.pi * (t - 2.0)
    depth = 0.05
    free = config == 2
    d = np.where(free, mech.d0 - depth * np.sin(x) ** 2, mech.d0)
    dd = np.where(free, -depth * np.pi * np.sin(2 * x), 0.0)
    ddd = np.where(free, -2 * depth * np.pi**2 * np.cos(2 * x), 0.0)
    return PlatformMotion(t, phi, dphi, ddphi, d, dd, ddd, config)


def motion_from_samples(t: np.ndarray, phi: np.ndarray, d: np.ndarray, config: np.ndarray) -> PlatformMotion:
    """A motion from sampled arrays; derivatives by second-order finite differences (np.gradient).

    Differentiate each configuration's run separately so that the switch is not smeared.
    """
    t, phi, d, config = (np.asarray(a, dtype=float) for a in (t, phi, d, config))
    dphi, ddphi = np.zeros_like(phi), np.zeros_like(phi)
    dd, ddd = np.zeros_like(d), np.zeros_like(d)
    edges = np.flatnonzero(np.diff(config)) + 1
    for run in np.split(np.arange(len(t)), edges):
        if len(run) < 3:
            continue  # too short to differentiate: left at rest
        tr = t[run]
        dphi[run] = np.gradient(phi[run], tr, axis=0, edge_order=2)
        ddphi[run] = np.gradient(dphi[run], tr, axis=0, edge_order=2)
        dd[run] = np.gradient(d[run], tr, edge_order=2)
        ddd[run] = np.gradient(dd[run], tr, edge_order=2)
    return PlatformMotion(t, phi, dphi, ddphi, d, dd, ddd, config.astype(int))


def my_samples(mech: MechanismParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Example sampled data (replace by your measurements): t, phi (N, 3), d (N,), config (N,).

    A rocking motion with the torsion phi1 + phi3 = TORSION_RAD throughout."""
    t = np.linspace(0.0, 3.0, 301)
    rock = 0.3 * np.sin(np.pi * t)
    phi = np.stack([rock, 0.35 + 0.1 * np.sin(2 * np.pi * t), TORSION_RAD - rock], axis=1)
    config = np.where(t >= 1.5, 2, 1)
    d = np.where(config == 2, mech.d0 - 0.04 * np.sin(np.pi * (t - 1.5) / 1.5) ** 2, mech.d0)
    return t, phi, d, config


def report_conditioning(traj: ViewTrajectory) -> None:
    """Print the median and largest condition number of the platform's wrench matrix (when forces were
    computed) and how many samples are flagged: arrows there are large (or absent) near a singularity."""
    if traj.cond is None:
        return
    limit = DEFAULT_TOLERANCES.well_conditioned_cond
    flagged = int(np.sum(traj.singular != ""))
    print(
        f"wrench-matrix condition number: median {np.median(traj.cond):.3g}, max {np.max(traj.cond):.3g} "
        f"(well-conditioned below {limit:g}); flagged samples: {flagged} of {len(traj.t)}",
        file=sys.stderr,
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--source",
        choices=("function", "samples"),
        default="function",
        help="animate my_motion (a function of time) or my_samples (sampled arrays)",
    )
    ap.add_argument("--config", type=Path, help="TOML configuration for the mechanism parameters")
    ap.add_argument("--html", type=Path, help="write an offline HTML page instead of serving")
    ap.add_argument("--forces", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--dt", type=float, default=0.01, help="sample step of my_motion [s]")
    args = ap.parse_args(argv)

    params = load_config(args.config).mechanism if args.config else MechanismParams()
    mech = build_mechanism(params)
    motion: MotionLaw | PlatformMotion
    if args.source == "function":  # a law: evaluated between samples at singular instants
        motion = FunctionLaw(lambda t: my_motion(t, params), span=(0.0, 4.0), dt=args.dt, switches=(2.0,))
    else:
        motion = motion_from_samples(*my_samples(params))  # samples only: no continuous limit between them
    traj = trajectory_from_motion(mech, motion, forces=args.forces)
    report_conditioning(traj)
    options = SceneOptions(forces=args.forces, speed=args.speed, title="pus3sp: my trajectory")

    if args.html:
        vis, window = recording_visualizer()
        info = build_scene(vis, mech, traj, options)
        write_html(args.html, window, title="pus3sp: my trajectory")
        print(info.arrow_report(), file=sys.stderr)
        print(f"wrote {args.html}")
        return 0
    with MeshcatServer() as server:
        info = build_scene(server.visualizer(), mech, traj, options)
        print(info.arrow_report(), file=sys.stderr)
        print(f"open {server.web_url}  (Ctrl-C to stop)", flush=True)
        try:
            server.wait()
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
