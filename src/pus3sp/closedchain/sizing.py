"""What a motion asks of a closed chain's actuators: the case study's sizing keys, for any chain.

For each actuator (generalized force u [N m or N] along its joint, rate q' [rad/s or m/s]): the peak |u| and
its time, the RMS, the peak power |u q'| [W] and its time, the positive work int max(u q', 0) dt (what the
actuator must deliver) and the net work int u q' dt [J], by the trapezoidal rule over consecutive samples
that both carry forces; over every sample that carries forces (``all``) and over the well-conditioned ones
(``cond < Tolerances.well_conditioned_cond``), with the time from the peak to the nearest parallel instant.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pus3sp.closedchain.singular import SingularKind
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances


class _Running:
    """One actuator's sizing over one selection of samples, accumulated chunk by chunk in time order (the
    trapezoid across two chunks from the previous chunk's last sample)."""

    def __init__(self, unit: str) -> None:
        self.unit = unit
        self.samples, self.sum_sq, self.positive, self.net = 0, 0.0, 0.0, 0.0
        self.peak, self.t_peak, self.peak_power, self.t_peak_power = -1.0, 0.0, -1.0, 0.0
        self.last: tuple[float, float, bool] | None = None  # (t, power, used) of the last sample seen

    def add(self, t: np.ndarray, u: np.ndarray, power: np.ndarray, use: np.ndarray) -> None:
        if self.last is not None:  # the interval between the previous chunk's last sample and this one's first
            t, u, power = (
                np.concatenate([[self.last[0]], t]),
                np.concatenate([[0.0], u]),
                np.concatenate([[self.last[1]], power]),
            )
            use, first = np.concatenate([[self.last[2]], use]), 1
        else:
            first = 0
        if t.size:
            self.last = (float(t[-1]), float(power[-1]), bool(use[-1]))
        both = use[:-1] & use[1:]
        dt = np.diff(t)[both]
        p0, p1 = power[:-1][both], power[1:][both]
        self.positive += float(np.sum(0.5 * (np.maximum(p0, 0.0) + np.maximum(p1, 0.0)) * dt))
        self.net += float(np.sum(0.5 * (p0 + p1) * dt))
        use = use.copy()
        use[:first] = False  # the previous chunk's sample is counted there
        if not use.any():
            return
        idx = np.flatnonzero(use)
        k = int(idx[np.argmax(np.abs(u[use]))])
        j = int(idx[np.argmax(np.abs(power[use]))])
        self.samples += int(use.sum())
        self.sum_sq += float(np.sum(u[use] ** 2))
        if abs(u[k]) > self.peak:  # the first of equal peaks, as argmax over all samples
            self.peak, self.t_peak = float(abs(u[k])), float(t[k])
        if abs(power[j]) > self.peak_power:
            self.peak_power, self.t_peak_power = float(abs(power[j])), float(t[j])

    def result(self, parallel: list[float]) -> dict[str, Any]:
        if not self.samples:
            return {"samples": 0}
        unit = self.unit
        return {
            "samples": self.samples,
            f"peak_abs_{unit}": self.peak,
            "t_peak_s": self.t_peak,
            "time_to_nearest_parallel_instant_s": float(min(abs(self.t_peak - ts) for ts in parallel))
            if parallel
            else None,
            f"rms_{unit}": float(np.sqrt(self.sum_sq / self.samples)),
            "peak_power_W": self.peak_power,
            "t_peak_power_s": self.t_peak_power,
            "positive_work_J": self.positive,
            "net_work_J": self.net,
        }


class SizingAccumulator:
    """:func:`actuator_sizing` over the chunks of one run (e.g.
    :func:`~pus3sp.closedchain.chunks.inverse_dynamics_in_chunks`), in one pass: ``add`` each chunk's
    :class:`~pus3sp.closedchain.forces.ChainForces` in time order, then ``result``. It holds a few numbers per
    actuator, never a sample."""

    def __init__(self, tol: Tolerances = DEFAULT_TOLERANCES) -> None:
        self.tol = tol
        self._stats: dict[str, tuple[int, _Running, _Running]] = {}
        self._parallel: list[float] = []

    def add(self, forces: Any) -> None:
        states = forces.states
        chain = states.chain
        model = chain.model
        if not self._stats:
            for name in forces.unknown:
                if model.existJointName(name):  # a one-dof joint: a prismatic one carries a force
                    prismatic = (
                        model.joints[model.getJointId(name)]
                        .shortname()
                        .startswith(("JointModelP", "JointModelPrismatic"))
                    )
                else:  # a ball's or free body's coordinate: a free body's origin carries a force
                    prismatic = name.rpartition("_")[2] in ("x", "y", "z")
                unit = "N" if prismatic else "Nm"
                self._stats[name] = (chain.v_index(name), _Running(unit), _Running(unit))
        t = states.t
        has = np.all(np.isfinite(forces.u), axis=1)
        calm = has & (forces.singular == "") & (forces.cond < self.tol.well_conditioned_cond)
        self._parallel += [s.t_s for s in forces.singularities if s.kind is SingularKind.PARALLEL]
        for i, (iv, every, well) in enumerate(self._stats.values()):
            u = np.where(has, forces.u[:, i], 0.0)
            power = u * states.v[:, iv]
            every.add(t, u, power, has)
            well.add(t, u, power, calm)

    def result(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "note": "peaks and RMS over the samples that carry forces ('all') and over the well-conditioned ones; "
            "a peak close to a parallel singular instant is made by the singularity, not by the motion",
            "well_conditioned_cond_threshold": self.tol.well_conditioned_cond,
        }
        for name, (_, every, well) in self._stats.items():
            out[name] = {"all": every.result(self._parallel), "well_conditioned": well.result(self._parallel)}
        return out


def actuator_sizing(forces: Any, tol: Tolerances = DEFAULT_TOLERANCES) -> dict[str, Any]:
    """The sizing of every actuator of a :class:`~pus3sp.closedchain.forces.ChainForces` (module docstring)."""
    acc = SizingAccumulator(tol)
    acc.add(forces)
    return acc.result()


def sizing_cell(entry: dict[str, Any], key: str, unit: str, at: str | None = None, digits: int = 4) -> str:
    """One printed cell of a sizing table: ``entry[key]`` with ``digits`` significant digits and its unit, and
    the time ``entry[at]`` it occurs at; ``n/a`` where the entry has no sample or no such value."""
    if entry.get("samples", 0) == 0 or entry.get(key) is None:
        return "n/a"
    text = f"{entry[key]:.{digits}g} {unit}"
    if at is not None:
        text += f" @ {entry[at]:.{digits}g} s"
    return text


def _nearest_cell(entry: dict[str, Any], digits: int) -> str:
    """The time from the peak to the nearest parallel instant, or that the motion has none."""
    key = "time_to_nearest_parallel_instant_s"
    if entry.get("samples", 0) and entry.get(key) is None:
        return "no parallel instant"
    return sizing_cell(entry, key, "s", digits=digits)


def sizing_rows(sizing: dict[str, Any], digits: int = 6) -> list[tuple[str, str, str]]:
    """The sizing of :func:`actuator_sizing` as printable rows (quantity, all samples with forces,
    well-conditioned samples), per actuator: peak |u| and its time, RMS, peak power and its time, positive
    and net work, and the time from the peak to the nearest parallel instant."""
    rows: list[tuple[str, str, str]] = []
    for name, entry in sizing.items():
        if not isinstance(entry, dict) or "all" not in entry:
            continue
        every, calm = entry["all"], entry["well_conditioned"]
        unit = "N" if any(k == "peak_abs_N" for k in (*every, *calm)) else "Nm"
        shown = "N" if unit == "N" else "N m"

        for label, key, u, at in (
            (f"peak |tau_{name}|", f"peak_abs_{unit}", shown, "t_peak_s"),
            (f"RMS tau_{name}", f"rms_{unit}", shown, None),
            (f"peak power {name}", "peak_power_W", "W", "t_peak_power_s"),
            (f"positive work {name}", "positive_work_J", "J", None),
            (f"net work {name}", "net_work_J", "J", None),
        ):
            rows.append((label, sizing_cell(every, key, u, at, digits), sizing_cell(calm, key, u, at, digits)))
        rows.append((f"peak to parallel instant {name}", _nearest_cell(every, digits), _nearest_cell(calm, digits)))
    return rows
