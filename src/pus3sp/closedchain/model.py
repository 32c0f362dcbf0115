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

from pus3sp.deprecation import moved

__getattr__ = moved(
    __name__,
    {
        "CLOSURE_TOLERANCE_M": "pus3sp.closedchain.chain",
        "ClosedChain": "pus3sp.closedchain.chain",
        "LoopJoint": "pus3sp.closedchain.chain",
        "constraint_models": "pus3sp.closedchain.chain",
        "load_closed_chain": "pus3sp.closedchain.formats",
        "read_actuated_joints": "pus3sp.closedchain.formats.urdf",
        "read_loop_joints": "pus3sp.closedchain.formats.urdf",
        "InputError": "pus3sp.errors",
        "URDFError": "pus3sp.errors",
    },
)
