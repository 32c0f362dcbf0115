"""The trajectory engine reads Pinocchio's placements and joint wrenches through live block views.

Pinocchio keeps ``data.oMi`` and ``data.f`` as contiguous vectors; one numpy view over each replaces a
copy per joint and per sample. The layout is not Pinocchio's API, so the engine checks it and falls
back to reading joint by joint: both routes must give the same numbers, bit for bit, since they copy
the same doubles.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from closedchain_reference import motion, periodic_law
from pus3sp.closedchain.forces import trajectory_inverse_dynamics
from pus3sp.closedchain.workspace import default_workspace, forget_default_workspace, live_rows
from pus3sp.library import DeltaParams, build_delta

PLATFORM = ("px", "py", "pz")
T = np.linspace(0.0, 0.5, 201)


@pytest.fixture()
def delta():
    return build_delta(DeltaParams())


def _delta_forces(chain):
    law = periodic_law(PLATFORM, [0.05, -0.04, 0.06], omega=2 * math.pi)
    return trajectory_inverse_dynamics(chain, motion(PLATFORM, T, law))


def test_the_placement_view_holds_every_joint_placement_after_any_later_pass(delta):
    cache = default_workspace(delta)
    assert cache.block is not None  # Pinocchio 4.1 stores oMi contiguously
    model, data = delta.model, cache.data
    q = pin.integrate(model, pin.neutral(model), np.full(model.nv, -0.2))
    pin.computeJointJacobians(model, data, q)
    for j in range(model.njoints):
        M = data.oMi[j]
        np.testing.assert_array_equal(cache.block[j, :9].reshape(3, 3).T, M.rotation)
        np.testing.assert_array_equal(cache.block[j, 9:], M.translation)


def test_the_force_view_holds_every_rnea_joint_wrench(delta):
    cache = default_workspace(delta)
    assert cache.forces is not None
    model, data = delta.model, cache.data
    q = pin.integrate(model, pin.neutral(model), np.full(model.nv, 0.1))
    pin.rnea(model, data, q, np.ones(model.nv), -np.ones(model.nv))
    for j in range(model.njoints):
        np.testing.assert_array_equal(cache.forces[j], data.f[j].vector)


def test_the_views_cannot_be_written_through(delta):
    cache = default_workspace(delta)
    with pytest.raises(ValueError):
        cache.block[1, 0] = 0.0
    with pytest.raises(ValueError):
        cache.forces[1, 0] = 0.0


def test_views_that_are_not_evenly_spaced_are_refused():
    rows = np.zeros((4, 12))
    views = [rows[0], rows[1], rows[3]]  # a gap between the second and the third
    assert live_rows(views, 12) is None
    assert live_rows([rows[0], rows[1], rows[2]], 12) is not None


def test_reading_joint_by_joint_gives_the_same_states_and_forces_bit_for_bit(delta):
    with_views = _delta_forces(delta)
    cache = default_workspace(delta)
    cache.block, cache.forces = None, None
    try:
        without = _delta_forces(delta)
    finally:
        forget_default_workspace(delta)  # the next user rebuilds the views
    for name in ("q", "v", "a", "J", "gamma", "cut_points", "closure_residual"):
        np.testing.assert_array_equal(getattr(without.states, name), getattr(with_views.states, name), err_msg=name)
    np.testing.assert_array_equal(without.u, with_views.u)
    np.testing.assert_array_equal(without.lam, with_views.lam)
    for joint, wrench in with_views.joint_wrench.items():
        np.testing.assert_array_equal(without.joint_wrench[joint], wrench, err_msg=joint)
