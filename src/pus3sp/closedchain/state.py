"""Deprecated: one state's kinematics is the engine's N = 1 case, in :mod:`pus3sp.closedchain.one_state`.

``Workspace`` is :class:`pus3sp.closedchain.workspace.Workspace`; ``ChainState``, ``chain_state`` and
``cut_points`` are in :mod:`pus3sp.closedchain.one_state`. The old names keep working for one release,
with a DeprecationWarning.
"""

from __future__ import annotations

from pus3sp.deprecation import moved

__getattr__ = moved(
    __name__,
    {
        "Workspace": "pus3sp.closedchain.workspace",
        "ChainState": "pus3sp.closedchain.one_state",
        "chain_state": "pus3sp.closedchain.one_state",
        "cut_points": "pus3sp.closedchain.one_state",
    },
)
