"""Actuator sizing: what the motion asks of the three actuators and of the slide's lock.

For each actuator i (force Fd_i of actuator i on slider i along +z_O [N], slider velocity p_i' [m/s]):
the peak |Fd_i| and its time, the RMS force, the peak mechanical power |P_i| = |Fd_i p_i'| [W] and its
time, and the work: the positive work int max(P_i, 0) dt (what the actuator must deliver) and the net work
int P_i dt [J], by the trapezoidal rule over consecutive samples that both carry forces. Each is given
over all samples that carry forces and over the well-conditioned ones
(:meth:`~pus3sp.dynamics.results.ForceTrajectory.well_conditioned`), with the time from the peak to
the nearest parallel singular instant, so that a peak made by a singularity cannot be read as a sizing
number. For the lock (configuration 1): the peak locking force Fw [N] against the preload F_pre and the
margin F_pre - Fw (negative: the slide would unlock).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pus3sp.closedchain.singular import SingularKind
from pus3sp.closedchain.sizing import sizing_cell
from pus3sp.dynamics.kinematics import leg_kinematics, platform_kinematics
from pus3sp.dynamics.results import ForceTrajectory
from pus3sp.model.mechanism import Mechanism
from pus3sp.motion.samples import PlatformMotion
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances


def slider_rates(
    mech: Mechanism, motion: PlatformMotion, forces: ForceTrajectory | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Slider velocities p' [m/s] and accelerations p'' [m/s^2] along +z_O, each shape (N, 3): those the
    engine computed with ``forces`` (of the same samples) where it carries them, else from the motion."""
    if forces is not None and forces.dp is not None and forces.ddp is not None:
        return forces.dp, forces.ddp
    legs = leg_kinematics(mech, platform_kinematics(motion, mech.params), motion.t)
    return legs.dp, legs.ddp


def _nearest_parallel(forces: ForceTrajectory, t: float) -> float | None:
    times = [s.t_s for s in forces.singularities if s.kind is SingularKind.PARALLEL]
    return float(min(abs(t - ts) for ts in times)) if times else None


def _work(t: np.ndarray, power: np.ndarray, use: np.ndarray) -> tuple[float, float]:
    """(positive work, net work) [J] by the trapezoidal rule over intervals whose two ends are both used."""
    both = use[:-1] & use[1:]
    dt = np.diff(t)[both]
    p0, p1 = power[:-1][both], power[1:][both]
    net = float(np.sum(0.5 * (p0 + p1) * dt))
    positive = float(np.sum(0.5 * (np.maximum(p0, 0.0) + np.maximum(p1, 0.0)) * dt))
    return positive, net


def _stats(forces: ForceTrajectory, values: np.ndarray, power: np.ndarray | None, use: np.ndarray) -> dict[str, Any]:
    t = forces.t
    if not use.any():
        return {"samples": 0}
    k = int(np.flatnonzero(use)[np.argmax(np.abs(values[use]))])
    out: dict[str, Any] = {
        "samples": int(use.sum()),
        "peak_abs_N": float(abs(values[k])),
        "t_peak_s": float(t[k]),
        "time_to_nearest_parallel_instant_s": _nearest_parallel(forces, float(t[k])),
        "rms_N": float(np.sqrt(np.mean(values[use] ** 2))),
    }
    if power is not None:
        j = int(np.flatnonzero(use)[np.argmax(np.abs(power[use]))])
        positive, net = _work(t, power, use)
        out.update(
            {
                "peak_power_W": float(abs(power[j])),
                "t_peak_power_s": float(t[j]),
                "positive_work_J": positive,
                "net_work_J": net,
            }
        )
    return out


def actuator_sizing(
    forces: ForceTrajectory, dp: np.ndarray, F_pre: float, tol: Tolerances = DEFAULT_TOLERANCES
) -> dict[str, Any]:
    """The sizing table (see the module docstring) as a JSON-ready dict.

    Args:
        forces: the inverse dynamics of a motion; dp: the slider velocities (N, 3) [m/s] of the same samples.
        F_pre: the slide's preload [N].
    """
    determined = forces.determined
    calm = forces.well_conditioned(tol)
    power = forces.Fd * dp
    out: dict[str, Any] = {
        "note": "peaks and RMS over the samples that carry forces ('all') and over the well-conditioned ones; "
        "a peak close to a parallel singular instant is made by the singularity, not by the motion",
        "well_conditioned_cond_threshold": tol.well_conditioned_cond,
    }
    for i in range(3):
        out[f"Fd{i + 1}"] = {
            "all": _stats(forces, forces.Fd[:, i], power[:, i], determined),
            "well_conditioned": _stats(forces, forces.Fd[:, i], power[:, i], calm),
        }
    locked = forces.config == 1
    fw = forces.F4_Q[:, 2]
    lock: dict[str, Any] = {"F_pre_N": F_pre}
    for name, sel in (("all", determined & locked), ("well_conditioned", calm & locked)):
        if not sel.any():
            lock[name] = {"samples": 0}
            continue
        k = int(np.flatnonzero(sel)[np.argmax(fw[sel])])
        lock[name] = {
            "samples": int(sel.sum()),
            "peak_Fw_N": float(fw[k]),
            "t_peak_s": float(forces.t[k]),
            "min_lock_margin_N": float(F_pre - fw[k]),
            "time_to_nearest_parallel_instant_s": _nearest_parallel(forces, float(forces.t[k])),
        }
    out["lock"] = lock
    return out


def sizing_rows(sizing: dict[str, Any]) -> list[tuple[str, str, str]]:
    """The sizing table as printable rows (quantity, all samples, well-conditioned samples)."""
    fmt = sizing_cell
    rows = []
    for i in (1, 2, 3):
        a, c = sizing[f"Fd{i}"]["all"], sizing[f"Fd{i}"]["well_conditioned"]
        rows.append((f"peak |Fd{i}|", fmt(a, "peak_abs_N", "N", "t_peak_s"), fmt(c, "peak_abs_N", "N", "t_peak_s")))
        rows.append((f"RMS Fd{i}", fmt(a, "rms_N", "N"), fmt(c, "rms_N", "N")))
        rows.append(
            (
                f"peak power {i}",
                fmt(a, "peak_power_W", "W", "t_peak_power_s"),
                fmt(c, "peak_power_W", "W", "t_peak_power_s"),
            )
        )
        rows.append((f"positive work {i}", fmt(a, "positive_work_J", "J"), fmt(c, "positive_work_J", "J")))
    la, lc = sizing["lock"]["all"], sizing["lock"]["well_conditioned"]
    rows.append(("peak lock force Fw", fmt(la, "peak_Fw_N", "N", "t_peak_s"), fmt(lc, "peak_Fw_N", "N", "t_peak_s")))
    rows.append(("min lock margin F_pre - Fw", fmt(la, "min_lock_margin_N", "N"), fmt(lc, "min_lock_margin_N", "N")))
    return rows
