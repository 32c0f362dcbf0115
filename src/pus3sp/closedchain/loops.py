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

from pus3sp.deprecation import moved

__getattr__ = moved(
    __name__,
    {
        "LOOP_ROWS": "pus3sp.closedchain.chain",
        "SUPPORTED_LOOP_TYPES": "pus3sp.closedchain.chain",
        "CutSide": "pus3sp.closedchain.chain",
        "LoopJoint": "pus3sp.closedchain.chain",
        "read_actuated_joints": "pus3sp.closedchain.formats.urdf",
        "read_loop_joints": "pus3sp.closedchain.formats.urdf",
        "URDFError": "pus3sp.errors",
    },
)
