"""The paper's Figs. 3-7 from a case-study run, as PNG files (matplotlib, Agg backend).

Parallel-singularity bands are shaded, removable singular instants drawn as dotted lines. The y
axes are set from the 2nd-98th percentiles of each curve (padded), not auto-scaled to the spikes
next to the singularities; curves leaving the axes are clipped and the plot says so.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pus3sp.dynamics.singularities import band_of
from pus3sp.studies.case_study import CaseStudyResult

FIGURES = {
    "fig3_driving_forces_config1.png": ("Fig. 3  Driving forces, configuration 1", 1, "Fd"),
    "fig4_driving_forces_config2.png": ("Fig. 4  Driving forces, configuration 2", 2, "Fd"),
    "fig5_platform_constraint_forces_config1.png": ("Fig. 5  Middle-leg force on the platform {Q}, configuration 1",
                                                    1, "F4"),
    "fig6_platform_constraint_forces_config2.png": ("Fig. 6  Middle-leg force on the platform {Q}, configuration 2",
                                                    2, "F4"),
    "fig7_external_and_spring_force_config2.png": ("Fig. 7  External force and spring force, configuration 2",
                                                   2, "ext"),
}


def _robust_limits(curves: list[np.ndarray]) -> tuple[float, float]:
    vals = np.concatenate([c[np.isfinite(c)] for c in curves])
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
        curves = {"$F_{ext}$ (along w at Q; < 0 presses towards S)": masked(f.F_ext[sel]),
                  "$F_{spring}$ (on the platform, along +w)": f.F_spring[sel]}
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
            ax.axvspan(lo - pad, hi + pad, color="tab:red", alpha=0.18,
                       label="parallel singularity: flagged band, not drawn" if first_band else None)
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
        ax.text(0.01, 0.02, "curves clipped near the singular bands", transform=ax.transAxes, fontsize=8,
                color="tab:red")
    ax.legend(fontsize=8, loc="upper right", framealpha=0.85)
    fig.tight_layout()
    return fig


def render_figures(result: CaseStudyResult) -> dict[str, bytes]:
    """The five figures as PNG bytes, by file name (nothing is written)."""
    out = {}
    for name, (title, cfg, kind) in FIGURES.items():
        if not np.any(result.forces.config == cfg):
            continue
        fig = _figure(result, title, cfg, kind)
        try:
            buf = io.BytesIO()
            fig.savefig(buf, format="png")
            out[name] = buf.getvalue()
        finally:
            plt.close(fig)
    return out
