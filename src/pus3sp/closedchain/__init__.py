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

The names below load on first use (like ``pus3sp``'s own): importing one module of the core, e.g.
:mod:`~pus3sp.closedchain.singular`, loads that module alone, not the readers and writers.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pus3sp.deprecation import lazy

_EXPORTS = {
    "Assembly": "states",
    "ChainForces": "forces",
    "ChainSingularity": "singular",
    "ChainStates": "states",
    "ClosedChain": "chain",
    "ExternalWrench": "loads",
    "ForceSystems": "systems",
    "JointMotion": "motion",
    "SingularKind": "singular",
    "assemble": "states",
    "complete_states": "states",
    "constraint_models": "chain",
    "force_systems": "systems",
    "load_closed_chain": "formats",
    "read_joint_motion": "motion",
    "solve_systems": "solve",
    "states_at": "states",
    "trajectory_inverse_dynamics": "forces",
}

__all__ = sorted(_EXPORTS)

if TYPE_CHECKING:  # for type checkers and IDEs; at run time the names load lazily
    from pus3sp.closedchain.chain import ClosedChain, constraint_models
    from pus3sp.closedchain.forces import ChainForces, trajectory_inverse_dynamics
    from pus3sp.closedchain.formats import load_closed_chain
    from pus3sp.closedchain.loads import ExternalWrench
    from pus3sp.closedchain.motion import JointMotion, read_joint_motion
    from pus3sp.closedchain.singular import ChainSingularity, SingularKind
    from pus3sp.closedchain.solve import solve_systems
    from pus3sp.closedchain.states import Assembly, ChainStates, assemble, complete_states, states_at
    from pus3sp.closedchain.systems import ForceSystems, force_systems


__getattr__, __dir__ = lazy(__name__, _EXPORTS, globals(), __all__)
