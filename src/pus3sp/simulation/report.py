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


def events_json(events: Sequence[SimulationEvent]) -> str:
    return json.dumps({"events": [e.as_dict() for e in events]}, indent=2) + "\n"
