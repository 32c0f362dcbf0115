"""``pus3sp simulate``: forward simulation with the force-triggered middle slide (see
:data:`pus3sp.cli.SIMULATE_DESCRIPTION` for the scenarios and files)."""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from pathlib import Path

import numpy as np

from pus3sp.closedchain.numbers import parse_number
from pus3sp.commands.common import progress_bar
from pus3sp.errors import InputError, SimulationError, StartStateError
from pus3sp.model.mechanism import build_mechanism
from pus3sp.model.slide_law import SlideLaw
from pus3sp.motion.samples import PlatformMotion
from pus3sp.output.atomic import OutputFolder, write_files
from pus3sp.output.figures import FIGURE_FORMATS, figure_name, render_regime, render_shock, render_tracking
from pus3sp.output.tables import FORMATS, table_bytes
from pus3sp.params import RunConfig, load_config
from pus3sp.simulation.forward import regularised_mechanism
from pus3sp.simulation.loads import LoadProfile
from pus3sp.simulation.report import SIMULATION_COLUMNS, events_json, simulation_columns_json, simulation_table
from pus3sp.simulation.scenarios import ShockSpec, reference_motion, run_replay, run_shock

LOAD_COLUMNS = ("t_s", "Fd1_N", "Fd2_N", "Fd3_N", "F_ext_N")
_TABLES = ("simulation", "simulation_locked", "loads", "law_check", "shock_comparison")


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
            if row[c] is None:
                raise InputError(f"{path}: row {k + 2}, column {c}: no value")
            data[k, j] = parse_number(row[c], f"{path}: row {k + 2}, column {c}")
    try:
        return LoadProfile(data[:, 0], data[:, 1:4], data[:, 4])
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def read_start_state(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
        q, v = np.asarray(obj["q"], dtype=float), np.asarray(obj["v"], dtype=float)
    except OSError as exc:
        raise InputError(f"cannot read start state {str(path)!r}: {exc.strerror}") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f'{path}: start state must be JSON {{"q": [...], "v": [...]}} of numbers ({exc})') from None
    return q, v


def _check_option(name: str, value: float | None) -> None:
    if value is not None and not math.isfinite(value):
        raise InputError(f"--{name} = {value!r} must be a finite number")


def _replay(args: argparse.Namespace, config: RunConfig) -> dict[str, str | bytes]:
    t0 = 1.9 if args.t0 is None else args.t0
    t1 = 2.5 if args.t1 is None else args.t1
    profile = read_load_profile(args.loads) if args.loads else None
    start = read_start_state(args.start_state) if args.start_state else None
    integrator = args.integrator or "rk4"
    with progress_bar("simulating", unit="s") as update:
        r = run_replay(
            config, t0=t0, t1=t1, dt=args.dt, integrator=integrator, profile=profile, start=start, progress=update
        )
    sim = r.sim
    cols = simulation_table(r.mech, sim, reference_motion(config, sim.t))
    law = SlideLaw.from_params(config.mechanism)
    prof = profile or r.loads.profile
    loads = {
        "t_s": prof.t,
        "Fd1_N": prof.Fd[:, 0],
        "Fd2_N": prof.Fd[:, 1],
        "Fd3_N": prof.Fd[:, 2],
        "F_ext_N": prof.F_ext,
    }
    check = {
        k: np.concatenate([getattr(c, a) for c in r.law_check])
        for k, a in (
            ("t_s", "t"),
            ("regime", "regime"),
            ("consistent", "consistent"),
            ("margin_N", "margin_N"),
            ("reason", "reason"),
        )
    }
    title = f"replay {t0}-{t1} s, {integrator}, dt = {args.dt} s"
    fmt, fig, dpi = _formats(args)
    files: dict[str, str | bytes] = {
        f"simulation.{fmt}": table_bytes(cols, fmt, SIMULATION_COLUMNS),
        "simulation_columns.json": simulation_columns_json(),
        "events.json": events_json(sim.events),
        f"loads.{fmt}": table_bytes(loads, fmt),
        f"law_check.{fmt}": table_bytes(check, fmt),
        f"tracking.{fig}": render_tracking(cols, f"Tracking: {title}", fig, dpi),
        f"regime.{fig}": render_regime(cols, law, sim.events, f"Slide regime: {title}", fig, dpi),
    }
    err_d = float(np.max(np.abs(cols["d_m"] - cols["d_ref_m"])))
    err_rot = float(np.max(cols["rot_err_rad"]))
    print(
        f"replay: {sim.steps_accepted} steps ({sim.steps_rejected} rejected) in {sim.wall_time_s:.2f} s; "
        f"max |d - d_ref| = {err_d:.2e} m, max rotation error (angle of R_ref^T R) = {err_rot:.2e} rad, "
        f"max loop residual = {sim.max_loop_residual:.2e} m"
    )
    for e in sim.events:
        print(f"  event {e.kind} at t = {e.t_s:.9f} s ({e.regime_before} -> {e.regime_after})")
    return files


def _shock(args: argparse.Namespace, config: RunConfig) -> dict[str, str | bytes]:
    if args.t0 not in (None, 0.0):
        raise InputError(f"--t0 = {args.t0} s: the shock scenario starts at rest at t0 = 0")
    if args.loads or args.start_state:
        raise InputError("--loads and --start-state apply to the replay scenario only")
    spec = ShockSpec() if args.t1 is None else ShockSpec(t_end=args.t1)
    if not spec.t_end > 0:
        raise InputError(f"--t1 = {spec.t_end} s must be > 0")
    with progress_bar("simulating", unit="s") as update:
        c = run_shock(config, spec, integrator=args.integrator or "adaptive", dt=args.dt, progress=update)
    law = SlideLaw.from_params(config.mechanism)
    mech = regularised_mechanism(build_mechanism(config.mechanism))
    tabs = {}
    for run in (c.switchable, c.locked):
        sim = run.sim
        n = sim.t.size
        pose = reference_motion(config, np.full(n, spec.pose_time))
        held = PlatformMotion(
            sim.t,
            pose.phi,
            np.zeros((n, 3)),
            np.zeros((n, 3)),
            np.full(n, config.mechanism.d0),
            np.zeros(n),
            np.zeros(n),
            np.ones(n, dtype=int),
        )
        tabs[run.label] = simulation_table(mech, sim, held)
    rows = c.table()
    table = {
        "quantity": np.array([r["quantity"] for r in rows]),
        "switchable": np.array([r["switchable"] for r in rows]),
        "locked": np.array([r["locked"] for r in rows]),
    }
    title = f"shock {spec.amplitude_N:g} N, {1e3 * spec.duration:g} ms at r_Q = {spec.point_Q}"
    sw = c.switchable.sim
    fmt, fig, dpi = _formats(args)
    files: dict[str, str | bytes] = {
        f"simulation.{fmt}": table_bytes(tabs["switchable"], fmt, SIMULATION_COLUMNS),
        "simulation_columns.json": simulation_columns_json(),
        f"simulation_locked.{fmt}": table_bytes(tabs["locked"], fmt, SIMULATION_COLUMNS),
        "events.json": events_json(sw.events),
        f"shock_comparison.{fmt}": table_bytes(table, fmt),
        f"shock.{fig}": render_shock(
            [("switchable", sw), ("locked", c.locked.sim)],
            title,
            (spec.t_start - spec.duration, spec.t_start + 3 * spec.duration),
            fig,
            dpi,
        ),
        f"tracking.{fig}": render_tracking(tabs["switchable"], f"Held pose: {title}", fig, dpi),
        f"regime.{fig}": render_regime(tabs["switchable"], law, sw.events, f"Slide regime: {title}", fig, dpi),
    }
    print(f"shock: {title}")
    print(f"  {'quantity':36s} {'switchable':>12s} {'locked':>12s}")
    for r in rows:
        print(f"  {r['quantity']:36s} {r['switchable']:12.4g} {r['locked']:12.4g}")
    for e in sw.events:
        print(f"  event {e.kind} at t = {e.t_s:.9f} s ({e.regime_before} -> {e.regime_after})")
    return files


def _formats(args: argparse.Namespace) -> tuple[str, str, int]:
    """(table format, figure format, dpi) of the command line (defaults: csv, png, 110)."""
    return getattr(args, "format", "csv"), getattr(args, "figure_format", "png"), getattr(args, "dpi", 110)


#: Every file name a simulate run may write, in any table or figure format.
KNOWN_NAMES = (
    "events.json",
    *(f"{stem}.{fmt}" for stem in _TABLES for fmt in FORMATS),
    *(figure_name(f"{stem}.png", fmt) for stem in ("tracking", "regime", "shock") for fmt in FIGURE_FORMATS),
)


def run_simulate(args: argparse.Namespace) -> int:
    """Run the subcommand; errors are raised (a failed simulation is a SimulationError, exit 1)."""
    if getattr(args, "replay", None) is not None:
        from pus3sp.commands.replay import run_replay

        return run_replay(args)
    if getattr(args, "torques", None) is not None:
        raise InputError("--torques drives a closed chain's replay: give --replay DIR with it")
    if getattr(args, "dt", None) is None:
        args.dt = 1e-3
    start = time.perf_counter()
    for name in ("t0", "t1", "dt"):
        _check_option(name, getattr(args, name))
    if not args.dt > 0:
        raise InputError(f"--dt = {args.dt} s must be > 0")
    config = load_config(args.config) if args.config else RunConfig()
    folder = OutputFolder(args.out, KNOWN_NAMES)
    with folder as stage:
        try:
            files = _replay(args, config) if args.scenario == "replay" else _shock(args, config)
        except StartStateError:
            raise
        except SimulationError as exc:
            hint = (
                " (a fixed step too large for the dynamics diverges: try --integrator adaptive or a smaller --dt)"
                if args.integrator == "rk4"
                else ""
            )
            raise SimulationError(f"simulation failed: {exc}{hint}") from None
        write_files(stage, files)
    print(f"wrote {len(files)} files to {args.out} in {time.perf_counter() - start:.1f} s")
    return 0
