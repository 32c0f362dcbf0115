"""``pus3sp simulate --replay DIR``: drive a ``closed-chain`` run's chain with its computed actuator forces (or
``--torques FILE``) and compare the motion it makes with the prescribed one (docs/closedchain.md, section 3b).

DIR's ``summary.json`` ``inputs`` names the model, motion, loads, loops and initial files (absolute paths, with
their SHA-256) and the options; the chain, the loads and the passive elements are rebuilt as the run built
them (:func:`pus3sp.commands.closed_chain.setup_run`). The start is the first sample's state: every tree joint's
value from DIR's table, the velocities completed from the motion's (J v = 0). The integrator, the force
interpolation and the bound are :mod:`pus3sp.simulation.closed_chain`'s.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from pus3sp.errors import InputError, SimulationError

SUMMARY, COLUMNS = "summary.json", "simulation_columns.json"
TABLE = "inverse_dynamics.csv"
INTERPOLATION = (
    "piecewise cubic through the four nearest samples (Lagrange, exact at the samples); error on [t_k, t_k+1] "
    "at most max|w(t)|/4! max|u''''|, w(t) the product of (t - t_i) over the four nodes, u'''' from the samples' "
    "fourth divided differences"
)
DERIVATION = (
    "first order in the force error e: dq_I(t) = int_0^t Phi(t, s) B(s) e(s) ds, Phi the state-transition matrix "
    "of the independent coordinates' dynamics linearised along the prescribed motion (central differences of the "
    "constrained forward dynamics on the loops' manifold), B = d a_I / d u; with |e_j| <= E_j (the interpolation "
    "bound) |dq_I,i(t)| <= int_0^t sum_j |[Phi(t, s) B(s)]_ij| E_j(s) ds (trapezoidal rule on the samples); plus "
    "Richardson's estimate of RK4's error (a run with twice the step: |q_h - q_2h| / 15), plus round-off: per step "
    "the closure's tolerance 1e-13 and 64 eps of the coordinate's largest value (at least 1)"
)
OTHER_OPTIONS = ("config", "loads", "start_state", "t0", "t1")


def _float(text: str, where: str) -> float:
    text = text.strip()
    if text == "":
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{where}: {text!r} is not a number") from None


def read_table(path: Path, needed: list[str], what: str) -> dict[str, np.ndarray]:
    """The columns ``needed`` of a CSV (empty cells NaN), each checked to be there and numeric."""
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what} {str(path)!r}: {exc}") from None
    if len(rows) < 2:
        raise InputError(f"{what} {str(path)!r} has no data rows")
    header = [c.strip() for c in rows[0]]
    missing = [c for c in needed if c not in header]
    if missing:
        raise InputError(f"{what} {str(path)!r} lacks the column(s) {missing}; it needs {needed}")
    out = {}
    for c in needed:
        j = header.index(c)
        out[c] = np.array(
            [
                _float(r[j] if j < len(r) else "", f"{str(path)!r}, line {k + 2}, column {c}")
                for k, r in enumerate(rows[1:])
            ]
        )
    return out


def _load_run(folder: Path) -> dict[str, Any]:
    """DIR's summary.json, checked to be a closed-chain run that records its inputs, whose files are unchanged."""
    import hashlib

    if not folder.is_dir():
        raise InputError(f"--replay {str(folder)!r}: no such folder (give a pus3sp closed-chain output folder)")
    path = folder / SUMMARY
    if not path.is_file() or not (folder / TABLE).is_file():
        raise InputError(
            f"--replay {str(folder)!r} is not a pus3sp closed-chain output folder (it has no {SUMMARY} and {TABLE})"
        )
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"cannot read {str(path)!r}: {exc}") from None
    inputs = summary.get("inputs") if isinstance(summary, dict) else None
    if not isinstance(inputs, dict) or not isinstance(inputs.get("model"), dict):
        raise InputError(
            f"{str(path)!r} records no 'inputs' (the run's files and options): run pus3sp closed-chain again with "
            "this version to replay it"
        )
    for key in ("model", "motion", "loads", "loops", "initial"):
        rec = inputs.get(key)
        if rec is None:
            continue
        p = Path(rec["path"])
        try:
            digest = hashlib.sha256(p.read_bytes()).hexdigest()
        except OSError as exc:
            raise InputError(f"the run's {key} file {str(p)!r} cannot be read: {exc.strerror}") from None
        if digest != rec.get("sha256"):
            raise InputError(f"the run's {key} file {str(p)!r} has changed since the run (SHA-256 differs): run again")
    return summary


def _setup_args(inputs: dict[str, Any]) -> argparse.Namespace:
    def path(key: str) -> str | None:
        rec = inputs.get(key)
        return None if rec is None else str(rec["path"])

    return argparse.Namespace(
        urdf=path("model"),
        motion=path("motion"),
        loads=path("loads"),
        loops=path("loops"),
        initial=path("initial"),
        base=inputs.get("base", "fixed"),
        actuated=inputs.get("actuated"),
        independent=inputs.get("independent"),
        static=bool(inputs.get("static", False)),
        no_passive=bool(inputs.get("no_passive", False)),
        gravity=list(inputs.get("gravity_m_s2", [0.0, 0.0, -9.81])),
    )


def force_columns(names: tuple[str, ...]) -> list[str]:
    """The table's columns of the unknown joints' forces: ``tau_<joint>``, and a free base's six wrench columns."""
    base = ("fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm")
    roots = ("root_x", "root_y", "root_z", "root_rx", "root_ry", "root_rz")
    return [f"base_{base[roots.index(n)]}" if n in roots else f"tau_{n}" for n in names]


def coordinate_columns(model: Any) -> list[str]:
    """``q_<joint>`` of every tree coordinate in v's order, named as in inverse_dynamics.csv."""
    names = []
    for j in range(1, model.njoints):
        nv, name = int(model.nvs[j]), str(model.names[j])
        if nv == 1:
            names.append(f"q_{name}")
        else:
            suffixes = ("rx", "ry", "rz") if nv == 3 else ("x", "y", "z", "rx", "ry", "rz")
            names.extend(f"q_{name}_{s}" for s in suffixes)
    return names


def _read_torques(path: Path, columns: list[str], span: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            header = [c.strip() for c in next(csv.reader(fh), [])]
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read --torques {str(path)!r}: {exc}") from None
    extra = [c for c in header if c.startswith(("tau_", "base_")) and c not in columns]
    missing = [c for c in ("t_s", *columns) if c not in header]
    if missing or extra:
        raise InputError(
            f"--torques {str(path)!r}: "
            + "; ".join(
                ([f"missing column(s) {missing}"] if missing else [])
                + ([f"column(s) {extra} name no actuator of the run"] if extra else [])
            )
            + f"; expected t_s and {columns}"
        )
    cols = read_table(path, ["t_s", *columns], "--torques")
    t = cols["t_s"]
    U = np.column_stack([cols[c] for c in columns])
    bad = np.flatnonzero(~np.all(np.isfinite(U), axis=1) | ~np.isfinite(t))
    if bad.size:
        raise InputError(f"--torques {str(path)!r}, line {int(bad[0]) + 2}: every cell needs a finite number")
    if t.size < 5 or np.any(np.diff(t) <= 0):
        raise InputError(f"--torques {str(path)!r}: t_s must increase strictly over at least 5 rows")
    if t[0] > span[0] + 1e-12 or t[-1] < span[1] - 1e-12:
        raise InputError(
            f"--torques {str(path)!r} covers t = {float(t[0])!r} .. {float(t[-1])!r} s; "
            f"the motion runs {span[0]!r} .. {span[1]!r} s"
        )
    return t, U


def _check_options(args: argparse.Namespace) -> None:
    given = [f"--{n.replace('_', '-')}" for n in OTHER_OPTIONS if getattr(args, n, None) is not None]
    if getattr(args, "scenario", "replay") != "replay":
        given.append("--scenario")
    if getattr(args, "integrator", None) not in (None, "rk4"):
        given.append("--integrator")
    if given:
        raise InputError(
            f"{', '.join(given)} apply to the 3PUS-S(P) scenarios; --replay takes --torques, --dt (the largest RK4 "
            "step), --format, --figure-format and --dpi"
        )
    if args.dt is not None and not (args.dt > 0 and math.isfinite(args.dt)):
        raise InputError(f"--dt = {args.dt} s must be a positive finite number")


def _column_dictionary(cols: dict[str, np.ndarray], independent: list[str]) -> dict[str, tuple[str, str, str]]:
    out: dict[str, tuple[str, str, str]] = {}
    for name in cols:
        if name == "t_s":
            out[name] = ("s", "", "time: the motion's sample times")
        elif name.startswith("q_"):
            out[name] = ("rad or m", "parent", f"simulated value of tree joint (or coordinate) {name[2:]}")
        elif name.startswith("deviation_"):
            out[name] = (
                "rad or m",
                "joint axis",
                f"simulated minus prescribed value of independent joint {name[10:]} (pinocchio.difference)",
            )
        elif name.startswith("bound_"):
            out[name] = (
                "rad or m",
                "joint axis",
                f"the bound on |deviation_{name[6:]}| the force interpolation and the integration allow",
            )
        elif name == "loop_residual_m":
            out[name] = ("m", "world", "largest gap between the two sides of any cut after the step's projection")
        elif name == "drift_before_projection_m":
            out[name] = ("m", "world", "largest gap a step left before its projection onto the closure")
    return out


def _figure(
    t: np.ndarray,
    prescribed: np.ndarray,
    simulated: np.ndarray,
    dev: np.ndarray,
    bound: np.ndarray,
    names: list[str],
    title: str,
    fmt: str,
    dpi: int,
) -> bytes:
    from pus3sp.output.figures import encode, legend_outside, new_figure

    fig, axes = new_figure(height=7.0, rows=2, sharex=True)
    ax = axes[0, 0]
    for i, name in enumerate(names):
        line = ax.plot(t, prescribed[:, i], linewidth=2.2, alpha=0.45, label=f"{name} prescribed")[0]
        ax.plot(t, simulated[:, i], "--", color=line.get_color(), linewidth=1.0, label=f"{name} simulated")
    ax.set(ylabel="joint value [rad or m]", title=title)
    ax.grid(True, alpha=0.3)
    legend_outside(ax)
    ax = axes[1, 0]
    for i, name in enumerate(names):  # zero (the start) is left out of the logarithmic axis
        d, e = np.abs(dev[:, i]), bound[:, i]
        line = ax.semilogy(t, np.where(d > 0, d, np.nan), linewidth=1.0, label=f"|simulated - prescribed| {name}")[0]
        ax.semilogy(t, np.where(e > 0, e, np.nan), "--", color=line.get_color(), linewidth=1.4, label=f"bound {name}")
    ax.set(xlabel="t [s]", ylabel="[rad or m]", title="Deviation from the prescribed motion and the bound it may reach")
    ax.grid(True, alpha=0.3, which="both")
    legend_outside(ax)
    return encode(fig, fmt, dpi)


def run_replay(args: argparse.Namespace) -> int:
    """Run ``pus3sp simulate --replay DIR`` (errors raised; a replay of the run's own forces that leaves its bound
    is a SimulationError, exit 1, after the files are written)."""
    import pinocchio as pin

    from pus3sp import __version__
    from pus3sp.closedchain.layout import from_q, to_q
    from pus3sp.closedchain.loads import read_loads
    from pus3sp.closedchain.passive import passive_elements
    from pus3sp.closedchain.states import dependent_rates, states_at
    from pus3sp.closedchain.workspace import chain_layout
    from pus3sp.commands.closed_chain import setup_run
    from pus3sp.commands.common import progress_bar
    from pus3sp.output.atomic import OutputFolder
    from pus3sp.output.figures import FIGURE_FORMATS
    from pus3sp.output.tables import FORMATS, table_bytes
    from pus3sp.simulation.closed_chain import (
        SampledForces,
        chain_drive,
        deviation_bound,
        integration_estimate,
        roundoff_floor,
        simulate_chain,
        step_counts,
    )

    start = time.perf_counter()
    _check_options(args)
    folder = Path(args.replay)
    summary = _load_run(folder)
    setup = setup_run(_setup_args(summary["inputs"]))
    chain, model = setup.chain, setup.chain.model
    L = chain_layout(chain)
    qcols = coordinate_columns(model)
    fcols = force_columns(setup.actuated)
    table = read_table(folder / TABLE, ["t_s", *qcols, *fcols], f"{str(folder)!r}'s table")
    t = table["t_s"]
    motion = setup.motion
    if t.size != len(motion) or not np.allclose(t, motion.t, rtol=0.0, atol=1e-12):
        raise InputError(f"{str(folder / TABLE)!r}: its t_s are not the motion file's sample times")
    x_ref = np.column_stack([table[c] for c in qcols])
    if not np.all(np.isfinite(x_ref)):
        raise InputError(f"{str(folder / TABLE)!r}: a joint value is empty")
    q_ref = to_q(L, x_ref)
    gap = float(np.max(states_at(chain, q_ref).closure_residual[:, 0]))
    if gap > 1e-8:
        raise InputError(f"{str(folder / TABLE)!r}: its joint values leave the model's loops open by {gap:.3e} m")
    ind = np.array([chain.v_index(n) for n in motion.joints], dtype=int)
    unknown = np.array([chain.v_index(n) for n in setup.actuated], dtype=int)
    v_ref = dependent_rates(states_at(chain, q_ref).J, ind, motion.v)  # the prescribed rates, J v = 0
    if args.torques is not None:
        source = str(Path(args.torques).resolve())
        tf, U = _read_torques(Path(args.torques), fcols, (float(t[0]), float(t[-1])))
    else:
        source = str((folder / TABLE).resolve())
        tf = t
        U = np.column_stack([table[c] for c in fcols])
        empty = np.flatnonzero(~np.all(np.isfinite(U), axis=1))
        if empty.size:
            k = int(empty[0])
            raise InputError(
                f"{str(folder / TABLE)!r} has no actuator force at t = {float(t[k])!r} s (a sample flagged singular): "
                "the replay needs a force at every sample; drive it with --torques FILE"
            )
    forces = SampledForces(tf, U)
    passive = None if summary["inputs"].get("no_passive") else passive_elements(chain)
    if passive is not None and not (passive.tree or passive.cuts):
        passive = None
    loads_rec = summary["inputs"].get("loads")
    loads = () if loads_rec is None else read_loads(loads_rec["path"])
    drive = chain_drive(chain, unknown, q_ref[0], loads, passive)
    steps = step_counts(t, args.dt)
    span = float(t[-1] - t[0])
    with progress_bar("simulating", unit="s") as update:
        sim = simulate_chain(drive, forces, t, q_ref[0], v_ref[0], steps, progress=lambda d: update(d, 2 * span))
        # the same with twice the step, for Richardson's estimate (an even count: the last interval alone)
        coarse_t = t[::2] if t.size % 2 else np.append(t[::2], t[-1])
        coarse_steps = steps[::2] if t.size % 2 else np.append(steps[:-1:2], max(1, int(steps[-1]) // 2))
        coarse = simulate_chain(drive, forces, coarse_t, q_ref[0], v_ref[0], coarse_steps)
        update(2 * span, 2 * span)
    dev = np.array([pin.difference(model, q_ref[k], sim.q[k]) for k in range(t.size)])
    dev_ind = dev[:, ind]
    at_coarse = np.searchsorted(t, coarse_t)
    coarse_dev = np.array([pin.difference(model, sim.q[k], coarse.q[i]) for i, k in enumerate(at_coarse)])[:, ind]
    est = integration_estimate(coarse_dev)
    integ = np.column_stack([np.interp(t, coarse_t, est[:, i]) for i in range(ind.size)])
    interp = deviation_bound(drive, forces, t, q_ref, v_ref, ind)
    floor = roundoff_floor(sim.steps, x_ref[:, ind])
    bound = interp + integ + floor
    x_sim = x_ref + dev  # one-dof joints (continuous ones unwrapped as in the table); balls and free bodies below
    for j in range(1, model.njoints):
        if model.nvs[j] != 1:
            iv, nv = int(model.idx_vs[j]), int(model.nvs[j])
            x_sim[:, iv : iv + nv] = from_q(L, sim.q)[:, iv : iv + nv]
    names = list(motion.joints)
    cols: dict[str, np.ndarray] = {"t_s": t}
    cols.update({c: x_sim[:, n] for n, c in enumerate(qcols)})
    cols["loop_residual_m"] = sim.loop_residual
    cols["drift_before_projection_m"] = sim.drift
    for j, n in enumerate(names):
        cols[f"deviation_{n}"] = dev_ind[:, j]
    for j, n in enumerate(names):
        cols[f"bound_{n}"] = bound[:, j]
    absdev = np.abs(dev_ind)
    k, i = (int(x) for x in np.unravel_index(int(np.argmax(absdev)), absdev.shape))
    within = bool(np.all(absdev <= bound))
    kw, iw = (int(x) for x in np.unravel_index(int(np.argmax(absdev - bound)), absdev.shape))  # nearest the bound
    E = forces.error_bound()

    def r(x: float) -> float:
        return float(f"{float(x):.6g}")

    report = {
        "replay_of": str(folder.resolve()),
        "model": summary["inputs"]["model"]["path"],
        "samples": int(t.size),
        "t_span_s": [r(t[0]), r(t[-1])],
        "independent": names,
        "actuated": list(setup.actuated),
        "forces": {
            "source": source,
            "columns": fcols,
            "own": args.torques is None,
            "interpolation": INTERPOLATION,
            "max_interpolation_error": {c: r(np.max(E[:, j])) for j, c in enumerate(fcols)},
        },
        "integration": {
            "method": "classical Runge-Kutta 4 in the chart about each step's start; after each step q projected "
            "onto the closure (Newton, minimum-norm steps, 1e-13 m) and v M-orthogonally onto J v = 0",
            "steps": sim.steps,
            "step_s": [r(np.min(np.diff(t) / steps)), r(np.max(np.diff(t) / steps))],
            "max_loop_residual_m": r(np.max(sim.loop_residual)),
            "max_drift_before_projection_m": r(np.max(sim.drift)),
        },
        "deviation": {
            "max": r(absdev[k, i]),
            "joint": names[i],
            "t_s": r(t[k]),
            "bound_there": r(bound[k, i]),
            "from": {"force_interpolation": r(interp[k, i]), "integration": r(integ[k, i]), "roundoff": r(floor[i])},
            "nearest_its_bound": {
                "joint": names[iw],
                "t_s": r(t[kw]),
                "deviation": r(absdev[kw, iw]),
                "bound": r(bound[kw, iw]),
            },
            "largest_bound": r(np.max(bound)),
            "max_all_tree_coordinates": r(np.max(np.abs(dev))),
            "per_joint": {
                n: {
                    "max": r(np.max(absdev[:, j])),
                    "t_s": r(t[int(np.argmax(absdev[:, j]))]),
                    "max_bound": r(np.max(bound[:, j])),
                }
                for j, n in enumerate(names)
            },
            "unit": "rad or m (pinocchio.difference of simulated and prescribed)",
        },
        "within_bound": within,
        "bound_derivation": DERIVATION,
        "versions": {"pus3sp": __version__, "pinocchio": pin.__version__, "numpy": np.__version__},
    }
    fmt, fig, dpi = getattr(args, "format", "csv"), getattr(args, "figure_format", "png"), getattr(args, "dpi", 110)
    meta = _column_dictionary(cols, names)
    known = [SUMMARY, COLUMNS, *(f"simulation.{f}" for f in FORMATS), *(f"tracking.{f}" for f in FIGURE_FORMATS)]
    title = f"Replay of {folder.name}: " + (
        "the run's own forces" if args.torques is None else f"the forces of {Path(args.torques).name}"
    )
    with OutputFolder(args.out, known) as stage:
        data = table_bytes(cols, fmt, meta)
        (stage / f"simulation.{fmt}").write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
        dictionary = {n: {"unit": u, "frame": f, "meaning": m} for n, (u, f, m) in meta.items()}
        (stage / COLUMNS).write_text(json.dumps(dictionary, indent=2) + "\n", encoding="utf-8")
        (stage / SUMMARY).write_text(json.dumps(report, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        (stage / f"tracking.{fig}").write_bytes(
            _figure(t, x_ref[:, ind], x_sim[:, ind], dev_ind, bound, names, title, fig, dpi)
        )
    print(
        f"pus3sp simulate --replay: {sim.steps} RK4 steps; largest deviation {absdev[k, i]:.3e} (rad or m) of "
        f"{names[i]} at t = {t[k]:.6g} s, bound there {bound[k, i]:.3e} (force interpolation {interp[k, i]:.3e}, "
        f"integration {integ[k, i]:.3e}, round-off {floor[i]:.1e}); largest loop gap {np.max(sim.loop_residual):.2e} m"
    )
    print(f"wrote 4 files to {args.out} in {time.perf_counter() - start:.1f} s")
    if not within and args.torques is None:
        raise SimulationError(
            f"the run's own forces drive {names[iw]} {absdev[kw, iw]:.3e} away from the motion at t = {t[kw]:.6g} s, "
            f"beyond the bound {bound[kw, iw]:.3e} the force interpolation, the integration and round-off allow"
        )
    return 0
