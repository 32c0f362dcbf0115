"""Inverse dynamics of both configurations: what each force is, its frame and sign, and the singularities."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pus3sp.closedchain.loads import ExternalWrench
from pus3sp.closedchain.one_state import inverse_dynamics, joint_wrenches
from pus3sp.dynamics import reference
from pus3sp.dynamics.kinematics import tree_configurations, tree_states
from pus3sp.dynamics.reference import force_system
from pus3sp.errors import SingularityError
from pus3sp.motion.laws import CaseStudyLaw, case_study_motion
from pus3sp.params import CaseStudy

CS = CaseStudy()


def _law(mech):
    return CaseStudyLaw(CS, mech.params)


def _regular(ft):
    return (ft.singular == "") & (ft.cond < 1e6)


def test_every_regular_sample_satisfies_its_equations(case_study, measured):
    ft = case_study.forces
    ok = ft.singular != "parallel"
    measured("dynamics_residual_N", np.max(ft.dynamics_residual[ok]))
    for k, name in enumerate(("loop_position_m", "loop_velocity_m_s", "loop_acceleration_m_s2")):
        measured(name, np.max(ft.closure_residual[:, k]))
    assert np.max(ft.dynamics_residual[ok]) <= 1e-9
    assert np.max(ft.closure_residual[:, 0]) <= 1e-12
    assert np.max(ft.closure_residual[:, 1:]) <= 1e-10


def test_no_value_is_non_finite_outside_a_flagged_sample(case_study):
    ft = case_study.forces
    for arr in (ft.Fd, ft.rod_force, ft.F4_Q, ft.M4_Q, ft.F_ext[:, None], ft.F_spring[:, None]):
        assert np.all(np.isfinite(arr[ft.singular != "parallel"]))


def test_middle_leg_force_passes_through_S(case_study):
    """Spherical joint at S + massless slide: the moment about Q is (S - Q) x F4 = (0, 0, -d) x F4 in {Q}."""
    ft, mo = case_study.forces, case_study.motion
    ok = _regular(ft)
    arm = np.stack([0 * mo.d, 0 * mo.d, -mo.d], axis=1)
    np.testing.assert_allclose(ft.M4_Q[ok], np.cross(arm, ft.F4_Q)[ok], atol=1e-9)


def test_configuration_2_middle_leg_force_along_w_is_the_spring(case_study):
    ft = case_study.forces
    c2 = (ft.config == 2) & _regular(ft)
    np.testing.assert_allclose(ft.F4_Q[c2, 2], ft.F_spring[c2], atol=1e-9)
    np.testing.assert_allclose(ft.F_spring[c2], 40.0 + 600.0 * (0.15 - case_study.motion.d[c2]), atol=1e-12)


def test_configuration_1_has_no_external_force_and_a_preloaded_spring(case_study):
    ft = case_study.forces
    c1 = ft.config == 1
    assert np.all(ft.F_ext[c1] == 0.0)
    assert np.all(ft.F_spring[c1] == 40.0)


def test_external_force_applied_at_Q_leaves_the_spring_alone_on_the_slide(mech, ws):
    """Re-running RNEA with F_ext w on the platform as an external wrench: the slide then carries F_spring."""
    mo = case_study_motion(CS, mech.params, np.array([2.37]))
    ft = reference.inverse_dynamics(mech, _law(mech), mo.t)
    q, v, a = tree_states(mech, mo, ws)
    w = tree_configurations(mech, mo)[2].R[0][:, 2]
    sol = inverse_dynamics(
        mech.chain,
        ws,
        q[0],
        v[0],
        a[0],
        mech.i_p,
        wrenches={"platform": ExternalWrench(tuple(ft.F_ext[0] * w))},
        tau_known=np.eye(13)[mech.i_slide] * ft.F_spring[0],
    )
    # with the slide's force known, the remaining unknowns (P1..P3 + loops) still balance exactly
    assert sol.unique and sol.dynamics_residual <= 1e-10
    np.testing.assert_allclose(sol.u, ft.Fd[0], atol=1e-9)


def test_driving_force_is_slider_inertia_weight_and_rod_push(case_study, mech):
    """Eq. (15) with erratum 5: Fd_i = m_d (p_i'' + g) + f_i e_iz (massless rods)."""
    ft, mo = case_study.forces, case_study.motion
    ok = _regular(ft)
    _, legs, _ = tree_configurations(mech, mo)
    expected = mech.params.m_d * (legs.ddp + mech.params.g) + ft.rod_force * legs.e[..., 2]
    np.testing.assert_allclose(ft.Fd[ok], expected[ok], atol=1e-9)


def test_massless_rods_are_two_force_members(case_study):
    ok = _regular(case_study.forces)
    assert np.max(case_study.forces.rod_lateral[ok]) <= 1e-9


def test_tree_joint_wrenches_project_onto_the_joint_forces(mech, ws):
    """S_j^T f_j = tau_j: the actuators' wrenches give Fd, the passive joints' wrenches give zero."""
    mo = case_study_motion(CS, mech.params, np.array([0.41]))
    q, v, a = tree_states(mech, mo, ws)
    sol = inverse_dynamics(mech.chain, ws, q[0], v[0], a[0], mech.i_unknown)
    W = joint_wrenches(mech.chain, ws, q[0], v[0], a[0], sol.lam)
    model = mech.chain.model
    tau = np.array([W[j] @ _subspace(model, j) for j in range(1, model.njoints)])
    expected = np.zeros(13)
    expected[mech.i_unknown] = sol.u
    np.testing.assert_allclose(tau, expected, atol=1e-10)


def _subspace(model, j):
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    return pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL)[:, model.idx_vs[j]]


def test_removable_singularities_are_found_at_the_symmetric_poses(case_study):
    found = [(round(s.t_s, 9), s.config) for s in case_study.forces.singularities if s.kind == "removable"]
    assert found == [(0.0, 1), (1.0, 1), (2.0, 2), (3.0, 2), (4.0, 2)]


def test_parallel_singularities_are_located_to_a_microsecond(case_study, mech, ws):
    parallel = [s for s in case_study.forces.singularities if s.kind == "parallel"]
    assert [s.config for s in parallel] == [1, 1, 2, 2]
    for s in parallel:
        signs = []
        for t in (s.t_s - 1e-6, s.t_s + 1e-6):
            mo = case_study_motion(CS, mech.params, np.array([t]))
            q, v, a = tree_states(mech, mo, ws)
            A, _ = force_system(mech, ws, q[0], v[0], a[0], int(mo.config[0]), float(mo.d[0]))
            signs.append(np.linalg.slogdet(A)[0])
        assert signs[0] == -signs[1]


def test_forces_grow_without_bound_at_a_parallel_singularity(case_study, mech):
    """|F| ~ C / |t - t_s|: shrinking the distance tenfold multiplies the force about tenfold."""
    s = next(s for s in case_study.forces.singularities if s.kind == "parallel")
    peaks = []
    for delta in (1e-3, 1e-4, 1e-5):
        mo = case_study_motion(CS, mech.params, np.array([s.t_s + delta]))
        peaks.append(np.max(np.abs(reference.inverse_dynamics(mech, _law(mech), mo.t).Fd)))
    assert peaks[1] / peaks[0] == pytest.approx(10.0, rel=0.05)
    assert peaks[2] / peaks[1] == pytest.approx(10.0, rel=0.01)


def test_samples_next_to_a_parallel_singularity_are_flagged(case_study):
    ft = case_study.forces
    for s in (s for s in ft.singularities if s.kind == "parallel"):
        k = int(np.argmin(np.abs(ft.t - s.t_s)))
        assert ft.singular[k] == "parallel"
        assert ft.cond[k] > 3e3


def test_removable_singular_value_is_the_continuous_limit_not_the_minimum_norm_point(case_study, mech, ws):
    """At t = 1 s the solve is rank-deficient; the reported value is the limit of the regular
    neighbours (cubic extrapolation from both sides agrees to ~1e-9 N), and differs from lstsq's."""
    ft = case_study.forces
    k = int(np.argmin(np.abs(ft.t - 1.0)))
    assert ft.singular[k] == "removable"
    h = np.array([1, 2, 3, 4]) * 1e-3
    for side in (-1.0, 1.0):
        near = reference.inverse_dynamics(mech, _law(mech), 1.0 + side * h)
        coeffs = np.polyfit(h, near.Fd, 3)
        np.testing.assert_allclose(coeffs[-1], ft.Fd[k], atol=1e-6)
    mo = case_study.motion.at(k)
    q, v, a = tree_states(mech, mo, ws)
    A, b = force_system(mech, ws, q[0], v[0], a[0], 1, float(mo.d[0]))
    x_min_norm = np.linalg.lstsq(A, b, rcond=1e-10)[0]
    assert np.max(np.abs(x_min_norm[:3] - ft.Fd[k])) > 1e-2


def test_singular_sample_without_a_motion_function_is_an_error(mech):
    mo = case_study_motion(CS, mech.params, np.array([1.0]))
    with pytest.raises(SingularityError, match=r"t = 1\.0 s.*is singular"):
        reference.inverse_dynamics(mech, mo)


def test_solution_reports_rank_loss_at_the_symmetric_pose(mech, ws):
    mo = case_study_motion(CS, mech.params, np.array([1.0, 1.3]))
    q, v, a = tree_states(mech, mo, ws)
    singular = inverse_dynamics(mech.chain, ws, q[0], v[0], a[0], mech.i_unknown)
    regular = inverse_dynamics(mech.chain, ws, q[1], v[1], a[1], mech.i_unknown)
    assert not singular.unique and singular.rank == 12 and not singular.is_valid()
    assert regular.unique and regular.is_valid() and regular.cond < 1e4


def test_a_locked_configuration_with_a_moving_slide_is_refused(mech):
    from pus3sp.errors import MotionError
    from pus3sp.motion.samples import PlatformMotion

    mo = case_study_motion(CS, mech.params, np.array([0.3, 0.4]))
    moving = PlatformMotion(mo.t, mo.phi, mo.dphi, mo.ddphi, mo.d - 0.01, mo.dd, mo.ddd, mo.config)
    with pytest.raises(MotionError, match=r"configuration 1 \(slide locked\) needs d = 0.15 but sample 0"):
        reference.inverse_dynamics(mech, moving)
