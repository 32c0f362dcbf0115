"""Inverse dynamics vs Pinocchio's constrained forward dynamics on the same (regularised) model.

The inverse solve gives the actuator/slide forces u and the cut forces lambda of a motion (q, v, a);
feeding tau = S^T u + tau_known to ``pin.constraintDynamics`` must give back a and lambda.
Massless leaves make the mass matrix singular (notes, section 8), so the round trip runs on a
regularised model -- 1 g rods, or massless rods with armature 1e-6 -- and the inverse dynamics is
that of the same regularised model.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pus3sp.closedchain.one_state import inverse_dynamics, selection_matrix
from pus3sp.closedchain.workspace import Workspace
from pus3sp.dynamics import reference
from pus3sp.dynamics.kinematics import tree_states
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import CaseStudyLaw, case_study_motion
from pus3sp.params import CaseStudy, MechanismParams

SAMPLES_S = (0.3, 1.6, 2.4, 3.55)  # regular samples, two per configuration (cond([S^T J^T]) ~ 40)
REL_TOL = 1e-9
PROXIMAL = (1e-14, 1e-10, 20)  # (absolute accuracy, mu, max iterations)


def _rod_mass():
    mech = build_mechanism(MechanismParams(m_rod=1e-3))
    return mech, mech.chain


def _armature():
    mech = build_mechanism()
    model = pin.Model(mech.chain.model)
    model.armature = np.full(model.nv, 1e-6)
    return mech, dataclasses.replace(mech.chain, model=model)


@pytest.fixture(scope="module", params=["rod_mass_1g", "armature_1e-6"])
def round_trips(request):
    """Per sample: config, a, lambda (inverse), a, lambda (forward), the slide's index."""
    mech, chain = {"rod_mass_1g": _rod_mass, "armature_1e-6": _armature}[request.param]()
    params, cs = mech.params, CaseStudy()
    model = chain.model
    ws = Workspace.for_chain(chain)
    motion = case_study_motion(cs, params, np.array(SAMPLES_S))
    q, v, a = tree_states(mech, motion, ws)
    S = selection_matrix(model.nv, mech.i_unknown)
    data, cms, cds = model.createData(), chain.constraint_list(), chain.create_constraint_datas()
    pin.initConstraintDynamics(model, data, cms, cds)
    out = []
    for n in range(len(motion)):
        tau_known = np.zeros(model.nv)
        if motion.config[n] == 2:
            tau_known[mech.i_slide] = params.F_pre + params.K * (params.d0 - motion.d[n])
        sol = inverse_dynamics(chain, ws, q[n], v[n], a[n], mech.i_unknown, tau_known=tau_known)
        assert sol.unique and sol.cond < 1e3
        ddq = pin.constraintDynamics(
            model, data, q[n], v[n], S.T @ sol.u + tau_known, cms, cds, pin.ProximalSettings(*PROXIMAL)
        )
        out.append((int(motion.config[n]), a[n], sol.lam, ddq.copy(), data.lambda_c.copy()))
    return out, mech.i_slide


@pytest.mark.parametrize("config", [1, 2])
def test_forward_dynamics_of_the_inverse_forces_recovers_the_motion(round_trips, config, measured):
    """constraintDynamics(q, v, S^T u + tau_known) returns the prescribed a and the same lambda.

    Tolerance 1e-9 relative to max|a| (~10-55 rad/s^2, m/s^2) and max|lambda| (~1-9 N): the KKT
    solve loses ~eps * cond(M) ~ 2e-16 * 2e6 (armature case) ~ 4e-10 relatively; measured <= 6e-12.
    """
    samples, _ = round_trips
    checked = 0
    for cfg, a, lam, ddq, lam_c in samples:
        if cfg != config:
            continue
        checked += 1
        measured("round_trip_a_rel", np.max(np.abs(ddq - a)) / max(1.0, np.max(np.abs(a))))
        measured("round_trip_lambda_rel", np.max(np.abs(lam_c - lam)) / max(1.0, np.max(np.abs(lam))))
        assert np.max(np.abs(ddq - a)) <= REL_TOL * max(1.0, np.max(np.abs(a)))
        assert np.max(np.abs(lam_c - lam)) <= REL_TOL * max(1.0, np.max(np.abs(lam)))
    assert checked == 2


def test_locking_force_keeps_the_locked_slide_still(round_trips):
    """Configuration 1: the slide's u is the locking force, so forward dynamics gives a_slide = 0.

    In configuration 2 the slide accelerates (d'' = -2 pi^2 depth cos(2 pi (t - 2)), ~1-2 m/s^2),
    which shows a_slide is really free in the forward model.
    """
    samples, i_slide = round_trips
    for cfg, a, _, ddq, _ in samples:
        if cfg == 1:
            assert abs(ddq[i_slide]) <= 1e-10
        else:
            assert abs(ddq[i_slide]) > 0.5 and ddq[i_slide] == pytest.approx(a[i_slide], abs=1e-9)


def test_massless_rods_carry_forces_only_along_their_axis():
    """Two-force members: with massless rods the cut force at A_i is along the rod (lateral ~ 0).

    Lateral part |lambda - (lambda.e) e| is rounding-level (1e-9 N bound for ~100 N forces at
    cond <= 1e6). Contrast: 0.2 kg rods need a lateral force to be carried (~0.1-1 N), which
    shows the check can fail.
    """
    cs = CaseStudy()
    t = np.arange(0.0, cs.t_end, 0.05) + 0.013
    for m_rod, expect_zero in ((0.0, True), (0.2, False)):
        params = MechanismParams(m_rod=m_rod)
        ft = reference.inverse_dynamics(build_mechanism(params), CaseStudyLaw(cs, params), t)
        regular = (ft.singular == "") & (ft.cond <= 1e6)
        assert regular.sum() > 60
        lateral = np.max(ft.rod_lateral[regular])
        if expect_zero:
            assert lateral <= 1e-9, f"massless rods: lateral force {lateral:.3e} N"
        else:
            assert lateral > 0.05
