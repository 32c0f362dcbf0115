"""Tables, event lists and plots of a simulation, written atomically.

Every file is written to a temporary file in the target folder, then moved into place with
``os.replace``, so a reader never sees a half-written file.

Euler angles (Z-Y-Z, R = Rz(phi1) Ry(phi2) Rz(phi3)) are taken from the simulated platform
rotation. The branch (phi2 of either sign) and the multiple of 2 pi are picked closest to a hint:
the reference at the first sample, then a linear extrapolation of the two previous samples.
Where |sin phi2| < 1e-7 only phi1 + phi3 is defined. There phi1 is taken from the extrapolation
and phi3 carries the rest. ``rot_err_rad`` is the angle of R_ref^T R, which has no such
convention.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from pus3sp.dynamics.kinematics import euler_zyz_from_rotation
from pus3sp.model.mechanism import Mechanism
from pus3sp.model.slide_law import Regime, SlideLaw
from pus3sp.motion.samples import PlatformMotion, rotation_zyz
from pus3sp.output.atomic import prepare_output_dir, write_atomic, write_text_atomic
from pus3sp.simulation.forward import SimulationEvent, SimulationResult

DEGENERATE_S2 = 1e-7


def atomic_write_bytes(path: Path, data: bytes) -> None:
    write_atomic(path, lambda p: p.write_bytes(data))


def atomic_write_text(path: Path, text: str) -> None:
    write_text_atomic(path, text)



def _wrap_near(angle: float, hint: float) -> float:
    return angle + 2.0 * np.pi * np.round((hint - angle) / (2.0 * np.pi))


def euler_zyz_near(R: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """Z-Y-Z angles of R on the branch closest to ``hint`` (3,) [rad] (see the module docstring)."""
    s2 = float(np.hypot(R[0, 2], R[1, 2]))
    if s2 < DEGENERATE_S2:
        total = np.arctan2(R[1, 0], R[0, 0]) if R[2, 2] > 0 else np.arctan2(R[1, 0], -R[0, 0])
        phi2 = 0.0 if R[2, 2] > 0 else np.pi
        phi1 = hint[0]
        phi3 = total - phi1 if R[2, 2] > 0 else phi1 - total
        return np.array([phi1, _wrap_near(phi2, hint[1]), _wrap_near(phi3, hint[2])])
    a = euler_zyz_from_rotation(R)  # the phi2 > 0 branch; its twin (phi1 + pi, -phi2, phi3 + pi) is b
    b = np.array([a[0] + np.pi, -a[1], a[2] + np.pi])
    best = None
    for cand in (a, b):
        c = np.array([_wrap_near(x, h) for x, h in zip(cand, hint)])
        dist = float(np.sum((c - hint) ** 2))
        if best is None or dist < best[0]:
            best = (dist, c)
    assert best is not None
    return best[1]


def platform_rotations(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """Platform rotation ({Q} to {O}) at each row of q, shape (N, 3, 3)."""
    model = mech.chain.model
    data = model.createData()
    out = np.empty((q.shape[0], 3, 3))
    for n in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[n])
        out[n] = data.oMf[mech.platform_frame].rotation
    return out


def euler_series(t: np.ndarray, R: np.ndarray, phi_ref0: np.ndarray) -> np.ndarray:
    """Continuous Z-Y-Z angles along a rotation series R (N, 3, 3) at times t (N,), shape (N, 3) [rad].

    The hint for sample n extrapolates linearly in time from the last two samples at distinct
    times (repeated times, at events, reuse the previous value).
    """
    out = np.empty((R.shape[0], 3))
    for n in range(R.shape[0]):
        hint = phi_ref0 if n == 0 else out[n - 1]
        if n >= 2 and t[n] > t[n - 1]:
            k = n - 2
            while k >= 0 and t[k] >= t[n - 1]:
                k -= 1
            if k >= 0:
                hint = out[n - 1] + (out[n - 1] - out[k]) * (t[n] - t[n - 1]) / (t[n - 1] - t[k])
        out[n] = euler_zyz_near(R[n], hint)
    return out


def rotation_error(R: np.ndarray, R_ref: np.ndarray) -> np.ndarray:
    """Angle of R_ref^T R per sample [rad], shape (N,).

    Uses |R - R_ref|_F = 2 sqrt(2) sin(angle / 2), which stays accurate for small angles
    (arccos of the trace loses half the digits there).
    """
    fro = np.linalg.norm(R - R_ref, axis=(1, 2))
    return 2.0 * np.arcsin(np.clip(fro / (2.0 * np.sqrt(2.0)), 0.0, 1.0))


def simulation_table(mech: Mechanism, sim: SimulationResult, ref: PlatformMotion) -> dict[str, np.ndarray]:
    """Columns of ``simulation.csv`` (SI, names carry unit and frame)."""
    R = platform_rotations(mech, sim.q)
    R_ref = rotation_zyz(ref.phi)
    phi = euler_series(sim.t, R, ref.phi[0])
    cols: dict[str, np.ndarray] = {
        "t_s": sim.t, "config": sim.config, "regime": sim.regime, "d_m": sim.d, "d_ref_m": ref.d,
    }
    for i in range(3):
        cols[f"phi{i + 1}_rad"] = phi[:, i]
    for i in range(3):
        cols[f"phi{i + 1}_ref_rad"] = ref.phi[:, i]
    cols["rot_err_rad"] = rotation_error(R, R_ref)
    cols["loop_residual_m"] = sim.loop_residual
    cols["loop_velocity_residual_m_s"] = sim.loop_velocity_residual
    cols["drift_before_projection_m"] = sim.drift_before_projection
    for i in range(3):
        cols[f"Fd{i + 1}_N"] = sim.Fd[:, i]
    cols["F_ext_N"] = sim.F_ext
    cols["Fw_N_Q"] = sim.Fw
    lam = sim.lam.reshape(-1, 3, 3)
    for k in range(3):
        cols[f"loop{k + 1}_force_N"] = np.linalg.norm(lam[:, k], axis=1)
    for key in ("E_kin", "E_pot", "E_spring", "W_act", "W_ext", "W_spring", "E_impact", "energy_residual"):
        cols[f"{key}_J"] = getattr(sim, key)
    return cols


def table_csv(cols: dict[str, np.ndarray]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = list(cols)
    w.writerow(names)
    n = len(next(iter(cols.values())))
    for k in range(n):
        row = []
        for name in names:
            val = cols[name][k]
            row.append(val if isinstance(val, str) else (repr(int(val)) if np.issubdtype(type(val), np.integer)
                                                        else f"{float(val):.12g}"))
        w.writerow(row)
    return buf.getvalue()


def events_json(events: Sequence[SimulationEvent]) -> str:
    return json.dumps({"events": [e.as_dict() for e in events]}, indent=2) + "\n"


def _save_figure(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(path, buf.getvalue())


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_tracking(cols: dict[str, np.ndarray], path: Path, title: str) -> None:
    """d and the Euler angles against the reference, and the tracking errors."""
    plt = _pyplot()
    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    t = cols["t_s"]
    ax[0].plot(t, cols["d_m"], label="d (simulated)")
    ax[0].plot(t, cols["d_ref_m"], "--", label="d_ref")
    ax[0].set_ylabel("d [m]")
    ax[0].legend()
    for i in range(3):
        ax[1].plot(t, cols[f"phi{i + 1}_rad"], label=f"phi{i + 1}")
        ax[1].plot(t, cols[f"phi{i + 1}_ref_rad"], "k--", lw=0.8)
    ax[1].set_ylabel("Z-Y-Z angles [rad] (dashed: ref)")
    ax[1].legend()
    floor = 1e-16
    ax[2].semilogy(t, np.abs(cols["d_m"] - cols["d_ref_m"]) + floor, label="|d - d_ref| [m]")
    ax[2].semilogy(t, cols["rot_err_rad"] + floor, label="rotation error [rad]")
    ax[2].semilogy(t, cols["loop_residual_m"] + floor, label="loop residual [m]")
    ax[2].set_xlabel("t [s]")
    ax[2].legend()
    fig.suptitle(title)
    fig.tight_layout()
    _save_figure(fig, path)
    plt.close(fig)


def plot_regime(cols: dict[str, np.ndarray], law: SlideLaw, events: Sequence[SimulationEvent], path: Path,
                title: str) -> None:
    """The slide's regime, its force Fw against F_pre and F_max, and d, over time."""
    plt = _pyplot()
    order = [Regime.LOCKED.value, Regime.SPRING.value, Regime.END_STOP.value]
    t = cols["t_s"]
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].step(t, [order.index(r) for r in cols["regime"]], where="post")
    ax[0].set_yticks(range(3), order)
    ax[0].set_ylabel("regime")
    ax[1].plot(t, cols["Fw_N_Q"], label="Fw (middle leg on platform, +w; at an event: the force that triggers it)")
    ax[1].axhline(law.F_pre, color="g", ls="--", label="F_pre")
    ax[1].axhline(law.F_max, color="r", ls="--", label="F_max")
    ax[1].set_ylabel("force [N]")
    ax[1].legend()
    ax[2].plot(t, cols["d_m"], label="d")
    ax[2].axhline(law.d0, color="g", ls="--", label="d0")
    ax[2].axhline(law.d_end_stop, color="r", ls="--", label="d_end_stop")
    ax[2].set_ylabel("d [m]")
    ax[2].set_xlabel("t [s]")
    ax[2].legend()
    for e in events:
        for a in ax:
            a.axvline(e.t_s, color="0.6", lw=0.8)
        ax[0].annotate(e.kind, (e.t_s, 2.2), fontsize=8, rotation=90, va="top")
    fig.suptitle(title)
    fig.tight_layout()
    _save_figure(fig, path)
    plt.close(fig)


def plot_shock(runs: Sequence[tuple[str, SimulationResult]], path: Path, title: str,
               window: tuple[float, float] | None = None) -> None:
    """Actuator forces, middle-leg force and spring energy of several shock runs.

    Left: the whole run (its peaks include the relock impact); right, when ``window`` is given: the
    pulse window [s] alone, on its own scale, where the two slides are compared under the load.
    """
    plt = _pyplot()
    ncol = 1 if window is None else 2
    fig, axes = plt.subplots(3, ncol, figsize=(8 * ncol, 9), sharex="col", squeeze=False)
    for c in range(ncol):
        ax = axes[:, c]
        for label, sim in runs:
            sel = np.ones(sim.t.shape, bool) if c == 0 else (sim.t >= window[0]) & (sim.t <= window[1])
            ax[0].plot(sim.t[sel], np.max(np.abs(sim.Fd[sel]), axis=1), label=f"{label}: max_i |Fd_i|")
            ax[1].plot(sim.t[sel], sim.Fw[sel], label=f"{label}: Fw (middle leg on platform, +w)")
            ax[2].plot(sim.t[sel], sim.E_spring[sel], label=f"{label}: spring energy")
        ax[0].set_ylabel("driving force [N]")
        ax[1].set_ylabel("middle-leg force [N]")
        ax[2].set_ylabel("spring energy [J]")
        ax[2].set_xlabel("t [s]")
        ax[0].set_title("whole run (incl. the relock impact)" if c == 0 else "pulse window", fontsize=10)
        for a in ax:
            a.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    _save_figure(fig, path)
    plt.close(fig)


def write_all(files: dict[str, Callable[[Path], None]], out: Path) -> list[Path]:
    """Call each writer with its path inside ``out``; returns the paths written."""
    prepare_output_dir(out)
    done = []
    for name, writer in files.items():
        writer(out / name)
        done.append(out / name)
    return done
