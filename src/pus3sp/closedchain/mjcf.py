"""Deprecated shim, removed in the next release: ``pus3sp.closedchain.mjcf``.

The MJCF writer and reader moved to :mod:`pus3sp.closedchain.formats.mjcf_write` and
:mod:`pus3sp.closedchain.formats.mjcf_read`.

Each old name still works (it is the same object as at its new place) and warns with a
``DeprecationWarning`` naming its new home:

================================ =============================================
old name                         new home
================================ =============================================
``MIN_BODY_INERTIA``             :mod:`pus3sp.closedchain.formats.mjcf_write`
``MIN_BODY_MASS``                :mod:`pus3sp.closedchain.formats.mjcf_write`
``MJ_MINVAL``                    :mod:`pus3sp.closedchain.formats.mjcf_write`
``RESERVED_BODY_NAMES``          :mod:`pus3sp.closedchain.formats.mjcf_write`
``JointSpring``                  :mod:`pus3sp.closedchain.formats.mjcf_write`
``Regularised``                  :mod:`pus3sp.closedchain.formats.mjcf_write`
``chain_to_mjcf``                :mod:`pus3sp.closedchain.formats.mjcf_write`
``regularise_inertias``          :mod:`pus3sp.closedchain.formats.mjcf_write`
``LWA``                          :mod:`pus3sp.closedchain.formats.mjcf_read`
``NUMERIC_ATTRIBUTES``           :mod:`pus3sp.closedchain.formats.mjcf_read`
``MjcfEquality``                 :mod:`pus3sp.closedchain.formats.mjcf_read`
``Side``                         :mod:`pus3sp.closedchain.formats.mjcf_read`
``is_mjcf_text``                 :mod:`pus3sp.closedchain.formats.mjcf_read`
``load_closed_chain_mjcf``       :mod:`pus3sp.closedchain.formats.mjcf_read`
``mjcf_joint_locks``             :mod:`pus3sp.closedchain.formats.mjcf_read`
``parser_constraint_mismatches`` :mod:`pus3sp.closedchain.formats.mjcf_read`
``read_mjcf_actuated_joints``    :mod:`pus3sp.closedchain.formats.mjcf_read`
``read_mjcf_equalities``         :mod:`pus3sp.closedchain.formats.mjcf_read`
``CONTACT_OF_EQUALITY``          :mod:`pus3sp.closedchain.formats.mjcf_common`
``EQUALITY_OF_CONTACT``          :mod:`pus3sp.closedchain.formats.mjcf_common`
``LOOP_TYPE_OF_CONTACT``         :mod:`pus3sp.closedchain.formats.mjcf_common`
``CLOSURE_TOLERANCE_M``          :mod:`pus3sp.closedchain.chain`
``ClosedChain``                  :mod:`pus3sp.closedchain.chain`
``CutSide``                      :mod:`pus3sp.closedchain.chain`
``LoopJoint``                    :mod:`pus3sp.closedchain.chain`
``ModelError``                   :mod:`pus3sp.errors`
================================ =============================================
"""

from __future__ import annotations

from pus3sp.deprecation import moved

__getattr__ = moved(
    __name__,
    {
        "MIN_BODY_INERTIA": "pus3sp.closedchain.formats.mjcf_write",
        "MIN_BODY_MASS": "pus3sp.closedchain.formats.mjcf_write",
        "MJ_MINVAL": "pus3sp.closedchain.formats.mjcf_write",
        "RESERVED_BODY_NAMES": "pus3sp.closedchain.formats.mjcf_write",
        "JointSpring": "pus3sp.closedchain.formats.mjcf_write",
        "Regularised": "pus3sp.closedchain.formats.mjcf_write",
        "chain_to_mjcf": "pus3sp.closedchain.formats.mjcf_write",
        "regularise_inertias": "pus3sp.closedchain.formats.mjcf_write",
        "LWA": "pus3sp.closedchain.formats.mjcf_read",
        "NUMERIC_ATTRIBUTES": "pus3sp.closedchain.formats.mjcf_read",
        "MjcfEquality": "pus3sp.closedchain.formats.mjcf_read",
        "Side": "pus3sp.closedchain.formats.mjcf_read",
        "is_mjcf_text": "pus3sp.closedchain.formats.mjcf_read",
        "load_closed_chain_mjcf": "pus3sp.closedchain.formats.mjcf_read",
        "mjcf_joint_locks": "pus3sp.closedchain.formats.mjcf_read",
        "parser_constraint_mismatches": "pus3sp.closedchain.formats.mjcf_read",
        "read_mjcf_actuated_joints": "pus3sp.closedchain.formats.mjcf_read",
        "read_mjcf_equalities": "pus3sp.closedchain.formats.mjcf_read",
        "CONTACT_OF_EQUALITY": "pus3sp.closedchain.formats.mjcf_common",
        "EQUALITY_OF_CONTACT": "pus3sp.closedchain.formats.mjcf_common",
        "LOOP_TYPE_OF_CONTACT": "pus3sp.closedchain.formats.mjcf_common",
        "CLOSURE_TOLERANCE_M": "pus3sp.closedchain.chain",
        "ClosedChain": "pus3sp.closedchain.chain",
        "CutSide": "pus3sp.closedchain.chain",
        "LoopJoint": "pus3sp.closedchain.chain",
        "ModelError": "pus3sp.errors",
    },
)
