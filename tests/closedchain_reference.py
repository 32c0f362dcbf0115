"""Checks of a closed chain's inverse dynamics that do not use the solve under test.

* :func:`forward_round_trip`: the actuator forces found are applied to the *forward* constrained
  dynamics of Pinocchio (``pin.constraintDynamics``, the legacy RigidConstraintModel path, proximal
  iterations for redundant rows); it must reproduce the prescribed accelerations and the cut forces.
* :func:`energy_rate`: the mechanical energy E = T + V of the tree (Pinocchio's kinetic and potential
  energy functions) along the motion, differentiated in time by a fourth-order central difference:
  with no dissipation, dE/dt must equal the actuators' power sum u q'.
* :func:`periodic_law`: smooth test motions for the independent joints.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.forces import ChainForces
from pus3sp.closedchain.motion import JointMotion
from pus3sp.closedchain.states import ChainStates


def periodic_law(joints, amplitude, omega: float = 2 * np.pi, offset=None, drift=None):
    """law(t) = offset + drift t + amplitude sin(omega t), for each joint (arrays of len(joints))."""
    A = np.asarray(amplitude, dtype=float)
    c = np.zeros_like(A) if offset is None else np.asarray(offset, dtype=float)
    r = np.zeros_like(A) if drift is None else np.asarray(drift, dtype=float)

    def law(t):
        t = np.asarray(t, dtype=float)[:, None]
        s, co = np.sin(omega * t), np.cos(omega * t)
        return c + r * t + A * s, r + A * omega * co + 0 * t, -A * omega**2 * s

    return law


def motion(joints, t, law) -> JointMotion:
    return JointMotion.from_function(tuple(joints), np.asarray(t, dtype=float), law)


def forward_round_trip(forces: ChainForces, samples, mu: float = 1e-10, max_iter: int = 50):
    """Largest |a_forward - a| and |lambda_forward - lambda| (determined components) over the samples,
    with the forward dynamics driven by the computed actuator forces only."""
    states: ChainStates = forces.states
    chain = states.chain
    model = chain.model
    data = model.createData()
    cms, cds = chain.constraint_list(), chain.create_constraint_datas()
    pin.initConstraintDynamics(model, data, cms, cds)
    idx = chain.v_indices(forces.unknown)
    na = idx.size
    da = dl = 0.0
    for k in samples:
        tau = np.zeros(model.nv)
        tau[idx] = forces.u[k]
        a = pin.constraintDynamics(
            model, data, states.q[k], states.v[k], tau, cms, cds, pin.ProximalSettings(1e-14, mu, max_iter)
        )
        det = forces.determined[k, na:]
        da = max(da, float(np.max(np.abs(a - states.a[k]))))
        dl = max(dl, float(np.max(np.abs(data.lambda_c[det] - forces.lam[k][det]))))
    return da, dl


def energy(states: ChainStates) -> np.ndarray:
    """T + V of the tree at every sample [J] (gravity of the model)."""
    model = states.chain.model
    data = model.createData()
    out = np.empty(len(states))
    for k in range(len(states)):
        out[k] = pin.computeKineticEnergy(model, data, states.q[k], states.v[k]) + pin.computePotentialEnergy(
            model, data, states.q[k]
        )
    return out


def energy_rate(states: ChainStates, h: float, every: int = 1) -> np.ndarray:
    """dE/dt by the five-point central difference of step ``every * h`` (the samples equally spaced by h),
    at the samples 2 every .. N - 1 - 2 every. Truncation error (every h)^4 |E^(5)| / 30."""
    E = energy(states)
    s, n = every, E.size
    return (E[: n - 4 * s] - 8 * E[s : n - 3 * s] + 8 * E[3 * s : n - s] - E[4 * s :]) / (12 * s * h)


def power_balance_errors(forces: ChainForces, h: float) -> tuple[float, float]:
    """max |dE/dt - u q'| with the difference steps h and 2 h, on the same samples. When the balance holds
    the errors are truncation only and shrink about 16-fold from 2 h to h; a missing or wrong term of
    the dynamics would not shrink."""
    power = actuator_power(forces)
    fine = energy_rate(forces.states, h)[2:-2]
    coarse = energy_rate(forces.states, h, every=2)
    target = power[4:-4]
    return float(np.max(np.abs(fine - target))), float(np.max(np.abs(coarse - target)))


def actuator_power(forces: ChainForces) -> np.ndarray:
    """sum u q' over the unknown joints, (N,) [W]."""
    idx = forces.states.chain.v_indices(forces.unknown)
    return np.sum(forces.u * forces.states.v[:, idx], axis=1)
