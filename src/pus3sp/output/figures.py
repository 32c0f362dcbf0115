"""Every figure of the package, rendered to PNG bytes (matplotlib, Agg backend): the paper's Figs. 3-7
from a case-study run, and the tracking, regime and shock plots of a forward simulation.

Parallel-singularity bands are shaded, removable singular instants drawn as dotted lines. The y
axes are set from the 2nd-98th percentiles of each curve (padded), not auto-scaled to the spikes
next to the singularities; curves leaving the axes are clipped and the plot says so.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from pus3sp.dynamics.singularities import band_of
from pus3sp.model.slide_law import Regime, SlideLaw
from pus3sp.simulation.forward import SimulationEvent, SimulationResult
from pus3sp.studies.case_study import CaseStudyResult

FIGURES = {
    "fig3_driving_forces_config1.png": ("Fig. 3  Driving forces, configuration 1", 1, "Fd"),
    "fig4_driving_forces_config2.png": ("Fig. 4  Driving forces, configuration 2", 2, "Fd"),
    "fig5_platform_constraint_forces_config1.png": (
        "Fig. 5  Middle-leg force on the platform {Q}, configuration 1",
        1,
        "F4",
    ),
    "fig6_platform_constraint_forces_config2.png": (
        "Fig. 6  Middle-leg force on the platform {Q}, configuration 2",
        2,
        "F4",
    ),
    "fig7_external_and_spring_force_config2.png": (
        "Fig. 7  External force and spring force, configuration 2",
        2,
        "ext",
    ),
}


def _robust_limits(curves: list[np.ndarray]) -> tuple[float, float]:
    vals = np.concatenate([c[np.isfinite(c)] for c in curves])
    if vals.size == 0:  # nothing determined to draw (e.g. an indeterminate run)
        return -1.0, 1.0
    lo, hi = np.percentile(vals, [2.0, 98.0])
    pad = 0.25 * max(hi - lo, 1e-6 * max(abs(lo), abs(hi), 1.0))
    return float(lo - pad), float(hi + pad)


def _figure(result: CaseStudyResult, title: str, cfg: int, kind: str):
    f = result.forces
    sel = f.config == cfg
    t = f.t[sel]
    band = f.singular[sel] == "parallel"  # not drawn: the forces are unbounded there

    def masked(y: np.ndarray) -> np.ndarray:
        return np.where(band, np.nan, y)

    if kind == "Fd":
        curves = {f"$F_{{d{k + 1}}}$ (actuator on slider {k + 1}, +z$_O$)": masked(f.Fd[sel, k]) for k in range(3)}
    elif kind == "F4":
        curves = {f"$F_{a}$": masked(f.F4_Q[sel, k]) for k, a in enumerate("uvw")}
        curves["$F_{pre}$"] = np.full(t.shape, result.config.mechanism.F_pre)
    else:
        curves = {
            "$F_{ext}$ (along w at Q; < 0 presses towards S)": masked(f.F_ext[sel]),
            "$F_{spring}$ (on the platform, along +w)": f.F_spring[sel],
        }
    fig, ax = plt.subplots(figsize=(8.0, 4.5), dpi=110)
    for label, y in curves.items():
        style = {"color": "0.4", "ls": "--", "lw": 1.0} if label == "$F_{pre}$" else {"lw": 1.4}
        ax.plot(t, y, label=label, **style)
    ylo, yhi = _robust_limits(list(curves.values()))
    ax.set_ylim(ylo, yhi)
    clipped = any(np.nanmax(y) > yhi or np.nanmin(y) < ylo for y in curves.values())
    first_band = True
    for s in f.singularities:
        if s.config != cfg:
            continue
        if s.kind == "parallel":
            lo, hi = band_of(s, f.t, f.singular) or (s.t_s, s.t_s)
            pad = max(0.0, 0.004 * (t[-1] - t[0]) - 0.5 * (hi - lo))  # widened to be visible at this scale
            ax.axvspan(
                lo - pad,
                hi + pad,
                color="tab:red",
                alpha=0.18,
                label="parallel singularity: flagged band, not drawn" if first_band else None,
            )
            ax.axvline(s.t_s, color="tab:red", lw=0.8)
            first_band = False
        else:
            ax.axvline(s.t_s, color="0.3", ls=":", lw=1.0)
    if any(s.kind == "removable" and s.config == cfg for s in f.singularities):
        ax.plot([], [], color="0.3", ls=":", lw=1.0, label="removable singularity (continuous limit)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("force [N]" if kind != "F4" else "force of the middle leg on the platform, in {Q} [N]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    if clipped:
        ax.text(
            0.01, 0.02, "curves clipped near the singular bands", transform=ax.transAxes, fontsize=8, color="tab:red"
        )
    ax.legend(fontsize=8, loc="upper right", framealpha=0.85)
    fig.tight_layout()
    return fig


def _png(fig: Figure, dpi: int = 110) -> bytes:
    """The figure as PNG bytes; the figure is closed."""
    try:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        return buf.getvalue()
    finally:
        plt.close(fig)


def render_figures(result: CaseStudyResult) -> dict[str, bytes]:
    """The five figures as PNG bytes, by file name (nothing is written)."""
    out = {}
    for name, (title, cfg, kind) in FIGURES.items():
        if not np.any(result.forces.config == cfg):
            continue
        out[name] = _png(_figure(result, title, cfg, kind))
    return out


# --- forward simulation ----------------------------------------------------------------------


def render_tracking(cols: dict[str, np.ndarray], title: str) -> bytes:
    """d and the Euler angles against the reference, and the tracking errors."""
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
    return _png(fig)


def render_regime(cols: dict[str, np.ndarray], law: SlideLaw, events: Sequence[SimulationEvent], title: str) -> bytes:
    """The slide's regime, its force Fw against F_pre and F_max, and d, over time."""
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
    return _png(fig)


def render_shock(
    runs: Sequence[tuple[str, SimulationResult]], title: str, window: tuple[float, float] | None = None
) -> bytes:
    """Actuator forces, middle-leg force and spring energy of several shock runs.

    Left: the whole run (its peaks include the relock impact); right, when ``window`` is given: the
    pulse window [s] alone, on its own scale, where the two slides are compared under the load.
    """
    ncol = 1 if window is None else 2
    fig, axes = plt.subplots(3, ncol, figsize=(8 * ncol, 9), sharex="col", squeeze=False)
    for c in range(ncol):
        ax = axes[:, c]
        for label, sim in runs:
            sel = (
                np.ones(sim.t.shape, bool) if window is None or c == 0 else (sim.t >= window[0]) & (sim.t <= window[1])
            )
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
    return _png(fig)


# --- workspace maps ----------------------------------------------------------------------------------

WORKSPACE_AZIMUTHS_DEG = (0.0, 30.0, 60.0, 90.0)  # the legs repeat every 120 deg: these span the pattern


def _azimuth_slices(azimuth: np.ndarray) -> list[int]:
    return [
        int(np.argmin(np.abs(np.mod(azimuth - np.radians(a) + np.pi, 2 * np.pi) - np.pi)))
        for a in WORKSPACE_AZIMUTHS_DEG
    ]


def _motion_overlay(ax, motion_angles: np.ndarray | None, instants: np.ndarray | None) -> None:
    if motion_angles is not None:
        ax.plot(
            motion_angles[:, 2],
            motion_angles[:, 1],
            color="tab:blue",
            lw=0.9,
            alpha=0.8,
            label="the motion (projected: all azimuths)",
        )
    if instants is not None and len(instants):
        ax.plot(instants[:, 2], instants[:, 1], "x", color="tab:red", ms=8, mew=2, label="its parallel instants")


def render_workspace_singular(
    ws, j: int, motion_angles: np.ndarray | None = None, instants: np.ndarray | None = None
) -> bytes:
    """Slice j of a workspace map: log10 cond over (torsion, tilt) at four tilt azimuths, the singular surface
    (singularity = 0, black), unreachable poses (grey), and the motion with its parallel instants."""
    g, f = ws.grid, ws.fields
    fig, axes = plt.subplots(2, 2, figsize=(10, 8.5), dpi=110, sharex=True, sharey=True)
    tor, tilt = np.degrees(g.torsion_rad), np.degrees(g.tilt_rad)
    mesh = None
    for ax, a, az in zip(axes.flat, _azimuth_slices(g.azimuth_rad), WORKSPACE_AZIMUTHS_DEG):
        cond = np.log10(np.clip(f["cond"][j, a], 1.0, 1e6))
        mesh = ax.pcolormesh(
            tor, tilt, np.where(f["reachable"][j, a], cond, np.nan), cmap="viridis", vmin=1, vmax=6, shading="auto"
        )
        ax.contourf(tor, tilt, (~f["reachable"][j, a]).astype(float), levels=[0.5, 1.5], colors=["0.75"])
        s = f["singularity"][j, a]
        if np.nanmin(s) < 0 < np.nanmax(s):
            ax.contour(tor, tilt, s, levels=[0.0], colors="k", linewidths=1.4)
        overlay = None if motion_angles is None else np.degrees(motion_angles)
        _motion_overlay(ax, overlay, None if instants is None else np.degrees(instants))
        ax.set_title(f"tilt azimuth {az:.0f} deg", fontsize=9)
        ax.grid(True, alpha=0.25)
    for ax in axes[1]:
        ax.set_xlabel("torsion about w [deg]")
    for ax in axes[:, 0]:
        ax.set_ylabel("tilt of w from z_O [deg]")
    cfg = int(g.config[j])
    fig.suptitle(
        f"Singular surface (black: det W = 0) and log10 cond of the wrench matrix, configuration {cfg}, "
        f"d = {g.d_m[j]:.3g} m (grey: unreachable)",
        fontsize=10,
    )
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, shrink=0.8, label="log10 cond (1-norm)")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
    return _png(fig)


def render_workspace_lock_margin(
    ws, motion_angles: np.ndarray | None = None, instants: np.ndarray | None = None
) -> bytes:
    """The lock margin F_pre - Fw at rest under gravity (configuration 1) over (torsion, tilt) at four azimuths."""
    g, f = ws.grid, ws.fields
    j = int(np.flatnonzero(g.config == 1)[0])
    fig, axes = plt.subplots(2, 2, figsize=(10, 8.5), dpi=110, sharex=True, sharey=True)
    tor, tilt = np.degrees(g.torsion_rad), np.degrees(g.tilt_rad)
    lm = f["lock_margin_N"][j]
    finite = lm[np.isfinite(lm)]
    lim = float(np.percentile(np.abs(finite), 95)) if finite.size else 1.0
    mesh = None
    for ax, a, az in zip(axes.flat, _azimuth_slices(g.azimuth_rad), WORKSPACE_AZIMUTHS_DEG):
        mesh = ax.pcolormesh(tor, tilt, lm[a], cmap="RdBu", vmin=-lim, vmax=lim, shading="auto")
        if np.nanmin(lm[a]) < 0 < np.nanmax(lm[a]):
            ax.contour(tor, tilt, lm[a], levels=[0.0], colors="k", linewidths=1.2, linestyles="--")
        overlay = None if motion_angles is None else np.degrees(motion_angles)
        _motion_overlay(ax, overlay, None if instants is None else np.degrees(instants))
        ax.set_title(f"tilt azimuth {az:.0f} deg", fontsize=9)
        ax.grid(True, alpha=0.25)
    for ax in axes[1]:
        ax.set_xlabel("torsion about w [deg]")
    for ax in axes[:, 0]:
        ax.set_ylabel("tilt of w from z_O [deg]")
    fig.suptitle(
        "Lock margin F_pre - Fw at rest under gravity, configuration 1 (red < 0: the slide would unlock; "
        "dashed: margin 0)",
        fontsize=10,
    )
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, shrink=0.8, label="F_pre - Fw [N] (clipped at the 95th percentile)")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
    return _png(fig)
