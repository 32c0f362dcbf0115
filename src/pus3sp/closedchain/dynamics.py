"""Deprecated: the single-state inverse dynamics is the engine's N = 1 case, in
:mod:`pus3sp.closedchain.one_state`; ``ExternalWrench`` is in :mod:`pus3sp.closedchain.loads`, the
rank-revealing solve in :mod:`pus3sp.closedchain.linalg`. The old names keep working for one release,
with a DeprecationWarning.
"""

from __future__ import annotations

from pus3sp.deprecation import moved

_ONE = "pus3sp.closedchain.one_state"
__getattr__ = moved(
    __name__,
    {
        "DEFAULT_RCOND": "pus3sp.closedchain.linalg",
        "solve_rank_revealing": "pus3sp.closedchain.linalg",
        "ExternalWrench": "pus3sp.closedchain.loads",
        "external_forces": _ONE,
        "selection_matrix": _ONE,
        "ForceSystem": _ONE,
        "force_system": _ONE,
        "InverseDynamicsSolution": _ONE,
        "inverse_dynamics": _ONE,
        "solve_at": _ONE,
        "joint_wrenches": _ONE,
    },
)
