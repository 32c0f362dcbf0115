"""Generic closed-chain machinery: any URDF tree with ``<loop_joint>`` cuts and ``<transmission>`` actuators.

The trajectory API (docs/closedchain.md)::

    chain = load_closed_chain("mechanism.urdf")
    motion = JointMotion.from_function(["crank"], t, law)      # the independent joints' motion
    forces = trajectory_inverse_dynamics(chain, motion)        # actuator forces, cut wrenches, singularities

Modules: :mod:`~pus3sp.closedchain.loops` (the URDF elements), :mod:`~pus3sp.closedchain.model`
(:class:`ClosedChain`), :mod:`~pus3sp.closedchain.trajectory` (state completion along a trajectory),
:mod:`~pus3sp.closedchain.forces` (inverse dynamics along a trajectory), :mod:`~pus3sp.closedchain.singular`
(classification), and the single-sample tools :mod:`~pus3sp.closedchain.state`,
:mod:`~pus3sp.closedchain.kinematics`, :mod:`~pus3sp.closedchain.dynamics`.
"""

from pus3sp.closedchain.chain import ClosedChain, constraint_models
from pus3sp.closedchain.forces import (
    ChainForces,
    ForceSystems,
    force_systems,
    solve_systems,
    trajectory_inverse_dynamics,
)
from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.closedchain.singular import ChainSingularity, SingularKind
from pus3sp.closedchain.trajectory import ChainStates, JointMotion, complete_states, read_joint_motion

__all__ = [
    "ChainForces",
    "ChainSingularity",
    "ChainStates",
    "ClosedChain",
    "ForceSystems",
    "JointMotion",
    "SingularKind",
    "complete_states",
    "constraint_models",
    "force_systems",
    "load_closed_chain",
    "read_joint_motion",
    "solve_systems",
    "trajectory_inverse_dynamics",
]
