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

import importlib
import warnings

TYPE_CHECKING = False
if TYPE_CHECKING:  # the real objects, for type checkers; at run time each loads (and warns) on use
    from pus3sp.closedchain.chain import CLOSURE_TOLERANCE_M as CLOSURE_TOLERANCE_M
    from pus3sp.closedchain.chain import ClosedChain as ClosedChain
    from pus3sp.closedchain.chain import CutSide as CutSide
    from pus3sp.closedchain.chain import LoopJoint as LoopJoint
    from pus3sp.closedchain.formats.mjcf_common import CONTACT_OF_EQUALITY as CONTACT_OF_EQUALITY
    from pus3sp.closedchain.formats.mjcf_common import EQUALITY_OF_CONTACT as EQUALITY_OF_CONTACT
    from pus3sp.closedchain.formats.mjcf_common import LOOP_TYPE_OF_CONTACT as LOOP_TYPE_OF_CONTACT
    from pus3sp.closedchain.formats.mjcf_read import LWA as LWA
    from pus3sp.closedchain.formats.mjcf_read import NUMERIC_ATTRIBUTES as NUMERIC_ATTRIBUTES
    from pus3sp.closedchain.formats.mjcf_read import MjcfEquality as MjcfEquality
    from pus3sp.closedchain.formats.mjcf_read import Side as Side
    from pus3sp.closedchain.formats.mjcf_read import is_mjcf_text as is_mjcf_text
    from pus3sp.closedchain.formats.mjcf_read import load_closed_chain_mjcf as load_closed_chain_mjcf
    from pus3sp.closedchain.formats.mjcf_read import mjcf_joint_locks as mjcf_joint_locks
    from pus3sp.closedchain.formats.mjcf_read import parser_constraint_mismatches as parser_constraint_mismatches
    from pus3sp.closedchain.formats.mjcf_read import read_mjcf_actuated_joints as read_mjcf_actuated_joints
    from pus3sp.closedchain.formats.mjcf_read import read_mjcf_equalities as read_mjcf_equalities
    from pus3sp.closedchain.formats.mjcf_write import MIN_BODY_INERTIA as MIN_BODY_INERTIA
    from pus3sp.closedchain.formats.mjcf_write import MIN_BODY_MASS as MIN_BODY_MASS
    from pus3sp.closedchain.formats.mjcf_write import MJ_MINVAL as MJ_MINVAL
    from pus3sp.closedchain.formats.mjcf_write import RESERVED_BODY_NAMES as RESERVED_BODY_NAMES
    from pus3sp.closedchain.formats.mjcf_write import JointSpring as JointSpring
    from pus3sp.closedchain.formats.mjcf_write import Regularised as Regularised
    from pus3sp.closedchain.formats.mjcf_write import chain_to_mjcf as chain_to_mjcf
    from pus3sp.closedchain.formats.mjcf_write import regularise_inertias as regularise_inertias
    from pus3sp.errors import ModelError as ModelError

_MOVED = {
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
