"""The Python API keeps the command line's promises: wrong shapes, types or lengths are InputErrors naming the
argument, never a raw numpy error."""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp.closedchain import JointMotion, trajectory_inverse_dynamics
from pus3sp.errors import InputError, MotionError
from pus3sp.library import build_fourbar


def test_samples_of_mismatched_lengths_are_refused_naming_the_array():
    with pytest.raises(MotionError, match=r"v has shape \(3,\); expected \(4, 1\)"):
        JointMotion.from_samples(("crank",), np.arange(4.0), np.zeros(4), np.zeros(3), np.zeros(4))


def test_complex_times_are_refused():
    with pytest.raises(MotionError, match=r"t is complex"):
        JointMotion(("crank",), np.array([0.0, 1.0j]), np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1)))


def test_a_single_string_of_joints_is_refused():
    with pytest.raises(MotionError, match=r"not one string"):
        JointMotion("crank", np.array([0.0]), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))


def test_a_path_where_a_chain_is_expected_is_refused():
    motion = JointMotion(("crank",), np.array([0.0]), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))
    with pytest.raises(InputError, match=r"chain is a str, not a ClosedChain"):
        trajectory_inverse_dynamics("fourbar.urdf", motion)  # type: ignore[arg-type]


def test_a_start_configuration_of_the_wrong_length_is_refused():
    motion = JointMotion(("crank",), np.array([0.0]), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros((1, 1)))
    with pytest.raises(InputError, match=r"q0 has shape \(2,\); expected \(3,\)"):
        trajectory_inverse_dynamics(build_fourbar(), motion, q0=np.zeros(2))


def test_known_forces_of_the_wrong_shape_are_refused():
    motion = JointMotion(("crank",), np.array([0.0, 0.1]), np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1)))
    with pytest.raises(InputError, match=r"tau_known has shape \(2, 2\); expected \(2, 3\)"):
        trajectory_inverse_dynamics(build_fourbar(), motion, tau_known=lambda st: np.zeros((2, 2)))
