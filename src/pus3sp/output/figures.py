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
