"""Deprecated: the motion-table reader and the spline derivatives moved to :mod:`pus3sp.closedchain.motion`.

Both the generic core and the 3PUS-S(P)'s motion package use them, so they live in the core (which
imports nothing of the application). The old names keep working for one release, with a
DeprecationWarning.
"""

from __future__ import annotations

from pus3sp.deprecation import moved

__getattr__ = moved(
    __name__,
    {
        name: "pus3sp.closedchain.motion"
        for name in (
            "read_motion_table",
            "spline_derivatives",
            "DerivativeErrors",
            "TIME_COLUMN",
            "SPLINE_DEGREE",
            "MIN_SPLINE_SAMPLES",
        )
    },
)
