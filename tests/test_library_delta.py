"""The Delta robot generated from parameters (three actuated arms, parallelogram forearms), checked independently.

Independent checks: Newton-Euler body by body in numpy (``delta_reference.py``), Pinocchio's forward
constrained dynamics driven by the computed torques, and the power balance; the parallelograms keep
the platform from turning. A vertical motion through the configuration where the three forearms'
directions are coplanar (the arms cannot hold a force normal to that plane) is located and classified.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import delta_reference as ref
from closedchain_reference import forward_round_trip, motion, periodic_law, power_balance_errors
from pus3sp.closedchain.forces import trajectory_inverse_dynamics
from pus3sp.closedchain.motion import JointMotion
from pus3sp.closedchain.singular import SingularKind
from pus3sp.library import DeltaParams, build_delta

P = DeltaParams()
H = 1e-3
T = np.arange(0.0, 1.0 + H / 2, H)
PLATFORM = ("px", "py", "pz")
ARMS = ("arm1", "arm2", "arm3")


def _newton_euler(p: DeltaParams) -> ref.Delta:
    a, w = p.arm_length, p.arm_width
    return ref.Delta(
        Rb=p.base_radius,
        rp=p.platform_radius,
        La=a,
        Lf=p.rod_length,
        h=0.5 * p.rod_spacing,
        ma=p.arm_mass,
        Ia_axis=p.arm_mass * (a**2 + w**2) / 12.0 + p.arm_mass * (a / 2) ** 2,  # bar about its pivot
        ra=a / 2,
        mf=p.rod_mass,
        If=np.diag([p.rod_mass * p.rod_length**2 / 12.0] * 2 + [p.rod_mass * p.rod_radius**2 / 2.0]),
        mp=p.platform_mass,
        phi=p.leg_angles,
        elbow=p.elbow,
        home=np.array(p.home),
        g=p.g,
    )


@pytest.fixture(scope="module")
def platform_motion():
    """The platform moved along a 3-D Lissajous path (the arms follow)."""
    chain = build_delta(P)
    law = periodic_law(PLATFORM, [0.05, -0.04, 0.06], omega=2 * math.pi)
    return chain, trajectory_inverse_dynamics(chain, motion(PLATFORM, T, law))


@pytest.fixture(scope="module")
def arm_motion(platform_motion):
    """The same path as a motion of the actuated arms (the default independent joints): the forward
    kinematics is solved by the state completion."""
    chain, f = platform_motion
    idx = chain.v_indices(ARMS)
    st = f.states
    jm = JointMotion(ARMS, st.t[::10], st.x[::10][:, idx], st.v[::10][:, idx], st.a[::10][:, idx])
    return chain, f, trajectory_inverse_dynamics(chain, jm)


def test_arm_torques_equal_newton_euler_body_by_body(platform_motion, measured):
    """Newton-Euler of the six rods, the platform and the arms (42 unknown joint forces and moments,
    the torques from the arms' axial moment balance) vs the generic solve: round-off only; bound
    1e-8 N m."""
    chain, f = platform_motion
    ne = _newton_euler(P)
    xyz = chain.v_indices(PLATFORM)
    worst = 0.0
    for k in range(0, len(T), 20):
        tau = ref.torques(ne, np.array(P.home) + f.states.x[k, xyz], f.states.v[k, xyz], f.states.a[k, xyz])
        worst = max(worst, float(np.max(np.abs(tau - f.u[k]))))
    assert f.is_valid() and not f.singularities
    assert np.max(np.abs(f.u)) > 0.5
    measured("delta_Nm", worst)
    assert worst <= 1e-8


def test_parallelograms_keep_the_platform_from_turning(platform_motion):
    """rx, ry, rz are dependent joints of the completion; the closures keep them at zero (round-off)."""
    chain, f = platform_motion
    assert np.max(np.abs(f.states.q[:, chain.v_indices(("rx", "ry", "rz"))])) <= 1e-12


def test_arms_as_independent_joints_give_the_same_state_and_torques(arm_motion):
    """The forward kinematics (platform from the arms, Newton on the closure) reproduces the platform's
    path and the same torques: the state and the force solve do not depend on the choice of the
    independent joints."""
    _chain, f, g = arm_motion
    assert g.is_valid()
    np.testing.assert_allclose(g.states.q, f.states.q[::10], atol=1e-11)
    np.testing.assert_allclose(g.u, f.u[::10], atol=1e-8)


def test_forward_dynamics_with_the_torques_reproduces_the_motion(platform_motion):
    """constraintDynamics (the 18 closure rows are independent: mu = 0 would do; a tiny mu changes
    nothing) driven by the three torques gives back the 21 accelerations and the 18 elbow forces."""
    _, f = platform_motion
    da, dl = forward_round_trip(f, range(0, len(T), 100), mu=1e-12)
    assert da <= 1e-8 and dl <= 1e-8


def test_arm_powers_equal_the_rate_of_mechanical_energy(platform_motion):
    _, f = platform_motion
    fine, coarse = power_balance_errors(f, H)
    assert fine <= 1e-5 and fine <= coarse / 10


SHORT = DeltaParams(rod_length=0.3, home=(0.05, 0.0, -0.205))


def _rod_directions(p: DeltaParams, Pc: np.ndarray) -> np.ndarray:
    """Unit forearm directions d_i (3, 3), from the closed-form inverse kinematics of the reference."""
    ne = _newton_euler(p)
    out = []
    for i in range(3):
        e, _ = ref._axes(p.leg_angles[i])
        th = ref.arm_angle(ne, i, Pc)
        C = p.base_radius * e + p.arm_length * (math.cos(th) * e - math.sin(th) * ref.Z)
        out.append((C - Pc - p.platform_radius * e) / p.rod_length)
    return np.array(out)


def test_coplanar_forearms_are_a_located_parallel_singularity():
    """The platform rises at 0.2 m/s off-centre (x = 0.05 m); the forearms' directions become coplanar
    where det[d1 d2 d3] = 0 (closed form + a root finder, to 1e-15 m); the instant found between samples
    agrees to 1e-9 s and is parallel."""
    from scipy.optimize import brentq

    chain = build_delta(SHORT)
    v = 0.2
    z0 = SHORT.home[2]
    z_s = brentq(lambda z: np.linalg.det(_rod_directions(SHORT, np.array([0.05, 0.0, z]))), -0.2, -0.19, xtol=1e-15)
    t_s = (z_s - z0) / v
    t = np.arange(0.0, 0.1 + H / 2, H)

    def law(tt):
        tt = np.asarray(tt, dtype=float)[:, None]
        z = 0 * tt
        return np.hstack([z, z, v * tt]), np.hstack([z, z, v + z]), np.hstack([z, z, z])

    f = trajectory_inverse_dynamics(chain, motion(PLATFORM, t, law))
    (s,) = f.singularities
    assert s.kind is SingularKind.PARALLEL
    assert abs(s.t_s - t_s) <= 1e-9
    assert f.singular[int(np.argmin(np.abs(t - t_s)))] == "parallel"


def test_joint_wrenches_project_onto_the_joint_forces_and_vanish_on_the_free_platform(platform_motion):
    """Every tree joint's wrench (RNEA's minus the elbow forces acting on its subtree): its component along
    the joint's axis is the joint's generalized force (the arm torque for an arm, zero for the passive
    rod and platform joints), and through ``px`` (the first of the platform's six passive joints, which
    span every motion) the base transmits nothing at all: all six components vanish. Round-off ~1e-12
    N against wrenches ~10 N."""
    chain, f = platform_motion
    model = chain.model
    arm_idx = {name: i for i, name in enumerate(f.unknown)}
    for j in range(1, model.njoints):
        name = str(model.names[j])
        w = f.joint_wrench[name]
        axis = model.joints[j].shortname()[-1]  # RX, RY, RZ, PX, PY, PZ: the axis in the joint frame
        k = "XYZ".index(axis)
        along = w[:, 3 + k] if model.joints[j].shortname().startswith("JointModelR") else w[:, k]
        expected = f.u[:, arm_idx[name]] if name in arm_idx else 0.0
        assert np.max(np.abs(along - expected)) <= 1e-10, name
    assert np.max(np.abs(f.joint_wrench["px"])) <= 1e-10
    assert np.max(np.abs(f.joint_wrench["rod11_a"][:, :3])) > 0.1  # the rods do carry force
