"""The figures of a parameter sweep and of a design search, rendered to PNG bytes (matplotlib, Agg).

* ``sweep_peak_force.png``: the peak driving force over two chosen parameters (on a grid of more
  parameters, the lowest peak over the others at each point of the two);
* ``sweep_singularity_free.png``: where the designs are free of parallel singularities, where the
  motion crosses one, and where the design is infeasible;
* ``sweep_pareto.png``: peak driving force against the singularity margin ``min_dist_parallel_s``,
  with the Pareto front (lowest peak for a given margin);
* ``convergence.png`` (a design search): the objective of every candidate and the best feasible one
  by generation.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

if TYPE_CHECKING:
    import pyarrow as pa

SWEEP_FIGURES = ("sweep_peak_force.png", "sweep_singularity_free.png", "sweep_pareto.png")
CONVERGENCE = "convergence.png"
#: Points drawn at most in a scatter (a deterministic subset beyond; the figure says so).
MAX_POINTS = 200_000


def _png(fig: Figure, dpi: int = 110) -> bytes:
    try:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        return buf.getvalue()
    finally:
        plt.close(fig)


def _col(table: pa.Table, name: str) -> np.ndarray:
    """A column as float (null -> NaN, for plotting only)."""
    import pyarrow as pa

    column = table.column(name).cast(pa.float64()).fill_null(float("nan"))
    return np.asarray(column.to_numpy(), dtype=float)


def _subset(n: int) -> tuple[np.ndarray, str]:
    if n <= MAX_POINTS:
        return np.arange(n), ""
    idx = np.linspace(0, n - 1, MAX_POINTS).astype(int)
    return idx, f" (every {n / MAX_POINTS:.1f}th of {n} designs drawn)"


def pareto_front(peak: np.ndarray, margin: np.ndarray) -> np.ndarray:
    """Indices of the designs no other design beats (lower or equal peak and larger or equal margin,
    one of them strictly), sorted by margin; NaN entries are never on the front."""
    ok = np.flatnonzero(np.isfinite(peak) & np.isfinite(margin))
    order = ok[np.lexsort((peak[ok], -margin[ok]))]  # largest margin first, then lowest peak
    front, best = [], np.inf
    for k in order:
        if peak[k] < best:
            front.append(k)
            best = peak[k]
    return np.array(front[::-1], dtype=int)


def axis_label(name: str) -> str:
    """The label of a swept parameter's axis: its name and its SI unit, e.g. ``l1 [m]``."""
    from pus3sp.studies.sweep import parameter_unit

    return f"{name} [{parameter_unit(name)}]"


def sweep_figures(
    table: pa.Table, names: Sequence[str], axes: tuple[str, str] | None = None, *, grid: bool = True
) -> dict[str, Figure]:
    """The three sweep figures by file name; ``table`` has the parameters, ``feasible``, ``peak_Fd_N``,
    ``n_parallel`` and ``min_dist_parallel_s``. ``axes``: the two parameters drawn (default the first two)."""
    names = list(names)
    x_name, y_name = axes if axes is not None else (names[0], names[1] if len(names) > 1 else None)
    return {
        SWEEP_FIGURES[0]: _peak_figure(table, x_name, y_name, grid, len(names)),
        SWEEP_FIGURES[1]: _region_figure(table, x_name, y_name),
        SWEEP_FIGURES[2]: _pareto_figure(table),
    }


def render_sweep_figures(
    table: pa.Table, names: Sequence[str], axes: tuple[str, str] | None = None, *, grid: bool = True
) -> dict[str, bytes]:
    """:func:`sweep_figures` as PNG bytes."""
    return {name: _png(fig) for name, fig in sweep_figures(table, names, axes, grid=grid).items()}


def _peak_figure(table: pa.Table, x_name: str, y_name: str | None, grid: bool, n_params: int) -> Figure:
    x, peak = _col(table, x_name), _col(table, "peak_Fd_N")
    fig, ax = plt.subplots(figsize=(7, 5))
    others = n_params - (2 if y_name else 1)
    how = f"lowest over the other {others} parameter(s)" if others > 0 else ""
    if y_name is None:
        xs = np.unique(x)
        best = np.array([np.nanmin(peak[x == v]) if np.any(np.isfinite(peak[x == v])) else np.nan for v in xs])
        if grid and xs.size < 2000:
            ax.plot(xs, best, "o-", ms=3)
        else:
            idx, note = _subset(x.size)
            ax.scatter(x[idx], peak[idx], s=4, rasterized=True)
            how += note
        ax.set_xlabel(axis_label(x_name))
        ax.set_ylabel("peak |Fd| over the well-conditioned samples [N]")
    else:
        y = _col(table, y_name)
        xs, ys = np.unique(x), np.unique(y)
        mesh: Any
        if grid and xs.size * ys.size <= 4_000_000 and xs.size > 1 and ys.size > 1:
            z = np.full((ys.size, xs.size), np.nan)
            ix, iy = np.searchsorted(xs, x), np.searchsorted(ys, y)
            finite = np.isfinite(peak)
            np.fmin.at(z, (iy[finite], ix[finite]), peak[finite])
            mesh = ax.pcolormesh(xs, ys, np.ma.masked_invalid(z), shading="nearest", cmap="viridis")
        else:
            idx, note = _subset(x.size)
            mesh = ax.scatter(x[idx], y[idx], c=peak[idx], s=8, cmap="viridis", rasterized=True)
            how += note
        fig.colorbar(mesh, ax=ax, label="peak |Fd| [N]")
        ax.set_xlabel(axis_label(x_name))
        ax.set_ylabel(axis_label(y_name))
    ax.set_title("Peak driving force (well-conditioned samples)" + (f"\n{how}" if how else ""), fontsize=10)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def _region_figure(table: pa.Table, x_name: str, y_name: str | None) -> Figure:
    x = _col(table, x_name)
    y = _col(table, y_name) if y_name else np.zeros_like(x)
    feasible = _col(table, "feasible") == 1.0
    n_par = _col(table, "n_parallel")
    free = feasible & (n_par == 0)
    crosses = feasible & (n_par > 0)
    idx, note = _subset(x.size)
    fig, ax = plt.subplots(figsize=(7, 5))
    for mask, label, colour, marker in (
        (free, "no parallel singularity along the motion", "tab:green", "o"),
        (crosses, "crosses a parallel singularity", "tab:red", "x"),
        (~feasible, "infeasible (see the error column)", "0.6", "."),
    ):
        m = mask[idx]
        ax.scatter(
            x[idx][m], y[idx][m], s=14, c=colour, marker=marker, label=f"{label} ({int(mask.sum())})", rasterized=True
        )
    ax.set_xlabel(axis_label(x_name))
    if y_name:
        ax.set_ylabel(axis_label(y_name))
    else:
        ax.set_yticks([])
    ax.set_title("Singularity-free region" + note, fontsize=10)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def _pareto_figure(table: pa.Table) -> Figure:
    peak, margin = _col(table, "peak_Fd_N"), _col(table, "min_dist_parallel_s")
    front = pareto_front(peak, margin)
    idx, note = _subset(peak.size)
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.scatter(margin[idx], peak[idx], s=6, c="0.55", label="designs", rasterized=True)
    if front.size:
        ax.plot(margin[front], peak[front], "o-", c="tab:red", ms=4, label=f"Pareto front ({front.size})")
    if np.any(np.isfinite(margin) & (margin > 0)):
        ax.set_xscale("log")  # crossing designs sit below half a sample step, singularity-free ones at the full length
    ax.set_xlabel("min distance in time from the motion's samples to a parallel instant [s]")
    ax.set_ylabel("peak |Fd| over the well-conditioned samples [N]")
    ax.set_title("Peak force against singularity margin" + note, fontsize=10)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def render_convergence(history: dict[str, Any], objective: str) -> bytes:
    """The objective of every candidate by generation (feasible ones coloured) and the best feasible so far.

    ``history``: arrays ``generation`` (M,), ``objective`` (M,) (NaN where not computed), ``feasible`` (M,).
    """
    gen = np.asarray(history["generation"], dtype=int)
    obj = np.asarray(history["objective"], dtype=float)
    ok = np.asarray(history["feasible"], dtype=bool) & np.isfinite(obj)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.scatter(
        gen[~ok & np.isfinite(obj)],
        obj[~ok & np.isfinite(obj)],
        s=8,
        c="0.7",
        marker="x",
        label="candidates violating a constraint",
    )
    ax.scatter(gen[ok], obj[ok], s=8, c="tab:blue", alpha=0.5, label="feasible candidates")
    gens = np.unique(gen)
    best, so_far = [], np.inf
    for g in gens:
        sel = ok & (gen == g)
        if sel.any():
            so_far = min(so_far, float(np.min(obj[sel])))
        best.append(so_far)
    b = np.array(best)
    ax.step(gens[np.isfinite(b)], b[np.isfinite(b)], where="post", c="tab:red", label="best feasible so far")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("generation (0: the initial population)")
    ax.set_ylabel(f"{objective} [N]")
    ax.set_title("Design search: convergence", fontsize=10)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=3, frameon=False)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return _png(fig)
