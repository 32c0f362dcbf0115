"""Forward simulation of the 3PUS-S(P) with the force-triggered middle slide (paper Fig. 2).

    pus3sp simulate [--scenario replay|shock] [--out DIR] [--config FILE] [--t0 T] [--t1 T] [--dt H]
                    [--integrator rk4|adaptive] [--loads CSV] [--start-state JSON]

replay (default, window 1.9-2.5 s): the case study's inverse-dynamics loads replayed open
loop. It writes simulation.csv, events.json, loads.csv (the replayed profile),
law_check.csv (the joint-law regime and consistency of every inverse-dynamics sample),
tracking.png and regime.png.
shock: a force pulse on the held platform, with the switchable slide and with the slide
permanently locked. It writes simulation.csv and events.json (switchable slide),
simulation_locked.csv, shock_comparison.csv, shock.png, tracking.png and
regime.png.

--loads replaces the replayed profile with a CSV of columns t_s, Fd1_N, Fd2_N, Fd3_N,
F_ext_N (a repeated t_s marks a jump). --start-state gives a JSON {"q": [...], "v": [...]}
start state (13 entries each). Exit codes: 0 success, 2 bad input (named in the message), 3 the
output folder cannot be written, 1 the simulation failed.

Impacts at the stops (relock at d0, the end stop) are rigid and perfectly plastic: the slide's
velocity jumps to zero with the momentum-consistent impulse; the kinetic energy lost is reported.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from pus3sp.model.mechanism import build_mechanism
from pus3sp.model.slide_law import SlideLaw
from pus3sp.motion.samples import PlatformMotion
from pus3sp.output.atomic import OutputError
from pus3sp.params import Config, ParameterError, load_config
from pus3sp.simulation.forward import SimulationError, StartStateError, regularised_mechanism
from pus3sp.simulation.loads import LoadError, LoadProfile
from pus3sp.simulation.report import (
    atomic_write_text,
    events_json,
    plot_regime,
    plot_shock,
    plot_tracking,
    simulation_table,
    table_csv,
    write_all,
)
from pus3sp.simulation.scenarios import ScenarioError, ShockSpec, reference_motion, run_replay, run_shock

LOAD_COLUMNS = ("t_s", "Fd1_N", "Fd2_N", "Fd3_N", "F_ext_N")


class InputError(ValueError):
    """A command-line input (file, option value) is not usable."""


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the simulate subcommand; its func is :func:`run_simulate`."""
    p = subparsers.add_parser("simulate", help="forward simulation with the force-triggered slide",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("out/simulation"), help="output folder (default: %(default)s)")
    p.add_argument("--config", type=Path, default=None, help="TOML configuration (mechanism, case study)")
    p.add_argument("--scenario", choices=("replay", "shock"), default="replay", help="default: %(default)s")
    p.add_argument("--t0", type=float, default=None, help="start time [s] (replay: 1.9; shock: 0)")
    p.add_argument("--t1", type=float, default=None, help="end time [s] (replay: 2.5; shock: 0.6)")
    p.add_argument("--dt", type=float, default=1e-3, help="rk4 step / largest adaptive step [s] (default: %(default)s)")
    p.add_argument("--integrator", choices=("rk4", "adaptive"), default=None,
                   help="rk4: fixed step --dt; adaptive: Dormand-Prince 5(4) with error control, largest step "
                        "--dt (default: rk4 for replay, adaptive for shock, whose stiff servos and impacts "
                        "need step control)")
    p.add_argument("--loads", type=Path, default=None, help="replay: CSV load profile to apply instead")
    p.add_argument("--start-state", type=Path, default=None, help="replay: JSON start state {q, v}")
    p.set_defaults(func=run_simulate)
    return p


def read_load_profile(path: Path) -> LoadProfile:
    """A LoadProfile from a CSV with the columns LOAD_COLUMNS (extra columns are ignored)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read load profile {str(path)!r}: {exc.strerror}") from None
    rows = list(csv.DictReader(text.splitlines()))
    if not rows:
        raise InputError(f"{path}: load profile has no data rows")
    missing = [c for c in LOAD_COLUMNS if c not in rows[0]]
    if missing:
        raise InputError(f"{path}: load profile lacks column(s) {missing}; needed {list(LOAD_COLUMNS)}")
    data = np.empty((len(rows), len(LOAD_COLUMNS)))
    for k, row in enumerate(rows):
        for j, c in enumerate(LOAD_COLUMNS):
            try:
                data[k, j] = float(row[c])
            except (TypeError, ValueError):
                raise InputError(f"{path}: row {k + 2}, column {c}: {row[c]!r} is not a number") from None
    try:
        return LoadProfile(data[:, 0], data[:, 1:4], data[:, 4])
    except LoadError as exc:
        raise LoadError(f"{path}: {exc}") from None


def read_start_state(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
        q, v = np.asarray(obj["q"], dtype=float), np.asarray(obj["v"], dtype=float)
    except OSError as exc:
        raise InputError(f"cannot read start state {str(path)!r}: {exc.strerror}") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: start state must be JSON {{\"q\": [...], \"v\": [...]}} of numbers ({exc})") \
            from None
    return q, v


def _check_option(name: str, value: float | None) -> None:
    if value is not None and not math.isfinite(value):
        raise InputError(f"--{name} = {value!r} must be a finite number")


def _replay(args: argparse.Namespace, config: Config) -> list[Path]:
    t0 = 1.9 if args.t0 is None else args.t0
    t1 = 2.5 if args.t1 is None else args.t1
    profile = read_load_profile(args.loads) if args.loads else None
    start = read_start_state(args.start_state) if args.start_state else None
    integrator = args.integrator or "rk4"
    r = run_replay(config, t0=t0, t1=t1, dt=args.dt, integrator=integrator, profile=profile, start=start)
    sim = r.sim
    cols = simulation_table(r.mech, sim, reference_motion(config, sim.t))
    law = SlideLaw.from_params(config.mechanism)
    prof = profile or r.loads.profile
    loads = {"t_s": prof.t, "Fd1_N": prof.Fd[:, 0], "Fd2_N": prof.Fd[:, 1], "Fd3_N": prof.Fd[:, 2],
             "F_ext_N": prof.F_ext}
    check = {k: np.concatenate([getattr(c, a) for c in r.law_check]) for k, a in (
        ("t_s", "t"), ("regime", "regime"), ("consistent", "consistent"), ("margin_N", "margin_N"),
        ("reason", "reason"))}
    check["consistent"] = check["consistent"].astype(int)
    title = f"replay {t0}-{t1} s, {integrator}, dt = {args.dt} s"
    paths = write_all({
        "simulation.csv": lambda p: atomic_write_text(p, table_csv(cols)),
        "events.json": lambda p: atomic_write_text(p, events_json(sim.events)),
        "loads.csv": lambda p: atomic_write_text(p, table_csv(loads)),
        "law_check.csv": lambda p: atomic_write_text(p, table_csv(check)),
        "tracking.png": lambda p: plot_tracking(cols, p, f"Tracking: {title}"),
        "regime.png": lambda p: plot_regime(cols, law, sim.events, p, f"Slide regime: {title}"),
    }, args.out)
    err_d = float(np.max(np.abs(cols["d_m"] - cols["d_ref_m"])))
    err_phi = max(float(np.max(np.abs(cols[f"phi{i}_rad"] - cols[f"phi{i}_ref_rad"]))) for i in (1, 2, 3))
    print(f"replay: {sim.steps_accepted} steps ({sim.steps_rejected} rejected) in {sim.wall_time_s:.2f} s; "
          f"max |d - d_ref| = {err_d:.2e} m, max |phi - phi_ref| = {err_phi:.2e} rad, "
          f"max loop residual = {sim.max_loop_residual:.2e} m")
    for e in sim.events:
        print(f"  event {e.kind} at t = {e.t_s:.9f} s ({e.regime_before} -> {e.regime_after})")
    return paths


def _shock(args: argparse.Namespace, config: Config) -> list[Path]:
    if args.t0 not in (None, 0.0):
        raise InputError(f"--t0 = {args.t0} s: the shock scenario starts at rest at t0 = 0")
    if args.loads or args.start_state:
        raise InputError("--loads and --start-state apply to the replay scenario only")
    spec = ShockSpec() if args.t1 is None else ShockSpec(t_end=args.t1)
    if not spec.t_end > 0:
        raise InputError(f"--t1 = {spec.t_end} s must be > 0")
    c = run_shock(config, spec, integrator=args.integrator or "adaptive", dt=args.dt)
    law = SlideLaw.from_params(config.mechanism)
    mech = regularised_mechanism(build_mechanism(config.mechanism))
    tabs = {}
    for run in (c.switchable, c.locked):
        sim = run.sim
        n = sim.t.size
        pose = reference_motion(config, np.full(n, spec.pose_time))
        held = PlatformMotion(sim.t, pose.phi, np.zeros((n, 3)), np.zeros((n, 3)),
                              np.full(n, config.mechanism.d0), np.zeros(n), np.zeros(n), np.ones(n, dtype=int))
        tabs[run.label] = simulation_table(mech, sim, held)
    rows = c.table()
    table = {"quantity": np.array([r["quantity"] for r in rows]),
             "switchable": np.array([r["switchable"] for r in rows]),
             "locked": np.array([r["locked"] for r in rows])}
    title = f"shock {spec.amplitude_N:g} N, {1e3 * spec.duration:g} ms at r_Q = {spec.point_Q}"
    sw = c.switchable.sim
    paths = write_all({
        "simulation.csv": lambda p: atomic_write_text(p, table_csv(tabs["switchable"])),
        "simulation_locked.csv": lambda p: atomic_write_text(p, table_csv(tabs["locked"])),
        "events.json": lambda p: atomic_write_text(p, events_json(sw.events)),
        "shock_comparison.csv": lambda p: atomic_write_text(p, table_csv(table)),
        "shock.png": lambda p: plot_shock([("switchable", sw), ("locked", c.locked.sim)], p, title,
                                          window=(spec.t_start - spec.duration, spec.t_start + 3 * spec.duration)),
        "tracking.png": lambda p: plot_tracking(tabs["switchable"], p, f"Held pose: {title}"),
        "regime.png": lambda p: plot_regime(tabs["switchable"], law, sw.events, p, f"Slide regime: {title}"),
    }, args.out)
    print(f"shock: {title}")
    print(f"  {'quantity':36s} {'switchable':>12s} {'locked':>12s}")
    for r in rows:
        print(f"  {r['quantity']:36s} {r['switchable']:12.4g} {r['locked']:12.4g}")
    for e in sw.events:
        print(f"  event {e.kind} at t = {e.t_s:.9f} s ({e.regime_before} -> {e.regime_after})")
    return paths


def run_simulate(args: argparse.Namespace) -> int:
    """Run the subcommand; returns the exit code (0 ok, 2 bad input, 3 output not writable, 1 simulation failure)."""
    start = time.perf_counter()
    try:
        for name in ("t0", "t1", "dt"):
            _check_option(name, getattr(args, name))
        if not args.dt > 0:
            raise InputError(f"--dt = {args.dt} s must be > 0")
        config = load_config(args.config) if args.config else Config()
        paths = _replay(args, config) if args.scenario == "replay" else _shock(args, config)
    except OutputError as exc:
        print(f"pus3sp simulate: error: {exc}", file=sys.stderr)
        return 3
    except (InputError, LoadError, StartStateError, ScenarioError, ParameterError) as exc:
        print(f"pus3sp simulate: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        hint = (" (a fixed step too large for the dynamics diverges: try --integrator adaptive or a smaller --dt)"
                if args.integrator == "rk4" else "")
        print(f"pus3sp simulate: simulation failed: {exc}{hint}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"pus3sp simulate: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {len(paths)} files to {args.out} in {time.perf_counter() - start:.1f} s")
    return 0
