"""The generic closed-chain core: any Pinocchio tree with loop-closing cuts, one engine batched over samples.

The trajectory API (docs/closedchain.md)::

    chain = load_closed_chain("mechanism.urdf")                # URDF with <loop_joint>, or MJCF
    motion = JointMotion.from_function(["crank"], t, law)      # the independent joints' motion
    forces = trajectory_inverse_dynamics(chain, motion)        # actuator forces, cut wrenches, singularities

The modules follow the data: :mod:`~pus3sp.closedchain.chain` (:class:`ClosedChain`),
:mod:`~pus3sp.closedchain.formats` (readers and writer), :mod:`~pus3sp.closedchain.motion`
(:class:`JointMotion`), :mod:`~pus3sp.closedchain.workspace` (the Pinocchio passes),
:mod:`~pus3sp.closedchain.cuts`, :mod:`~pus3sp.closedchain.closure`,
:mod:`~pus3sp.closedchain.continuation`, :mod:`~pus3sp.closedchain.states` (consistent states),
:mod:`~pus3sp.closedchain.loads`, :mod:`~pus3sp.closedchain.systems`, :mod:`~pus3sp.closedchain.solve`,
:mod:`~pus3sp.closedchain.classify`, :mod:`~pus3sp.closedchain.forces` (the entry point) and
:mod:`~pus3sp.closedchain.one_state` (the same engine at one state). Nothing here imports the
3PUS-S(P) application.
"""

from pus3sp.closedchain.chain import ClosedChain, constraint_models
from pus3sp.closedchain.forces import ChainForces, trajectory_inverse_dynamics
from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.closedchain.loads import ExternalWrench
from pus3sp.closedchain.motion import JointMotion, read_joint_motion
from pus3sp.closedchain.singular import ChainSingularity, SingularKind
from pus3sp.closedchain.solve import solve_systems
from pus3sp.closedchain.states import Assembly, ChainStates, assemble, complete_states, states_at
from pus3sp.closedchain.systems import ForceSystems, force_systems

__all__ = [
    "Assembly",
    "ChainForces",
    "ChainSingularity",
    "ChainStates",
    "ClosedChain",
    "ExternalWrench",
    "ForceSystems",
    "JointMotion",
    "SingularKind",
    "assemble",
    "complete_states",
    "constraint_models",
    "force_systems",
    "load_closed_chain",
    "read_joint_motion",
    "solve_systems",
    "states_at",
    "trajectory_inverse_dynamics",
]
