"""The engine's names that moved when it became one engine keep working from their old places for one
release: each is the very object of its new home, and reading it warns with a DeprecationWarning that
names the new home."""

from __future__ import annotations

import importlib
import re

import pytest

S, MO, C, N, L = (
    "pus3sp.closedchain.states",
    "pus3sp.closedchain.motion",
    "pus3sp.closedchain.continuation",
    "pus3sp.closedchain.closure",
    "pus3sp.closedchain.layout",
)
ONE, W = "pus3sp.closedchain.one_state", "pus3sp.closedchain.workspace"
MOVED = {
    "pus3sp.closedchain.trajectory": {
        "JointMotion": MO,
        "JointLaw": MO,
        "read_joint_motion": MO,
        "joint_motion_columns": MO,
        "ChainStates": S,
        "complete_states": S,
        "STRIDE": C,
        "MAX_INTERPOLATION_ERROR": C,
        "MAX_NEWTON": N,
        "MAX_POLISH": N,
        "Placements": L,
    },
    "pus3sp.closedchain.forces": {
        "ForceSystems": "pus3sp.closedchain.systems",
        "force_systems": "pus3sp.closedchain.systems",
        "solve_systems": "pus3sp.closedchain.solve",
    },
    "pus3sp.closedchain.state": {"Workspace": W, "ChainState": ONE, "chain_state": ONE, "cut_points": ONE},
    "pus3sp.closedchain.kinematics": {
        name: ONE
        for name in (
            "loop_residual",
            "constraint_jacobian",
            "constraint_drift",
            "dependent_velocity",
            "dependent_acceleration",
            "complete_velocity",
            "complete_acceleration",
            "solve_closure",
        )
    },
    "pus3sp.closedchain.dynamics": {
        "DEFAULT_RCOND": "pus3sp.closedchain.linalg",
        "solve_rank_revealing": "pus3sp.closedchain.linalg",
        "ExternalWrench": "pus3sp.closedchain.loads",
        **{
            name: ONE
            for name in (
                "external_forces",
                "selection_matrix",
                "ForceSystem",
                "force_system",
                "InverseDynamicsSolution",
                "inverse_dynamics",
                "solve_at",
                "joint_wrenches",
            )
        },
    },
    "pus3sp.motion.files": {
        name: MO
        for name in ("read_motion_table", "spline_derivatives", "DerivativeErrors", "TIME_COLUMN", "SPLINE_DEGREE")
    },
}
CASES = [(old, name, new) for old, table in MOVED.items() for name, new in table.items()]


@pytest.mark.parametrize(("old", "name", "new"), CASES, ids=[f"{o.rsplit('.', 1)[1]}.{n}" for o, n, _ in CASES])
def test_a_moved_name_is_its_new_homes_object_and_warns(old, name, new):
    module = importlib.import_module(old)
    with pytest.warns(DeprecationWarning, match=re.escape(f"{old}.{name} moved to {new}.{name}")):
        value = getattr(module, name)
    assert value is getattr(importlib.import_module(new), name)


@pytest.mark.parametrize("old", sorted(MOVED))
def test_a_name_that_never_was_there_is_an_attribute_error(old):
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        _ = importlib.import_module(old).no_such_name
