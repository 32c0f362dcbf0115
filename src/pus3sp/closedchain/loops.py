"""Deprecated shim, removed in the next release: ``pus3sp.closedchain.loops``.

The loop types and the URDF ``<loop_joint>``/``<transmission>`` reader moved to
:mod:`pus3sp.closedchain.chain` and :mod:`pus3sp.closedchain.formats.urdf`.

Each old name still works (it is the same object as at its new place) and warns with a
``DeprecationWarning`` naming its new home:

======================== ======================================
old name                 new home
======================== ======================================
``LOOP_ROWS``            :mod:`pus3sp.closedchain.chain`
``SUPPORTED_LOOP_TYPES`` :mod:`pus3sp.closedchain.chain`
``CutSide``              :mod:`pus3sp.closedchain.chain`
``LoopJoint``            :mod:`pus3sp.closedchain.chain`
``read_actuated_joints`` :mod:`pus3sp.closedchain.formats.urdf`
``read_loop_joints``     :mod:`pus3sp.closedchain.formats.urdf`
``URDFError``            :mod:`pus3sp.errors`
======================== ======================================
"""

from __future__ import annotations

import importlib
import warnings

TYPE_CHECKING = False
if TYPE_CHECKING:  # the real objects, for type checkers; at run time each loads (and warns) on use
    from pus3sp.closedchain.chain import LOOP_ROWS as LOOP_ROWS
    from pus3sp.closedchain.chain import SUPPORTED_LOOP_TYPES as SUPPORTED_LOOP_TYPES
    from pus3sp.closedchain.chain import CutSide as CutSide
    from pus3sp.closedchain.chain import LoopJoint as LoopJoint
    from pus3sp.closedchain.formats.urdf import read_actuated_joints as read_actuated_joints
    from pus3sp.closedchain.formats.urdf import read_loop_joints as read_loop_joints
    from pus3sp.errors import URDFError as URDFError

_MOVED = {
    "LOOP_ROWS": "pus3sp.closedchain.chain",
    "SUPPORTED_LOOP_TYPES": "pus3sp.closedchain.chain",
    "CutSide": "pus3sp.closedchain.chain",
    "LoopJoint": "pus3sp.closedchain.chain",
    "read_actuated_joints": "pus3sp.closedchain.formats.urdf",
    "read_loop_joints": "pus3sp.closedchain.formats.urdf",
    "URDFError": "pus3sp.errors",
}


def __getattr__(name: str):
    home = _MOVED.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"{__name__}.{name} moved to {home}; the old name is removed in the next release",
        DeprecationWarning,
        stacklevel=2,
    )
    return getattr(importlib.import_module(home), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *_MOVED])
