"""The generic closed-chain API: weld cuts, Pinocchio's two constraint APIs, state completion and its errors.

Every check compares two routes that share no step: a loop cut at a weld vs the same mechanism cut at
a pin; the trajectory engine's batched kinematics vs the single-sample Pinocchio path
(``chain_state``, ``getConstraintsJacobian``); the legacy and anchor constraint models; forward
kinematics vs inverse kinematics.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from closedchain_reference import motion, periodic_law
from pus3sp.closedchain import (
    JointMotion,
    complete_states,
    constraint_models,
    load_closed_chain,
    trajectory_inverse_dynamics,
)
from pus3sp.closedchain.one_state import chain_state
from pus3sp.closedchain.workspace import Workspace
from pus3sp.errors import ClosureError, ModelError, MotionError, URDFError
from pus3sp.library import DeltaParams, FiveBarParams, FourBarParams, build_delta, build_fivebar, build_fourbar
from pus3sp.library.planar import AXIS, _planar_rotation
from pus3sp.library.urdf import UrdfWriter, bar_inertia, rot_y

P = FourBarParams()
T = np.linspace(0.0, 0.5, 101)


def weld_cut_fourbar(p: FourBarParams) -> str:
    """The four-bar with the pin at C kept as a tree joint and the coupler cut in its middle M by a weld:
    coupler half a hangs from the crank at B, half b from the rocker at C (a uniform coupler split into
    two uniform halves: the same mass, centre of mass and inertia)."""
    t2, t3, t4 = p.assembly()
    b, m = p.coupler.length, p.coupler.mass
    half = bar_inertia(m / 2, b / 2, p.width, (m / 2) * (b / 2) ** 2 / 12.0)
    w = UrdfWriter("fourbar_weld")
    w.link("ground")
    for name, link in (("crank_link", p.crank), ("rocker_link", p.rocker)):
        w.link(name, mass=link.mass, com=(link.r, 0, 0), inertia=bar_inertia(link.mass, link.length, p.width, link.I))
    w.link("coupler_a", mass=m / 2, com=(b / 4, 0, 0), inertia=half)
    w.link("coupler_b", mass=m / 2, com=(b / 4, 0, 0), inertia=half)
    w.joint("crank", "revolute", "ground", "crank_link", (0, 0, 0), _planar_rotation(t2), AXIS)
    w.joint("coupler", "revolute", "crank_link", "coupler_a", (p.crank.length, 0, 0), _planar_rotation(t3 - t2), AXIS)
    w.joint("rocker", "revolute", "ground", "rocker_link", (p.ground, 0, 0), _planar_rotation(t4), AXIS)
    # coupler_b's x points from C back to B
    w.joint(
        "pin_C",
        "revolute",
        "rocker_link",
        "coupler_b",
        (p.rocker.length, 0, 0),
        _planar_rotation(t3 + math.pi - t4),
        AXIS,
    )
    # coupler_b's cut frame turned by pi about the plane's normal (y) onto coupler_a's
    w.loop_joint("M", "fixed", "coupler_a", (b / 2, 0, 0), "coupler_b", (b / 2, 0, 0), rpy2=(0.0, math.pi, 0.0))
    w.transmission("crank")
    return w.text()


@pytest.fixture(scope="module")
def crank_law():
    return periodic_law(["crank"], [0.8], drift=[3.0])


def test_weld_cut_through_the_coupler_gives_the_torque_of_the_pin_cut(crank_law):
    """Same mechanism, different spanning trees and cuts (a 6-row weld vs a 3-row point): the crank
    torque agrees to round-off (1e-10 N m; torques ~1 N m) and the weld's moment about the plane's
    normal is determined while its out-of-plane components are not."""
    pin_cut = trajectory_inverse_dynamics(build_fourbar(P), motion(["crank"], T, crank_law))
    chain = load_closed_chain(weld_cut_fourbar(P))
    chain.model.gravity = pin.Motion(np.array([0, 0, -P.g]), np.zeros(3))
    weld = trajectory_inverse_dynamics(chain, motion(["crank"], T, crank_law))
    assert chain.constraints[0].type == pin.ContactType.CONTACT_6D and chain.nc == 6
    assert weld.is_valid() and pin_cut.is_valid()
    assert np.max(np.abs(weld.u - pin_cut.u)) <= 1e-10
    assert weld.undetermined == ("M.fy", "M.mx", "M.mz")
    assert np.all(np.isfinite(weld.loop_wrench("M")[:, [0, 2, 4]]))


def test_weld_jacobian_and_drift_match_pinocchio_contact_6d(crank_law):
    """On the closure the trajectory engine's 6-row loop Jacobian equals Pinocchio's CONTACT_6D
    LOCAL_WORLD_ALIGNED one, and J a + gamma = 0 holds with Pinocchio's own drift (the classical
    accelerations of the two weld frames)."""
    chain = load_closed_chain(weld_cut_fourbar(P))
    st = complete_states(chain, motion(["crank"], T, crank_law))
    model = chain.model
    data = model.createData()
    cms, cds = chain.constraint_list(), chain.create_constraint_datas()
    for k in (0, 40, 100):
        pin.computeJointJacobians(model, data, st.q[k])
        for cm, cd in zip(cms, cds):
            cm.calc(model, data, cd)
        J = pin.getConstraintsJacobian(model, data, cms, cds)
        np.testing.assert_allclose(st.J[k], J, atol=1e-12)
        pin.forwardKinematics(model, data, st.q[k], st.v[k], st.a[k])
        cm = cms[0]
        a1 = pin.getFrameClassicalAcceleration(model, data, cm.joint1_id, cm.joint1_placement, pin.LOCAL_WORLD_ALIGNED)
        a2 = pin.getFrameClassicalAcceleration(model, data, cm.joint2_id, cm.joint2_placement, pin.LOCAL_WORLD_ALIGNED)
        assert np.max(np.abs(a1.vector - a2.vector)) <= 1e-10


def test_batched_kinematics_equal_the_single_sample_chain_state():
    """The engine forms J and gamma from the joint Jacobians and their time variation, batched; the
    single-sample path (``chain_state``: getConstraintsJacobian after calc, classical accelerations)
    must give the same at every state (Delta: 18 rows, 21 joints)."""
    chain = build_delta(DeltaParams())
    law = periodic_law(("px", "py", "pz"), [0.04, 0.03, -0.05])
    st = complete_states(chain, motion(("px", "py", "pz"), np.linspace(0, 0.3, 31), law))
    ws = Workspace.for_chain(chain)
    for k in range(0, 31, 10):
        ref = chain_state(chain, ws, st.q[k], st.v[k])
        np.testing.assert_allclose(st.J[k], ref.J, atol=1e-12)
        np.testing.assert_allclose(st.gamma[k], ref.gamma, atol=1e-11)
        np.testing.assert_allclose(st.cut_points[k, :, 0], ref.p1, atol=1e-14)


@pytest.mark.parametrize("build", [build_delta, lambda: load_closed_chain(weld_cut_fourbar(P))], ids=["delta", "weld"])
def test_legacy_and_anchor_constraints_agree(build):
    """Built from the same loop joints: J_anchor = -J_legacy(LOCAL) on the closure (the anchor residual is
    R1^T (p2 - p1)); J_legacy(LOCAL) = R1^T J_legacy(LWA) row block by row block; the inverse dynamics
    solved with either Jacobian gives the same actuator forces (1e-10) and multipliers that map onto
    each other (lambda_anchor = -R1^T lambda_LWA)."""
    chain = build()
    model = chain.model
    data = model.createData()
    joints = chain.actuated if chain.actuated != ("crank",) else ("crank",)
    law = periodic_law(joints, [0.2] * len(joints))
    st = complete_states(chain, motion(joints, np.array([0.13]), law))
    q, v, a = st.q[0], st.v[0], st.a[0]
    legacy = constraint_models(chain, "legacy", "local")
    lwa = constraint_models(chain, "legacy")
    anchor = constraint_models(chain, "anchor")
    pin.computeJointJacobians(model, data, q)
    jac = {}
    for name, cms in (("local", legacy), ("lwa", lwa), ("anchor", anchor)):
        cds = [cm.createData() for cm in cms]
        for cm, cd in zip(cms, cds):
            cm.calc(model, data, cd)
        jac[name] = pin.getConstraintsJacobian(model, data, cms, cds)
    np.testing.assert_allclose(jac["anchor"], -jac["local"], atol=1e-12)
    rot = []
    for cm in lwa:
        R1 = (data.oMi[cm.joint1_id] * cm.joint1_placement).rotation
        rot += [R1] * (int(cm.residualSize()) // 3)
    Rt = np.zeros((chain.nc, chain.nc))
    for i, R in enumerate(rot):
        Rt[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = R.T
    np.testing.assert_allclose(jac["local"], Rt @ jac["lwa"], atol=1e-12)
    tau = pin.rnea(model, data, q, v, a)
    S = np.zeros((len(chain.actuated), model.nv))
    S[np.arange(S.shape[0]), chain.v_indices(chain.actuated)] = 1.0
    sol = {n: np.linalg.lstsq(np.hstack([S.T, J.T]), tau, rcond=1e-10)[0] for n, J in jac.items()}
    na = S.shape[0]
    np.testing.assert_allclose(sol["anchor"][:na], sol["lwa"][:na], atol=1e-10)
    np.testing.assert_allclose(sol["anchor"][na:], -Rt @ sol["lwa"][na:], atol=1e-9)


def test_constraint_models_refuse_unknown_api_and_frame():
    chain = build_fourbar(P)
    with pytest.raises(ValueError, match="api="):
        constraint_models(chain, "new")
    with pytest.raises(ValueError, match="frame="):
        constraint_models(chain, "legacy", "world")


# --- state completion -----------------------------------------------------------------------------


def test_arms_of_the_delta_solve_its_forward_kinematics():
    """Completing the state from the actuated arms (the default) is the Delta's forward kinematics:
    the platform position it finds puts every arm at its closed-form inverse-kinematics angle."""
    p = DeltaParams()
    chain = build_delta(p)
    th0 = p.arm_angles(np.array(p.home))
    target = np.array(p.home) + np.array([0.03, -0.02, 0.04])
    q_arms = p.arm_angles(target) - th0
    jm = JointMotion(("arm1", "arm2", "arm3"), np.array([0.0]), q_arms[None], np.zeros((1, 3)), np.zeros((1, 3)))
    st = complete_states(chain, jm)
    np.testing.assert_allclose(st.x[0, chain.v_indices(("px", "py", "pz"))], target - np.array(p.home), atol=1e-12)


def test_unreachable_values_name_the_sample():
    chain = build_fourbar(P)
    t = np.linspace(0.0, 1.0, 11)

    def law(tt):  # the rocker driven beyond its range from sample 6 on
        tt = np.asarray(tt)[:, None]
        return 2.0 * tt, 2.0 + 0 * tt, 0 * tt

    with pytest.raises(ClosureError, match=r"sample \d+ \(t = 0\.\d+ s\)"):
        complete_states(chain, motion(["rocker"], t, law))


def test_too_few_independent_joints_do_not_determine_the_state():
    """The five-bar has two degrees of freedom: one crank alone leaves it free (the planar loop's
    three rows have rank two)."""
    chain = build_fivebar(FiveBarParams())
    jm = JointMotion(("crank1",), np.array([0.0, 0.1]), np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1)))
    with pytest.raises(ClosureError, match="do not determine the state"):
        complete_states(chain, jm)


def test_independent_joint_must_exist():
    chain = build_fourbar(P)
    jm = JointMotion(("knee",), np.array([0.0]), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))
    with pytest.raises(ModelError, match="no joint named 'knee'"):
        complete_states(chain, jm)


def test_joint_motion_checks_shapes_and_values():
    with pytest.raises(MotionError, match=r"q has shape \(2, 2\); expected \(2, 1\)"):
        JointMotion(("a",), np.array([0.0, 1.0]), np.zeros((2, 2)), np.zeros((2, 1)), np.zeros((2, 1)))
    with pytest.raises(MotionError, match="v of joint 'a' is not finite at sample 1"):
        JointMotion(("a",), np.array([0.0, 1.0]), np.zeros(2), np.array([0.0, np.nan]), np.zeros(2))


def test_from_samples_interpolates_through_the_samples_exactly():
    """Between samples a from_samples motion is the quintic Hermite interpolant: at the samples it
    returns their values, velocities and accelerations."""
    t = np.linspace(0.0, 1.0, 21)
    q, v, a = np.sin(t), np.cos(t), -np.sin(t)
    jm = JointMotion.from_samples(("a",), t, q, v, a)
    qq, vv, aa = jm.evaluate(t)
    np.testing.assert_allclose(qq[:, 0], q, atol=1e-15)
    np.testing.assert_allclose(vv[:, 0], v, atol=1e-13)
    np.testing.assert_allclose(aa[:, 0], a, atol=1e-11)
    mid = jm.evaluate(np.array([0.525]))[0][0, 0]
    assert abs(mid - math.sin(0.525)) < 1e-10


def test_loader_refuses_a_weld_whose_frames_are_turned():
    text = weld_cut_fourbar(P).replace(f'rpy="0.0 {math.pi!r} 0.0"', 'rpy="0.0 3.1 0.0"')
    assert "3.1 0.0" in text
    with pytest.raises(URDFError, match=r"<loop_joint name='M' type='fixed'>: the cut frames .* are turned"):
        load_closed_chain(text)


def test_rot_y_is_a_rotation():
    R = rot_y(0.3)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
