"""The figures of a ``pus3sp closed-chain`` run: actuator forces, cut forces and the conditioning against time,
the singular instants marked (a parallel instant's flagged band shaded, never narrower than 0.5 % of the
time axis so that it shows at any sampling; a removable instant dotted). A streamed run draws them from a
decimated copy held in bounded memory (:class:`DecimatedSeries`: each bucket of samples keeps its first and
last sample and every series' smallest and largest, so that the curves' envelopes are those of all samples)."""

from __future__ import annotations

from dataclasses import dataclass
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


#: Buckets a streamed run's figures keep (a figure is about 700 pixels wide).
FIGURE_BUCKETS = 2000


@dataclass(frozen=True)
class FigureSeries:
    """What the figures draw: the times (M,) [s], the actuators' names and forces (M, na) [N m or N], each cut's
    force magnitude (M,) [N] (link1's on link2, its determined part), the conditioning (M,) and the run's singular
    instants (:class:`~pus3sp.closedchain.singular.ChainSingularity`)."""

    t: np.ndarray
    unknown: tuple[str, ...]
    u: np.ndarray
    cut_force: dict[str, np.ndarray]
    cond: np.ndarray
    singularities: tuple[Any, ...]


def figure_series(forces: Any) -> FigureSeries:
    """The series of a :class:`~pus3sp.closedchain.forces.ChainForces`, every sample."""
    cut = {
        lj.name: np.linalg.norm(np.nan_to_num(forces.loop_wrench(lj.name, on="link2")[:, :3]), axis=1)
        for lj in forces.states.chain.loops
    }
    return FigureSeries(forces.t, tuple(forces.unknown), forces.u, cut, forces.cond, tuple(forces.singularities))


class DecimatedSeries:
    """The figures' series of a run of ``n_samples`` samples, gathered chunk by chunk (in time order) in
    bounded memory: each bucket of ceil(n_samples / FIGURE_BUCKETS) samples keeps its first and last sample,
    the smallest and largest of every series and its first sample without a value (a gap in the curve)."""

    def __init__(self, n_samples: int, buckets: int = FIGURE_BUCKETS) -> None:
        self.size = max(1, -(-int(n_samples) // buckets))
        self.parts: list[FigureSeries] = []
        self.instants: list[Any] = []

    def add(self, forces: Any) -> None:
        full = figure_series(forces)
        self.instants += list(full.singularities)
        series = [full.u[:, i] for i in range(full.u.shape[1])] + [*full.cut_force.values(), full.cond]
        keep = _bucket_extremes(full.t.size, self.size, series)
        self.parts.append(
            FigureSeries(
                full.t[keep],
                full.unknown,
                full.u[keep],
                {k: v[keep] for k, v in full.cut_force.items()},
                full.cond[keep],
                (),
            )
        )

    def series(self) -> FigureSeries:
        first = self.parts[0]
        return FigureSeries(
            np.concatenate([p.t for p in self.parts]),
            first.unknown,
            np.concatenate([p.u for p in self.parts]),
            {k: np.concatenate([p.cut_force[k] for p in self.parts]) for k in first.cut_force},
            np.concatenate([p.cond for p in self.parts]),
            tuple(self.instants),
        )


def _bucket_extremes(n: int, size: int, series: list[np.ndarray]) -> np.ndarray:
    """The sorted sample indices (of n) each bucket of ``size`` keeps (see :class:`DecimatedSeries`)."""
    starts = np.arange(0, n, size)
    keep = [starts, np.minimum(starts + size, n) - 1]
    pad = -(-n // size) * size
    for x in series:
        y = np.full(pad, np.nan)
        y[:n] = x
        rows = y.reshape(-1, size)
        finite = np.isfinite(rows)
        some = finite.any(axis=1)
        low = np.where(finite, rows, np.inf).argmin(axis=1)
        high = np.where(finite, rows, -np.inf).argmax(axis=1)
        gap = (~finite).argmax(axis=1)  # the first sample without a value (or the padding after the last)
        has_gap = (~finite).any(axis=1) & (starts + gap < n)
        keep += [(starts + low)[some], (starts + high)[some], (starts + gap)[has_gap]]
    return np.unique(np.concatenate(keep))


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
    """The run's figures (file name -> PNG bytes) from a :class:`~pus3sp.closedchain.forces.ChainForces`, or
    from a :class:`FigureSeries`."""
    if not isinstance(forces, FigureSeries):
        forces = figure_series(forces)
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
    for i, (name, magnitude) in enumerate(forces.cut_force.items()):
        ax.plot(t, magnitude, linewidth=1.0, linestyle=line_style(i), label=f"|{name}| force")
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
