"""One engine: a single state is the N = 1 case of the trajectory code, and external wrenches enter it once.

The trajectory path and the single-state API (:mod:`pus3sp.closedchain.one_state`) run the same passes
and the same force solve. A sample taken alone through the public API must therefore give the numbers it
has inside its trajectory bit for bit (same code, same inputs, same machine, so there is no round-off to
allow for); the single-state functions must agree with the trajectory to round-off; and an external wrench
must change the actuator force exactly as virtual work says, checked against a finite-difference velocity
of the loaded point (no code under test).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from closedchain_reference import motion, periodic_law
from pus3sp.closedchain import complete_states, trajectory_inverse_dynamics
from pus3sp.closedchain.loads import ExternalWrench
from pus3sp.closedchain.one_state import chain_state, inverse_dynamics, solve_at
from pus3sp.closedchain.states import states_at
from pus3sp.closedchain.workspace import Workspace
from pus3sp.library import DeltaParams, build_delta, build_fivebar, build_fourbar
from pus3sp.library.planar import FourBarParams

EPS = np.finfo(float).eps
T = np.linspace(0.0, 1.0, 81)


def _fourbar():
    return build_fourbar(), ("crank",), periodic_law(("crank",), [0.6], omega=2 * math.pi, offset=[math.pi / 3])


def _fivebar():
    law = periodic_law(("crank1", "crank2"), [0.3, -0.25], omega=2 * math.pi)
    return build_fivebar(), ("crank1", "crank2"), law


def _delta():
    return build_delta(DeltaParams()), ("px", "py", "pz"), periodic_law(("px", "py", "pz"), [0.04, 0.03, -0.05])


CHAINS = {"fourbar": _fourbar, "fivebar": _fivebar, "delta": _delta}


@pytest.fixture(scope="module", params=sorted(CHAINS))
def run(request):
    chain, joints, law = CHAINS[request.param]()
    m = motion(joints, T, law)
    return chain, m, trajectory_inverse_dynamics(chain, m)


@pytest.mark.parametrize("n", [0, 37, 80])
def test_a_sample_alone_gives_its_numbers_inside_the_trajectory_bit_for_bit(run, n):
    chain, _, full = run
    one = trajectory_inverse_dynamics(chain, full.states.take(np.array([n]), None))
    assert len(one) == 1
    np.testing.assert_array_equal(one.u[0], full.u[n])
    np.testing.assert_array_equal(one.lam[0], full.lam[n])
    np.testing.assert_array_equal(one.cond[0], full.cond[n])
    np.testing.assert_array_equal(one.dynamics_residual[0], full.dynamics_residual[n])
    for joint, w in full.joint_wrench.items():
        np.testing.assert_array_equal(one.joint_wrench[joint][0], w[n], err_msg=joint)


def test_states_at_the_completed_configurations_are_the_completed_states_bit_for_bit(run):
    chain, _, full = run
    st = full.states
    again = states_at(chain, st.q, st.v, st.a)
    for name in ("J", "gamma", "cut_points", "closure_residual"):
        np.testing.assert_array_equal(getattr(again, name), getattr(st, name), err_msg=name)


def test_the_single_state_solve_agrees_with_the_trajectory_to_its_conditioning(run):
    """solve_at forms the same systems at one state and solves them without the trajectory's cached
    pseudo-inverse of the dependent columns: the two backward-stable solutions differ by at most a few
    cond eps of the largest generalized force."""
    chain, _, full = run
    U = chain.v_indices(full.unknown)
    ws = Workspace(chain)
    st = full.states
    for n in (5, 40, 75):
        sol = solve_at(chain_state(chain, ws, st.q[n], st.v[n]), st.a[n], U)
        scale = max(1.0, float(np.max(np.abs(full.tau_tree[n]))))
        bound = 100 * EPS * full.cond[n] * scale
        assert np.max(np.abs(sol.u - full.u[n])) <= bound
        assert sol.dynamics_residual <= bound


def test_states_at_gives_frame_jacobians_and_drifts_of_pinocchio():
    """Against Pinocchio's own frame Jacobian and classical acceleration (LOCAL_WORLD_ALIGNED)."""
    chain, joints, law = _delta()
    st = complete_states(chain, motion(joints, T[:5], law))
    model = chain.model
    frames = [f for f in range(model.nframes) if model.frames[f].type == pin.FrameType.BODY][-3:]
    at = states_at(chain, st.q, st.v, frames=frames)
    data = model.createData()
    for n in range(len(st)):
        pin.computeJointJacobians(model, data, st.q[n])
        pin.forwardKinematics(model, data, st.q[n], st.v[n], np.zeros(model.nv))
        for f in frames:
            fr = model.frames[f]
            J = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)
            acc = pin.getFrameClassicalAcceleration(model, data, fr.parentJoint, fr.placement, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(at.frame_jacobians[f][n], J, atol=1e-13)
            np.testing.assert_allclose(at.frame_drifts[f][n], acc.vector, atol=1e-11)


def test_an_external_wrench_changes_the_crank_torque_as_virtual_work_says():
    """Power balance of the added load alone: du q_crank' + F . p' = 0, p' of the loaded point by a central
    difference of its position along the motion (Pinocchio's forward kinematics, not the engine)."""
    chain = build_fourbar(FourBarParams())
    law = periodic_law(("crank",), [0.5], omega=2 * math.pi, offset=[math.pi / 3])
    t = np.linspace(0.05, 0.95, 19)
    F = np.array([3.0, -2.0, 0.0])
    frame = "coupler_link"
    plain = trajectory_inverse_dynamics(chain, motion(("crank",), t, law))
    loaded = trajectory_inverse_dynamics(chain, motion(("crank",), t, law), wrenches={frame: ExternalWrench(tuple(F))})
    h = 1e-5
    model = chain.model
    data = model.createData()
    fid = model.getFrameId(frame)

    def point(times):
        st = complete_states(chain, motion(("crank",), times, law))
        out = []
        for q in st.q:
            pin.framesForwardKinematics(model, data, q)
            out.append(data.oMf[fid].translation.copy())
        return np.array(out)

    p_dot = (point(t + h) - point(t - h)) / (2 * h)
    crank_rate = law(t)[1][:, 0]
    du = loaded.u[:, 0] - plain.u[:, 0]
    assert np.max(np.abs(du)) > 0.1  # the premise: the load matters
    # the central difference errs by h^2 |p'''| / 6 ~ 1e-10 m/s here (|p'''| ~ 10 m/s^3), times |F| ~ 4 N
    np.testing.assert_allclose(du * crank_rate + p_dot @ F, 0.0, atol=1e-8)
    assert loaded.is_valid()


def test_the_single_state_inverse_dynamics_takes_the_same_wrench_as_the_trajectory():
    chain = build_fourbar(FourBarParams())
    law = periodic_law(("crank",), [0.5], omega=2 * math.pi, offset=[math.pi / 3])
    wrench = {"rocker_link": ExternalWrench((1.0, 2.0, 0.0), (0.0, 0.0, 0.3))}
    traj = trajectory_inverse_dynamics(chain, motion(("crank",), np.array([0.2, 0.4]), law), wrenches=wrench)
    st = traj.states
    U = chain.v_indices(traj.unknown)
    for n in range(2):
        sol = inverse_dynamics(chain, Workspace(chain), st.q[n], st.v[n], st.a[n], U, wrenches=wrench)
        assert abs(sol.u[0] - traj.u[n, 0]) <= 1e3 * EPS * max(1.0, abs(traj.u[n, 0])) * traj.cond[n]


def test_the_ground_joints_carry_the_whole_mechanisms_newton_force_in_the_plane():
    """The four-bar's two ground joints (crank at A, rocker at D) are the only supports: in the plane (x, z) the
    forces they transmit add up to sum m (a_G - g) of the moving links (Pinocchio's centre of mass, not the
    engine); the out-of-plane component is the one the undetermined cut force reaches, so it is empty."""
    chain = build_fourbar()
    forces = trajectory_inverse_dynamics(chain, motion(("crank",), T, _fourbar()[2]))
    model = chain.model
    data = model.createData()
    mass = sum(model.inertias[j].mass for j in range(1, model.njoints))
    total = forces.joint_wrench_world["crank"][:, :3] + forces.joint_wrench_world["rocker"][:, :3]
    st = forces.states
    assert np.all(np.isnan(total[:, 1]))  # y: the plane's normal
    for n in range(0, len(st), 8):
        pin.centerOfMass(model, data, st.q[n], st.v[n], st.a[n])
        expected = mass * (data.acom[0] - model.gravity.linear)
        np.testing.assert_allclose(total[n, [0, 2]], expected[[0, 2]], atol=1e-8)
