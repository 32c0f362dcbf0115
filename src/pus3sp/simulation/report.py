"""The tables and event list of a simulation, as columns and JSON (the figures are in
:mod:`pus3sp.output.figures`).

Euler angles (Z-Y-Z, R = Rz(phi1) Ry(phi2) Rz(phi3)) are taken from the simulated platform
rotation on the reference's branch: at each sample, the branch (phi2 of either sign) and the
multiple of 2 pi closest to the reference's angles at that time (:func:`pus3sp.motion.euler.euler_zyz_near`),
so that a simulation that tracks its reference plots on top of it, even where the reference passes
phi2 = 0 (there only phi1 + phi3 is defined; phi1 is taken from the reference and phi3 carries the rest).
The tracking error to read is ``rot_err_rad``, the angle of R_ref^T R, which has no such convention.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from pus3sp.model.mechanism import Mechanism
from pus3sp.motion.euler import euler_zyz_near, rotation_error, rotation_zyz
from pus3sp.motion.samples import PlatformMotion
from pus3sp.simulation.forward import SimulationEvent, SimulationResult


def platform_rotations(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """Platform rotation ({Q} to {O}) at each row of q, shape (N, 3, 3)."""
    model = mech.chain.model
    data = model.createData()
    out = np.empty((q.shape[0], 3, 3))
    for n in range(q.shape[0]):
        pin.framesForwardKinematics(model, data, q[n])
        out[n] = data.oMf[mech.platform_frame].rotation
    return out


def simulation_table(mech: Mechanism, sim: SimulationResult, ref: PlatformMotion) -> dict[str, np.ndarray]:
    """Columns of ``simulation.csv`` (SI, names carry unit and frame)."""
    R = platform_rotations(mech, sim.q)
    R_ref = rotation_zyz(ref.phi)
    phi = np.array([euler_zyz_near(Rn, hint) for Rn, hint in zip(R, ref.phi)])
    cols: dict[str, np.ndarray] = {
        "t_s": sim.t,
        "config": sim.config,
        "regime": sim.regime,
        "d_m": sim.d,
        "d_ref_m": ref.d,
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


#: The columns of simulation.csv (and simulation_locked.csv): name -> (unit, frame, meaning, with the sign).
SIMULATION_COLUMNS: dict[str, tuple[str, str, str]] = {
    "t_s": ("s", "-", "time (repeated at an event: the state just before and just after it)"),
    "config": ("-", "-", "1: slide locked at d0; 2: slide released (spring or end stop)"),
    "regime": ("-", "-", "slide regime under the force-triggered law: locked, spring or end_stop"),
    "d_m": ("m", "-", "simulated slide length |SQ|"),
    "d_ref_m": ("m", "-", "the prescribed (reference) slide length"),
    **{f"phi{i}_rad": ("rad", "Z-Y-Z", f"simulated Euler angle {i}, on the reference's branch") for i in (1, 2, 3)},
    **{f"phi{i}_ref_rad": ("rad", "Z-Y-Z", f"reference Euler angle {i}") for i in (1, 2, 3)},
    "rot_err_rad": ("rad", "-", "tracking error: the rotation angle of R_ref^T R (no Euler-angle convention)"),
    "loop_residual_m": ("m", "O", "max |p_rod_tip - p_platform| over the cut joints after projection"),
    "loop_velocity_residual_m_s": ("m/s", "O", "max |J v| after projection"),
    "drift_before_projection_m": ("m", "O", "max cut-joint gap before the projection of this step"),
    **{f"Fd{i}_N": ("N", "O", f"actuator {i}'s force on slider {i} along +z_O (applied)") for i in (1, 2, 3)},
    "F_ext_N": ("N", "Q", "external force along w at Q (< 0 presses the platform towards S)"),
    "Fw_N_Q": (
        "N",
        "Q",
        "middle leg's force on the platform along +w: the locking force when blocked, the spring force otherwise",
    ),
    **{f"loop{k}_force_N": ("N", "O", f"magnitude of the force in cut joint S_A{k}") for k in (1, 2, 3)},
    "E_kin_J": ("J", "-", "kinetic energy v^T M v / 2 (armature included)"),
    "E_pot_J": ("J", "-", "gravitational potential energy"),
    "E_spring_J": ("J", "-", "energy stored in the spring beyond its preloaded state"),
    "W_act_J": ("J", "-", "work done by the actuators since the start"),
    "W_ext_J": ("J", "-", "work done by the external loads since the start"),
    "W_spring_J": ("J", "-", "work done on the spring since the start"),
    "E_impact_J": ("J", "-", "kinetic energy lost in the plastic impacts at the stops so far"),
    "energy_residual_J": ("J", "-", "energy balance residual: T + V + E_spring - start - W_act - W_ext + E_impact"),
}


def simulation_columns_json() -> str:
    """The column dictionary of the simulation tables: unit, frame and meaning of every column."""
    meta = {n: {"unit": u, "frame": fr, "description": d} for n, (u, fr, d) in SIMULATION_COLUMNS.items()}
    return json.dumps(meta, indent=2) + "\n"


def events_json(events: Sequence[SimulationEvent]) -> str:
    return json.dumps({"events": [e.as_dict() for e in events]}, indent=2) + "\n"
