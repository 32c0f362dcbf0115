"""Power balance of the package's inverse dynamics along the paper's case study.

Platform + sliders + massless rods and middle-leg links: the rods are rigid two-force members
and the middle leg's force passes through the fixed point S, so the only powers entering the
system are those of the actuators, of the spring and of the external force:

    sum_i Fd_i p_i' + F_spring d' + F_ext d' = d/dt (T + V).

Spring sign: the spring pushes the platform with +F_spring along w and d' is the rate of the
slide length S-Q, so its power on the platform is +F_spring d' (the sleeve's reaction acts on
massless links pinned at S, which do no work). F_ext w acts at Q, whose velocity along w is d'.
T + V comes from Pinocchio (computeKineticEnergy / computePotentialEnergy) at the tree states
of t +- h, so the balance also checks the package's kinematics and forces against each other.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pus3sp.closedchain.workspace import Workspace
from pus3sp.dynamics.kinematics import tree_states
from pus3sp.dynamics.reference import inverse_dynamics
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import CaseStudyLaw, case_study_motion
from pus3sp.params import CaseStudy, MechanismParams

H_S = 1e-5  # central-difference step for dE/dt
POWER_TOL_W = 1e-6
COND_MAX = 1e6


def _energy(mech, ws, motion) -> np.ndarray:
    q, v, _ = tree_states(mech, motion, ws)
    model, data = mech.chain.model, ws.data
    return np.array(
        [
            pin.computeKineticEnergy(model, data, q[n], v[n]) + pin.computePotentialEnergy(model, data, q[n])
            for n in range(len(q))
        ]
    )


@pytest.fixture(scope="module")
def balance():
    """Per regular sample: t, config, input power, dE/dt (central difference), the spring power alone."""
    params, cs = MechanismParams(), CaseStudy()
    mech = build_mechanism(params)
    ws = Workspace.for_chain(mech.chain)
    t = np.arange(0.0, cs.t_end + 1e-12, 0.007)
    t = t[np.abs(t - cs.t_switch) > 2 * H_S]  # d'' (hence E'') jumps at the switch
    motion = case_study_motion(cs, params, t)
    ft = inverse_dynamics(mech, CaseStudyLaw(cs, params), t)
    keep = (ft.singular == "") & (ft.cond <= COND_MAX)
    t = t[keep]
    motion = case_study_motion(cs, params, t)
    _, v, _ = tree_states(mech, motion, ws)
    dp = v[:, mech.i_p]
    spring = np.where(motion.config == 2, ft.F_spring[keep] * motion.dd, 0.0)
    p_in = np.einsum("ni,ni->n", ft.Fd[keep], dp) + spring + ft.F_ext[keep] * motion.dd
    e_plus = _energy(mech, ws, case_study_motion(cs, params, t + H_S))
    e_minus = _energy(mech, ws, case_study_motion(cs, params, t - H_S))
    return t, motion.config, p_in, (e_plus - e_minus) / (2 * H_S), spring


@pytest.mark.parametrize("config", [1, 2])
def test_input_power_equals_rate_of_mechanical_energy(balance, config, measured):
    """Actuator + spring + external power = d/dt (kinetic + potential energy), at every regular sample.

    Tolerance 1e-6 W: the central difference's truncation h^2/6 |E'''| with |E'''| <~ 3e3 W/s^2
    on this motion is ~5e-8 W, its rounding ~eps |E| / h ~ 5e-10 W, and the forces' own rounding
    (cond <= 1e6) ~1e-9 W; the powers themselves reach ~15 W.
    """
    t, cfg, p_in, dE, _ = balance
    sel = cfg == config
    assert sel.sum() > 250
    err = np.abs(p_in[sel] - dE[sel])
    worst = t[sel][np.argmax(err)]
    measured("power_balance_W", np.max(err))
    assert np.max(err) <= POWER_TOL_W, f"max |P_in - dE/dt| = {np.max(err):.3e} W at t = {worst} s"
    assert np.max(np.abs(dE[sel])) > 1.0  # the balance is not trivially 0 = 0


def test_spring_power_is_large_enough_to_catch_a_sign_error(balance):
    """In configuration 2 the spring power reaches watts, so with the wrong sign the balance fails."""
    _, cfg, p_in, dE, spring = balance
    sel = cfg == 2
    assert np.max(np.abs(spring[sel])) > 1e3 * POWER_TOL_W
    assert np.max(np.abs(p_in[sel] - 2 * spring[sel] - dE[sel])) > 1e3 * POWER_TOL_W
