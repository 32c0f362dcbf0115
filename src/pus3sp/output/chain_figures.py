"""The figures of a ``pus3sp closed-chain`` run: actuator forces, cut forces and the conditioning against time,
the singular instants marked (a parallel instant's flagged band shaded, never narrower than 0.5 % of the
time axis so that it shows at any sampling; a removable instant dotted)."""

from __future__ import annotations

from typing import Any

import numpy as np

from pus3sp.output.figures import encode, legend_outside, new_figure

CHAIN_FIGURES = ("actuator_forces.png", "cut_forces.png", "conditioning.png")
MIN_BAND_FRACTION = 0.005
#: Past the colour cycle's ten colours, lines are told apart by their style (Cassie has 12 actuators).
LINE_STYLES = ("-", "--", ":", "-.")


def line_style(i: int) -> str:
    """The style of the i-th line of a plot: solid for the first ten colours, then dashed, dotted, ..."""
    return LINE_STYLES[(i // 10) % len(LINE_STYLES)]


def _mark_instants(ax: Any, forces: Any) -> None:
    t = forces.t
    span = float(t[-1] - t[0]) if t.size > 1 else 1.0
    for k, s in enumerate(forces.singularities):
        kind = s.kind.value
        if kind == "removable":
            ax.axvline(s.t_s, color="0.3", linestyle=":", linewidth=1.2, label="removable instant" if k == 0 else None)
            continue
        lo, hi = s.band_s if s.band_s is not None else (s.t_s, s.t_s)
        half = max(0.5 * (hi - lo), 0.5 * MIN_BAND_FRACTION * span)
        mid = 0.5 * (lo + hi)
        ax.axvspan(mid - half, mid + half, color="tab:red", alpha=0.25, label=f"{kind} instant" if k == 0 else None)


def chain_figures(forces: Any, dpi: int = 110) -> dict[str, bytes]:
    """The run's figures (file name -> PNG bytes) from a :class:`~pus3sp.closedchain.forces.ChainForces`."""
    t = forces.t
    out: dict[str, bytes] = {}
    fig, axes = new_figure()
    ax = axes[0, 0]
    for i, name in enumerate(forces.unknown):
        ax.plot(t, forces.u[:, i], linewidth=1.0, linestyle=line_style(i), label=f"tau_{name}")
    _mark_instants(ax, forces)
    ax.set(
        xlabel="t [s]",
        ylabel="generalized force [N m or N]",
        title="Actuator forces (along each joint's axis, on its child)",
    )
    ax.grid(True, alpha=0.3)
    legend_outside(ax)
    out["actuator_forces.png"] = encode(fig, "png", dpi)
    fig, axes = new_figure()
    ax = axes[0, 0]
    for i, lj in enumerate(forces.states.chain.loops):
        w = forces.loop_wrench(lj.name, on="link2")[:, :3]
        norm = np.linalg.norm(np.nan_to_num(w), axis=1)
        ax.plot(t, norm, linewidth=1.0, linestyle=line_style(i), label=f"|{lj.name}| force")
    _mark_instants(ax, forces)
    ax.set(xlabel="t [s]", ylabel="[N]", title="Cut forces: magnitude of link1's force on link2 (determined part)")
    ax.grid(True, alpha=0.3)
    legend_outside(ax)
    out["cut_forces.png"] = encode(fig, "png", dpi)
    fig, axes = new_figure()
    ax = axes[0, 0]
    cond = np.where(np.isfinite(forces.cond), forces.cond, np.nan)
    ax.semilogy(t, cond, linewidth=1.0, label="cond")
    _mark_instants(ax, forces)
    ax.set(xlabel="t [s]", ylabel="condition number [-]", title="Conditioning of the force problem")
    ax.grid(True, which="both", alpha=0.3)
    legend_outside(ax)
    out["conditioning.png"] = encode(fig, "png", dpi)
    return out
