"""Closed-loop kinematics: closure along the trajectory, every derivative against finite differences,
the paper's errata, and forward/inverse kinematics inverting each other."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import paper_printed
from pus3sp.closedchain.one_state import constraint_drift, constraint_jacobian, loop_residual
from pus3sp.dynamics.kinematics import (
    forward_kinematics,
    leg_kinematics,
    platform_kinematics,
    tree_configurations,
    tree_states,
    velocity_jacobians,
)
from pus3sp.errors import ClosureError, MotionError, UnreachablePoseError
from pus3sp.motion.euler import euler_zyz_from_rotation, rotation_zyz
from pus3sp.motion.laws import case_study_motion
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import CaseStudy

H = 1e-5  # central differences: truncation ~ h^2 f''' ~ 1e-9, round-off ~ eps/h ~ 1e-11
T_FD = np.array([0.13, 0.61, 1.37, 1.93, 2.21, 2.87, 3.55])  # inside one configuration each


def _fd(fun, t, h=H):
    return (fun(t + h) - fun(t - h)) / (2 * h)


def _pk(mech, t):
    return platform_kinematics(case_study_motion(CaseStudy(), mech.params, t), mech.params)


def _vee(S):
    return np.stack([S[:, 2, 1], S[:, 0, 2], S[:, 1, 0]], axis=1)


def test_loop_closure_holds_along_the_whole_case_study(mech, motion, ws):
    q, v, a = tree_states(mech, motion, ws)
    pos = vel = acc = 0.0
    for n in range(len(motion)):
        J = constraint_jacobian(mech.chain, ws, q[n])
        gamma = constraint_drift(mech.chain, ws, q[n], v[n])
        pos = max(pos, np.max(np.abs(loop_residual(mech.chain, ws, q[n]))))
        vel = max(vel, np.max(np.abs(J @ v[n])))
        acc = max(acc, np.max(np.abs(J @ a[n] + gamma)))
    assert pos <= 1e-12
    assert vel <= 1e-10
    assert acc <= 1e-10


def test_angular_velocity_matches_finite_differences_of_R(mech):
    pk = _pk(mech, T_FD)
    dR = _fd(lambda t: _pk(mech, t).R, T_FD)
    omega_fd = _vee(dR @ np.transpose(pk.R, (0, 2, 1)))
    np.testing.assert_allclose(pk.omega, omega_fd, atol=1e-8)


def test_angular_acceleration_matches_finite_differences_of_omega(mech):
    np.testing.assert_allclose(_pk(mech, T_FD).alpha, _fd(lambda t: _pk(mech, t).omega, T_FD), atol=1e-7)


def test_platform_centre_velocity_and_acceleration_match_finite_differences(mech):
    pk = _pk(mech, T_FD)
    np.testing.assert_allclose(pk.dQ, _fd(lambda t: _pk(mech, t).Q, T_FD), atol=1e-9)
    np.testing.assert_allclose(pk.ddQ, _fd(lambda t: _pk(mech, t).dQ, T_FD), atol=1e-8)


def test_slider_rates_match_finite_differences(mech):
    def legs(t):
        return leg_kinematics(mech, _pk(mech, t), t)

    lk = legs(T_FD)
    np.testing.assert_allclose(lk.dp, _fd(lambda t: legs(t).p, T_FD), atol=1e-9)
    np.testing.assert_allclose(lk.ddp, _fd(lambda t: legs(t).dp, T_FD), atol=1e-7)


def test_tree_velocities_and_accelerations_match_finite_differences_of_q(mech, ws):
    """v and a of every joint (incl. the passive U angles) from the constraint Jacobian and drift."""
    mo = case_study_motion(CaseStudy(), mech.params, T_FD)
    _, v, a = tree_states(mech, mo, ws)

    def qs(t):
        return tree_configurations(mech, case_study_motion(CaseStudy(), mech.params, t))[0]

    def vs(t):
        return tree_states(mech, case_study_motion(CaseStudy(), mech.params, t), ws)[1]

    np.testing.assert_allclose(v, _fd(qs, T_FD), atol=1e-8)
    np.testing.assert_allclose(a, _fd(vs, T_FD), atol=1e-7)


def test_pinocchio_closure_rates_equal_the_closed_form_slider_rates(mech, motion, ws):
    sub = motion.at(slice(0, None, 37))
    _, v, a = tree_states(mech, sub, ws)
    _, legs, _ = tree_configurations(mech, sub)
    np.testing.assert_allclose(v[:, mech.i_p], legs.dp, atol=1e-12)
    np.testing.assert_allclose(a[:, mech.i_p], legs.ddp, atol=1e-10)


def test_constraint_jacobian_matches_finite_differences_of_the_residual(mech, ws, rng):
    q = tree_configurations(mech, case_study_motion(CaseStudy(), mech.params, np.array([0.4])))[0][0]
    J = constraint_jacobian(mech.chain, ws, q)
    Jfd = np.empty_like(J)
    for k in range(mech.chain.model.nv):
        e = np.zeros(mech.chain.model.nv)
        e[k] = H
        Jfd[:, k] = (loop_residual(mech.chain, ws, q + e) - loop_residual(mech.chain, ws, q - e)) / (2 * H)
    np.testing.assert_allclose(J, Jfd, atol=1e-9)


# --- errata of DESIGN.md section 3: the printed formula disagrees with physics, the corrected one agrees ---


def test_erratum_1_eq3_printed_k_i1_misplaces_the_legs(mech, motion):
    sub = motion.at(slice(50, 1900, 97))
    _, legs, _ = tree_configurations(mech, sub)
    rod_lengths = np.linalg.norm(legs.A - legs.U, axis=2)
    np.testing.assert_allclose(rod_lengths, mech.params.l1, atol=1e-14)  # corrected eq. (3)
    with np.errstate(invalid="ignore"):
        printed = paper_printed.slider_heights_eq3(sub.phi, sub.d, mech.params)
    unreachable = ~np.isfinite(printed)  # the printed k_i1 puts some A_i out of the rods' reach
    assert unreachable.any()
    assert np.max(np.abs(printed[~unreachable] - legs.p[~unreachable])) > 1e-2


def test_erratum_2_eq10_printed_x_row_disagrees_with_finite_differences(mech):
    mo = case_study_motion(CaseStudy(), mech.params, T_FD)
    omega_fd = _vee(_fd(lambda t: _pk(mech, t).R, T_FD) @ np.transpose(_pk(mech, T_FD).R, (0, 2, 1)))
    printed = paper_printed.omega_x_eq10(mo.phi, mo.dphi)
    assert np.max(np.abs(printed - omega_fd[:, 0])) > 1e-2
    np.testing.assert_allclose(_pk(mech, T_FD).omega[:, 0], omega_fd[:, 0], atol=1e-8)


def test_erratum_3_eq11_printed_x_row_disagrees_with_finite_differences(mech):
    mo = case_study_motion(CaseStudy(), mech.params, T_FD)
    alpha_fd = _fd(lambda t: _pk(mech, t).omega, T_FD)
    printed = paper_printed.alpha_x_eq11(mo.phi, mo.dphi, mo.ddphi)
    assert np.max(np.abs(printed - alpha_fd[:, 0])) > 1e-1
    np.testing.assert_allclose(_pk(mech, T_FD).alpha[:, 0], alpha_fd[:, 0], atol=1e-7)


def test_erratum_4_eq14_printed_centre_acceleration_disagrees_with_finite_differences(mech):
    mo = case_study_motion(CaseStudy(), mech.params, T_FD)
    acc_fd = _fd(lambda t: _pk(mech, t).dQ, T_FD)
    printed = paper_printed.centre_acceleration_eq14(mo.phi, mo.dphi, mo.ddphi, mo.d, mo.dd, mo.ddd)
    assert np.max(np.abs(printed[:, :2] - acc_fd[:, :2])) > 1e-2
    np.testing.assert_allclose(printed[:, 2], acc_fd[:, 2], atol=1e-8)  # the z row is printed right
    np.testing.assert_allclose(_pk(mech, T_FD).ddQ, acc_fd, atol=1e-8)


def test_erratum_8_slide_acceleration_jumps_at_the_switch(mech):
    mo = case_study_motion(CaseStudy(), mech.params, np.array([2.0 - 1e-9, 2.0]))
    assert mo.ddd[0] == 0.0
    assert mo.ddd[1] == pytest.approx(-2 * np.pi**2 * 0.12)
    assert mo.d[1] == mech.params.d0 and mo.dd[1] == 0.0


# --- the paper's velocity Jacobians (eqs. (4)-(7)) ---


def test_configuration_1_jacobian_maps_slider_rates_to_euler_rates(mech, motion):
    for n in (130, 610, 1370, 1930):
        J1, _ = velocity_jacobians(mech, motion, n)
        _, legs, _ = tree_configurations(mech, motion.at(n))
        np.testing.assert_allclose(J1 @ legs.dp[0], motion.dphi[n], atol=1e-10)


def test_configuration_2_jacobian_maps_actuated_rates_to_euler_rates_and_slide(mech, motion):
    for n in (2210, 2870, 3550):
        _, J2 = velocity_jacobians(mech, motion, n)
        _, legs, _ = tree_configurations(mech, motion.at(n))
        np.testing.assert_allclose(
            J2 @ np.append(legs.dp[0], motion.dd[n]), np.append(motion.dphi[n], motion.dd[n]), atol=1e-10
        )


# --- forward kinematics ---


def _random_reachable_poses(mech, rng, n):
    t = rng.uniform(0.0, 4.0, n)
    mo = case_study_motion(CaseStudy(), mech.params, t)
    return mo, tree_configurations(mech, mo)


def test_forward_kinematics_inverts_inverse_kinematics_on_random_poses(mech, ws, rng):
    """Newton from a guess 0.05 rad / 5 mm off in every joint (the home pose itself is singular)."""
    mo, (q, legs, pk) = _random_reachable_poses(mech, rng, 25)
    for n in range(len(mo)):
        guess = q[n] + rng.uniform(-0.05, 0.05, q.shape[1])
        fk = forward_kinematics(mech, legs.p[n], mo.d[n], q_guess=guess, ws=ws)
        assert fk.residual <= 1e-13
        np.testing.assert_allclose(fk.R, pk.R[n], atol=1e-10)
        np.testing.assert_allclose(fk.Q, pk.Q[n], atol=1e-10)
        if np.hypot(pk.R[n][0, 2], pk.R[n][1, 2]) > 1e-3:
            angles = euler_zyz_from_rotation(fk.R)  # the branch with phi2 > 0
            np.testing.assert_allclose(rotation_zyz(angles[None])[0], pk.R[n], atol=1e-10)


def test_forward_kinematics_of_unreachable_actuators_raises(mech, ws):
    with pytest.raises(ClosureError, match=r"did not converge|stagnates"):
        forward_kinematics(mech, np.array([0.0, 0.9, 0.0]), ws=ws, max_iter=30)


def test_unreachable_pose_names_the_leg_the_time_and_the_margin(mech):
    t = np.array([0.0, 0.5, 1.0])
    mo = case_study_motion(CaseStudy(), mech.params, t)
    far = PlatformMotion(mo.t, mo.phi * 4.0, mo.dphi, mo.ddphi, mo.d, mo.dd, mo.ddd, mo.config)
    with pytest.raises(UnreachablePoseError, match=r"leg \d cannot reach A_\d at t = 0.5 s .* by 0\.\d+ m") as e:
        tree_configurations(mech, far)
    assert e.value.margin > 0 and e.value.t == 0.5


def test_non_finite_motion_is_rejected_with_its_time(mech):
    mo = case_study_motion(CaseStudy(), mech.params, np.array([0.0, 0.5]))
    phi = mo.phi.copy()
    phi[1, 2] = np.nan
    with pytest.raises(MotionError, match=r"phi has a non-finite value .* at sample 1 \(t = 0.5 s\)"):
        PlatformMotion(mo.t, phi, mo.dphi, mo.ddphi, mo.d, mo.dd, mo.ddd, mo.config)


def test_negative_slide_length_is_rejected(mech):
    mo = case_study_motion(CaseStudy(), mech.params, np.array([0.0]))
    with pytest.raises(MotionError, match=r"slide length d = -0\.1 m"):
        PlatformMotion(mo.t, mo.phi, mo.dphi, mo.ddphi, np.array([-0.1]), mo.dd, mo.ddd, mo.config)


def test_rotation_is_the_zyz_product():
    phi = np.array([[0.3, -0.4, 0.7]])
    R = pin.utils.rotate("z", 0.3) @ pin.utils.rotate("y", -0.4) @ pin.utils.rotate("z", 0.7)
    np.testing.assert_allclose(rotation_zyz(phi)[0], R, atol=1e-15)
