"""Balls and free bodies in the tree run through the whole engine.

The library's four-bar is mounted on a ball joint (or a free-flyer) whose body is welded to the world by a
cut: the mechanism is the fixed four-bar, written with a three- (or six-) dof joint in its tree and a weld
cut holding it. Its crank torque must be the fixed four-bar's, and the weld's force on the base must be what
Newton's law asks of the whole mechanism, sum m (a_G - g), from Pinocchio's centre-of-mass acceleration
(not the engine). Both chains are built in the test, joint by joint, from the library four-bar's own model.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
import pytest

from closedchain_reference import motion, periodic_law
from pus3sp.closedchain import ClosedChain, trajectory_inverse_dynamics
from pus3sp.closedchain.chain import CutSide, LoopJoint, rigid_constraint
from pus3sp.closedchain.layout import from_q, retract, to_q
from pus3sp.closedchain.workspace import chain_layout
from pus3sp.library import build_fourbar

T = np.linspace(0.0, 1.0, 101)
LAW = periodic_law(["crank"], [0.6], omega=2 * math.pi)
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def mounted_fourbar(root: pin.JointModel) -> ClosedChain:
    """The library four-bar with its ground body on ``root`` (at the world origin), welded to the world."""
    fixed = build_fourbar()
    src = fixed.model
    model = pin.Model()
    model.gravity = src.gravity
    base = model.addJoint(0, root, pin.SE3.Identity(), "mount")
    model.appendBodyToJoint(base, pin.Inertia(0.5, np.zeros(3), np.diag([1e-3, 1e-3, 1e-3])), pin.SE3.Identity())
    model.addBodyFrame("base", base, pin.SE3.Identity(), 0)
    model.addBodyFrame("world_anchor", 0, pin.SE3.Identity(), 0)
    ids = {0: base}
    for j in range(1, src.njoints):
        ids[j] = model.addJoint(ids[src.parents[j]], src.joints[j], src.jointPlacements[j], str(src.names[j]))
        model.appendBodyToJoint(ids[j], src.inertias[j], pin.SE3.Identity())
    for f in src.frames:
        if f.type == pin.FrameType.BODY:
            model.addBodyFrame(str(f.name), ids[int(f.parentJoint)], f.placement, 0)
    origin = (0.0, 0.0, 0.0)
    loops = (
        *fixed.loops,
        LoopJoint("W", "fixed", CutSide("base", origin, origin), CutSide("world_anchor", origin, origin)),
    )
    constraints = tuple(rigid_constraint(model, lj, LWA) for lj in loops)
    return ClosedChain(model, pin.GeometryModel(), loops, constraints, ("crank",), "")


@pytest.fixture(scope="module")
def fixed_forces():
    return trajectory_inverse_dynamics(build_fourbar(), motion(["crank"], T, LAW))


@pytest.mark.parametrize("root", [pin.JointModelSpherical(), pin.JointModelFreeFlyer()], ids=["ball", "free"])
def test_a_mounted_fourbar_gives_the_fixed_fourbars_crank_torque(root, fixed_forces):
    chain = mounted_fourbar(root)
    forces = trajectory_inverse_dynamics(chain, motion(["crank"], T, LAW))
    assert forces.is_valid() and not forces.singularities
    # the same mechanism: the torques agree to the round-off of the solves (conditioning ~10, torques ~1 N m)
    np.testing.assert_allclose(forces.u, fixed_forces.u, atol=1e-10)


def test_the_weld_holds_the_free_mechanism_as_newtons_law_says():
    """A free body transmits nothing: the world's force on the base (the weld's lambda on link1, the base) is
    sum m_i (a_Gi - g) over every body, from Pinocchio's centre of mass and its acceleration (centerOfMass
    with q, v, a)."""
    chain = mounted_fourbar(pin.JointModelFreeFlyer())
    forces = trajectory_inverse_dynamics(chain, motion(["crank"], T, LAW))
    model = chain.model
    data = model.createData()
    mass = sum(model.inertias[j].mass for j in range(1, model.njoints))
    st = forces.states
    weld = forces.loop_wrench("W", on="link1")[:, :3]
    for n in range(0, len(st), 10):
        pin.centerOfMass(model, data, st.q[n], st.v[n], st.a[n])
        expected = mass * (data.acom[0] - model.gravity.linear)
        np.testing.assert_allclose(weld[n], expected, atol=1e-9)


def test_ball_coordinates_round_trip_and_retract_as_pinocchios_integrate():
    """x <-> q for a ball and a free body, and a velocity-space step as pin.integrate takes it."""
    rng = np.random.default_rng(3)
    for root in (pin.JointModelSpherical(), pin.JointModelFreeFlyer()):
        chain = mounted_fourbar(root)
        model, L = chain.model, chain_layout(chain)
        q = np.array([pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)) for _ in range(5)])
        x = from_q(L, q)
        back = to_q(L, x)
        for n in range(5):
            assert np.max(np.abs(pin.difference(model, q[n], back[n]))) <= 1e-12
        dv = rng.normal(scale=0.1, size=(5, model.nv))
        moved = to_q(L, retract(L, x, np.arange(model.nv), dv))
        for n in range(5):
            # the retraction is first-order exact (a free body's position moves by R v, pin.integrate along
            # the screw, R V(d omega) v with V = I + [d omega]x / 2 + ...): they differ by |d omega x v| / 2
            gap = pin.difference(model, pin.integrate(model, q[n], dv[n]), moved[n])
            assert np.max(np.abs(gap)) <= 0.5 * np.linalg.norm(dv[n]) ** 2 + 1e-12
            rot = L.rot_x[-1]
            np.testing.assert_allclose(gap[rot], 0.0, atol=1e-12)  # rotations compose exactly


def test_a_ball_mount_shares_the_worlds_force_with_the_weld_so_the_weld_force_is_undetermined():
    """The ball joint and the weld both hold the base's position: how the world's force splits between them is
    statically indeterminate, so the weld's force is not determined (its moment, which the ball cannot carry,
    is); the crank torque is unaffected."""
    forces = trajectory_inverse_dynamics(mounted_fourbar(pin.JointModelSpherical()), motion(["crank"], T, LAW))
    assert {"W.fx", "W.fy", "W.fz"} <= set(forces.undetermined)
    assert not {"W.mx", "W.mz"} & set(forces.undetermined)
    assert np.all(np.isfinite(forces.u))


def ball_coupler_fourbar(com_offset: float = 0.0, axis: int = 2) -> ClosedChain:
    """The library four-bar with the coupler hung from the crank by a ball joint instead of a revolute: the
    loop still closes at C, and the coupler can spin about its own axis B-C (a free motion the crank leaves).
    ``com_offset`` moves the coupler's centre of mass off that axis [m], along its frame's ``axis`` (2: z, in
    the mechanism's plane; 1: y, out of it, where the weight has a moment about B-C)."""
    fixed = build_fourbar()
    src = fixed.model
    model = pin.Model()
    model.gravity = src.gravity
    ids = {0: 0}
    for j in range(1, src.njoints):
        joint = pin.JointModelSpherical() if str(src.names[j]) == "coupler" else src.joints[j]
        ids[j] = model.addJoint(ids[src.parents[j]], joint, src.jointPlacements[j], str(src.names[j]))
        Y = src.inertias[j]
        if str(src.names[j]) == "coupler" and com_offset:
            Y = pin.Inertia(Y.mass, Y.lever + com_offset * np.eye(3)[axis], Y.inertia)
        model.appendBodyToJoint(ids[j], Y, pin.SE3.Identity())
    for f in src.frames:
        if f.type == pin.FrameType.BODY:
            model.addBodyFrame(str(f.name), ids[int(f.parentJoint)], f.placement, 0)
    constraints = tuple(rigid_constraint(model, lj, LWA) for lj in fixed.loops)
    return ClosedChain(model, pin.GeometryModel(), fixed.loops, constraints, ("crank",), "")


def test_a_coupler_spinning_between_two_balls_is_named_held_and_gives_the_revolute_torque(fixed_forces):
    """A bar whose centre of mass lies on its axis needs no torque to keep it from spinning (its inertia is
    symmetric about the axis, its weight passes through it): the spin is held, named, and the crank torque
    is the four-bar's with a revolute at B."""
    chain = ball_coupler_fourbar()
    forces = trajectory_inverse_dynamics(chain, motion(["crank"], T, LAW))
    ((joints, holding),) = forces.held_free_motions
    assert "coupler" in joints
    assert holding <= 1e-6 * np.max(np.abs(forces.tau_tree))
    np.testing.assert_allclose(forces.u, fixed_forces.u, atol=1e-9)


def test_a_spin_that_gravity_drives_is_refused_with_the_weights_moment_about_the_rod():
    """At rest, 1 cm out of the plane (along y, the joints' axis), the coupler's weight m g (1 kg) has the moment
    m g e |cos phi| about its axis B-C (phi: the axis' angle from the horizontal x): the force holding the spin
    (along the ball's unit rotation about that axis) is that moment, measured with B and C from Pinocchio's
    placements, and the run is refused, the spin carried by the ball alone."""
    from pus3sp.closedchain import complete_states
    from pus3sp.errors import ModelError

    e, m, g = 0.01, build_fourbar().model.inertias[2].mass, 9.81
    chain = ball_coupler_fourbar(e, axis=1)
    t = np.linspace(0.0, 0.1, 3)

    def rest(s):
        z = np.zeros((np.size(s), 1))
        return z + 0.6, z, z

    states = complete_states(chain, motion(["crank"], t, rest), hold_free_motions=True)
    data = chain.model.createData()
    pin.forwardKinematics(chain.model, data, states.q[0])
    B = data.oMi[chain.model.getJointId("coupler")].translation
    lj = chain.loops[0]
    C = (data.oMi[chain.constraints[0].joint1_id] * chain.constraints[0].joint1_placement).translation
    assert abs(np.linalg.norm(C - B) - 0.42) <= 1e-12 and lj.name == "C"  # closed: |BC| is the coupler's length
    moment = m * g * e * abs(C[0] - B[0]) / np.linalg.norm(C - B)
    with pytest.raises(
        ModelError, match=r"not idle.*\['coupler'\] needs up to ([0-9.e+-]+) .*multi-dof joints only"
    ) as info:
        trajectory_inverse_dynamics(chain, motion(["crank"], t, rest))
    reported = float(re.search(r"needs up to ([0-9.e+-]+) ", str(info.value)).group(1))
    assert reported == pytest.approx(moment, rel=1e-3)  # the message prints 4 digits


def test_a_free_base_held_still_gives_the_fixed_torque_and_the_base_wrench_of_newtons_law():
    """The four-bar with its ground link set free (with_free_base) and held at the file's pose: the crank torque
    is the fixed four-bar's, and the base's generalized force (the world's wrench on the root link, in its frame)
    has the force sum m (a_G - g) of the whole mechanism (Pinocchio's centre of mass, not the engine)."""
    from pus3sp.closedchain import JointMotion
    from pus3sp.closedchain.base import with_free_base

    fixed = build_fourbar()
    free = with_free_base(fixed)
    names = ("crank", *free.coordinates)

    def law(t):
        q, v, a = LAW(t)
        n = q.shape[0]
        return (
            np.hstack([q, np.tile(free.pose, (n, 1))]),
            np.hstack([v, np.zeros((n, 6))]),
            np.hstack([a, np.zeros((n, 6))]),
        )

    forces = trajectory_inverse_dynamics(free.chain, JointMotion.from_function(names, T, law), unknown=names)
    assert forces.is_valid()
    np.testing.assert_allclose(
        forces.u[:, 0], trajectory_inverse_dynamics(fixed, motion(["crank"], T, LAW)).u[:, 0], atol=1e-10
    )
    model = free.chain.model
    data = model.createData()
    mass = sum(model.inertias[j].mass for j in range(1, model.njoints))
    st = forces.states
    for n in range(0, len(st), 10):
        pin.centerOfMass(model, data, st.q[n], st.v[n], st.a[n])
        # the root frame is the world's at the file pose (the ground link at the origin), so axes agree
        np.testing.assert_allclose(forces.u[n, 1:4], mass * (data.acom[0] - model.gravity.linear), atol=1e-9)


def test_an_idle_spin_is_left_out_of_the_balance_and_its_neglected_force_reported(fixed_forces):
    """1e-5 m off the axis, the coupler's weight has a moment of at most m g e ~ 8e-5 N m about it (1.3e-7 N m
    along the spin here): within the data's round-off (tol.redundancy of the largest demanded force, 3.5e-6 N
    m), so the spin is held; but above the balance's tolerance (tol.force of it), where samples were flagged
    unbalanced. No actuator or cut can
    balance that moment; it is left out of the balance (and reported as the holding force), so that every
    sample carries a force: none is flagged unbalanced, and the crank torque is the revolute four-bar's to
    the moved centre of mass's effect, O(m e (g + a) L) < 1e-4 N m (m = 0.8 kg, a < 25 m/s^2, L = 0.35 m)."""
    chain = ball_coupler_fourbar(1e-5)
    forces = trajectory_inverse_dynamics(chain, motion(["crank"], T, LAW))
    ((joints, holding),) = forces.held_free_motions
    assert "coupler" in joints and 0.0 < holding <= 0.8 * 9.81 * 1e-5
    assert np.all(forces.singular == "")
    assert forces.is_valid()
    np.testing.assert_allclose(forces.u, fixed_forces.u, atol=1e-4)
