"""Deprecated shim, removed in the next release: ``pus3sp.closedchain.model``.

The chain description (:class:`ClosedChain`, :func:`constraint_models`) and the loader moved to
:mod:`pus3sp.closedchain.chain` and :mod:`pus3sp.closedchain.formats`.

Each old name still works (it is the same object as at its new place) and warns with a
``DeprecationWarning`` naming its new home:

======================== ======================================
old name                 new home
======================== ======================================
``CLOSURE_TOLERANCE_M``  :mod:`pus3sp.closedchain.chain`
``ClosedChain``          :mod:`pus3sp.closedchain.chain`
``LoopJoint``            :mod:`pus3sp.closedchain.chain`
``constraint_models``    :mod:`pus3sp.closedchain.chain`
``load_closed_chain``    :mod:`pus3sp.closedchain.formats`
``read_actuated_joints`` :mod:`pus3sp.closedchain.formats.urdf`
``read_loop_joints``     :mod:`pus3sp.closedchain.formats.urdf`
``InputError``           :mod:`pus3sp.errors`
``URDFError``            :mod:`pus3sp.errors`
======================== ======================================
"""

from __future__ import annotations

import importlib
import warnings

TYPE_CHECKING = False
if TYPE_CHECKING:  # the real objects, for type checkers; at run time each loads (and warns) on use
    from pus3sp.closedchain.chain import CLOSURE_TOLERANCE_M as CLOSURE_TOLERANCE_M
    from pus3sp.closedchain.chain import ClosedChain as ClosedChain
    from pus3sp.closedchain.chain import LoopJoint as LoopJoint
    from pus3sp.closedchain.chain import constraint_models as constraint_models
    from pus3sp.closedchain.formats import load_closed_chain as load_closed_chain
    from pus3sp.closedchain.formats.urdf import read_actuated_joints as read_actuated_joints
    from pus3sp.closedchain.formats.urdf import read_loop_joints as read_loop_joints
    from pus3sp.errors import InputError as InputError
    from pus3sp.errors import URDFError as URDFError

_MOVED = {
    "CLOSURE_TOLERANCE_M": "pus3sp.closedchain.chain",
    "ClosedChain": "pus3sp.closedchain.chain",
    "LoopJoint": "pus3sp.closedchain.chain",
    "constraint_models": "pus3sp.closedchain.chain",
    "load_closed_chain": "pus3sp.closedchain.formats",
    "read_actuated_joints": "pus3sp.closedchain.formats.urdf",
    "read_loop_joints": "pus3sp.closedchain.formats.urdf",
    "InputError": "pus3sp.errors",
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
