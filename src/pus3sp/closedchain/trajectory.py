"""Deprecated: the trajectory engine's names moved to the concept modules of :mod:`pus3sp.closedchain`.

``JointMotion`` and the motion-file reader are in :mod:`~pus3sp.closedchain.motion`, ``ChainStates`` and
``complete_states`` in :mod:`~pus3sp.closedchain.states`, the continuation's constants in
:mod:`~pus3sp.closedchain.continuation` and Newton's in :mod:`~pus3sp.closedchain.closure`. The old
names keep working for one release, with a DeprecationWarning.
"""

from __future__ import annotations

from pus3sp.deprecation import moved

_M, _S, _C, _N, _L = (
    "pus3sp.closedchain.motion",
    "pus3sp.closedchain.states",
    "pus3sp.closedchain.continuation",
    "pus3sp.closedchain.closure",
    "pus3sp.closedchain.layout",
)

__getattr__ = moved(
    __name__,
    {
        "JointMotion": _M,
        "JointLaw": _M,
        "read_joint_motion": _M,
        "joint_motion_columns": _M,
        "ChainStates": _S,
        "complete_states": _S,
        "STRIDE": _C,
        "ACCEPT_STEP": _C,
        "MAX_MOVE": _C,
        "TRUST_FRACTION": _C,
        "MIN_CORRECTION": _C,
        "MAX_INTERPOLATION_ERROR": _C,
        "MAX_BRIDGE_HALVINGS": _C,
        "MAX_NEWTON": _N,
        "MAX_POLISH": _N,
        "Placements": _L,
    },
)
