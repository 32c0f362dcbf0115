"""Closed chains generated from parameters: the planar four-bar and five-bar, and the Delta robot.

Each generator writes a URDF tree with ``<loop_joint>`` cuts and ``<transmission>`` actuators (the
format of docs/closedchain.md) from a frozen dataclass of parameters; ``build_*`` loads it as a
:class:`~pus3sp.closedchain.chain.ClosedChain` with the parameters' gravity.
"""

from pus3sp.library.delta import DeltaParams, build_delta, delta_urdf
from pus3sp.library.planar import (
    FiveBarParams,
    FourBarParams,
    Link,
    build_fivebar,
    build_fourbar,
    fivebar_urdf,
    fourbar_urdf,
)

__all__ = [
    "DeltaParams",
    "FiveBarParams",
    "FourBarParams",
    "Link",
    "build_delta",
    "build_fivebar",
    "build_fourbar",
    "delta_urdf",
    "fivebar_urdf",
    "fourbar_urdf",
]
