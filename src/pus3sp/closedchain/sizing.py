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


def _stats(
    t: np.ndarray, u: np.ndarray, power: np.ndarray, use: np.ndarray, unit: str, parallel: list[float]
) -> dict[str, Any]:
    if not use.any():
        return {"samples": 0}
    idx = np.flatnonzero(use)
    k = int(idx[np.argmax(np.abs(u[use]))])
    j = int(idx[np.argmax(np.abs(power[use]))])
    both = use[:-1] & use[1:]
    dt = np.diff(t)[both]
    p0, p1 = power[:-1][both], power[1:][both]
    return {
        "samples": int(use.sum()),
        f"peak_abs_{unit}": float(abs(u[k])),
        "t_peak_s": float(t[k]),
        "time_to_nearest_parallel_instant_s": float(min(abs(t[k] - ts) for ts in parallel)) if parallel else None,
        f"rms_{unit}": float(np.sqrt(np.mean(u[use] ** 2))),
        "peak_power_W": float(abs(power[j])),
        "t_peak_power_s": float(t[j]),
        "positive_work_J": float(np.sum(0.5 * (np.maximum(p0, 0.0) + np.maximum(p1, 0.0)) * dt)),
        "net_work_J": float(np.sum(0.5 * (p0 + p1) * dt)),
    }


def actuator_sizing(forces: Any, tol: Tolerances = DEFAULT_TOLERANCES) -> dict[str, Any]:
    """The sizing of every actuator of a :class:`~pus3sp.closedchain.forces.ChainForces` (module docstring)."""
    states = forces.states
    chain = states.chain
    model = chain.model
    t = states.t
    has = np.all(np.isfinite(forces.u), axis=1)
    calm = has & (forces.singular == "") & (forces.cond < tol.well_conditioned_cond)
    parallel = [s.t_s for s in forces.singularities if s.kind is SingularKind.PARALLEL]
    out: dict[str, Any] = {
        "note": "peaks and RMS over the samples that carry forces ('all') and over the well-conditioned ones; "
        "a peak close to a parallel singular instant is made by the singularity, not by the motion",
        "well_conditioned_cond_threshold": tol.well_conditioned_cond,
    }
    for i, name in enumerate(forces.unknown):
        iv = chain.v_index(name)
        if model.existJointName(name):  # a one-dof joint: a prismatic one carries a force
            prismatic = (
                model.joints[model.getJointId(name)].shortname().startswith(("JointModelP", "JointModelPrismatic"))
            )
        else:  # a ball's or free body's coordinate: a free body's origin carries a force
            prismatic = name.rpartition("_")[2] in ("x", "y", "z")
        unit = "N" if prismatic else "Nm"
        u = np.where(has, forces.u[:, i], 0.0)
        power = u * states.v[:, iv]
        out[name] = {
            "all": _stats(t, u, power, has, unit, parallel),
            "well_conditioned": _stats(t, u, power, calm, unit, parallel),
        }
    return out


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
