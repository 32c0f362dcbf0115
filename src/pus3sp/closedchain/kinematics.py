"""Deprecated: the single-state closure functions are the engine's N = 1 case, in
:mod:`pus3sp.closedchain.one_state`. The old names keep working for one release, with a DeprecationWarning.
"""

from __future__ import annotations

from pus3sp.deprecation import moved

__getattr__ = moved(
    __name__,
    {
        name: "pus3sp.closedchain.one_state"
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
)
