"""The model formats a :class:`~pus3sp.closedchain.chain.ClosedChain` is read from and written to.

:func:`load_closed_chain` reads a path or a text in any registered format, told from the text's XML
root element (:func:`~pus3sp.closedchain.formats.sniff.xml_root_tag`): ``<robot>`` is URDF
(:mod:`~pus3sp.closedchain.formats.urdf`), ``<mujoco>`` MJCF
(:mod:`~pus3sp.closedchain.formats.mjcf_read`), ``<sdf>`` SDF (:mod:`~pus3sp.closedchain.formats.sdf`);
anything else goes to the default reader, URDF, which names what it expected. A URDF with a
``robot.yaml`` beside it (or a YAML file given as ``loops=``) is a plain tree closed as the YAML says
(:mod:`~pus3sp.closedchain.formats.robot_yaml`, the LAAS/Gepetto parallel-robot convention). A new format
is one :func:`register_reader` call::

    register_reader(Reader("sdf", root="sdf", load=read_sdf))   # read_sdf(src, text, reference_q, tolerance)

:func:`~pus3sp.closedchain.formats.mjcf_write.chain_to_mjcf` writes MJCF. The readers' and the
writer's public names are re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import CLOSURE_TOLERANCE_M, ClosedChain
from pus3sp.closedchain.formats.mjcf_common import CONTACT_OF_EQUALITY, EQUALITY_OF_CONTACT, LOOP_TYPE_OF_CONTACT
from pus3sp.closedchain.formats.mjcf_read import (
    LWA,
    NUMERIC_ATTRIBUTES,
    MjcfEquality,
    Side,
    is_mjcf_text,
    load_closed_chain_mjcf,
    mjcf_joint_locks,
    parser_constraint_mismatches,
    read_mjcf_actuated_joints,
    read_mjcf_equalities,
)
from pus3sp.closedchain.formats.mjcf_write import (
    MIN_BODY_INERTIA,
    MIN_BODY_MASS,
    MJ_MINVAL,
    RESERVED_BODY_NAMES,
    JointSpring,
    Regularised,
    chain_to_mjcf,
    regularise_inertias,
)
from pus3sp.closedchain.formats.robot_yaml import (
    ROBOT_YAML,
    RobotYaml,
    chain_from_urdf_and_yaml,
    load_closed_chain_urdf_yaml,
    read_robot_yaml,
    sidecar_yaml,
)
from pus3sp.closedchain.formats.sdf import (
    MODEL_PATH_VARIABLE,
    SdfAsUrdf,
    chain_from_sdf_text,
    load_closed_chain_sdf,
    model_search_path,
    resolve_model_uri,
    sdf_to_urdf,
)
from pus3sp.closedchain.formats.sniff import xml_root_tag
from pus3sp.closedchain.formats.urdf import chain_from_urdf_text, read_actuated_joints, read_loop_joints, read_text
from pus3sp.errors import InputError, URDFError


class ChainLoader(Protocol):
    """A reader's entry point: the closed chain of a document.

    ``src`` is what the caller gave (a path, or the text itself; a reader may need the path to find
    the files the document refers to), ``text`` the document, already read.
    """

    def __call__(self, src: str | Path, text: str, reference_q: np.ndarray | None, tolerance: float) -> ClosedChain: ...


@dataclass(frozen=True)
class Reader:
    """A registered reader of one model format.

    Attributes:
        name: the format's name (``"urdf"``, ``"mjcf"``, ...).
        root: the root element of its documents (``"robot"``, ``"mujoco"``, ...).
        load: its entry point (:class:`ChainLoader`).
    """

    name: str
    root: str
    load: ChainLoader


#: The format of a document whose root element no reader claims (its reader reports the root it expected).
DEFAULT_FORMAT = "urdf"
_READERS: dict[str, Reader] = {}


def register_reader(reader: Reader, *, replace: bool = False) -> None:
    """Make :func:`load_closed_chain` read documents whose root element is ``reader.root``.

    With ``replace``, the reader takes the place of any registered under its name or for its root.

    Raises:
        InputError: a reader of that name or root is registered already (and ``replace`` is false).
    """
    clashes = [other for other in _READERS.values() if reader.name == other.name or reader.root == other.root]
    if clashes and not replace:
        other = clashes[0]
        raise InputError(f"a reader {other.name!r} of <{other.root}> documents is registered already")
    for other in clashes:
        del _READERS[other.name]
    _READERS[reader.name] = reader


def unregister_reader(name: str) -> Reader:
    """Remove the reader of format ``name`` and return it.

    Raises:
        InputError: no reader of that name is registered.
    """
    if name not in _READERS:
        raise InputError(f"no reader of format {name!r} is registered; registered: {sorted(_READERS)}")
    return _READERS.pop(name)


def readers() -> dict[str, Reader]:
    """The registered readers, by format name (a copy)."""
    return dict(_READERS)


def format_of_text(text: str) -> str:
    """The name of the format whose reader reads ``text``: by its root element, else :data:`DEFAULT_FORMAT`."""
    root = xml_root_tag(text)
    for reader in _READERS.values():
        if reader.root == root:
            return reader.name
    return DEFAULT_FORMAT


def load_closed_chain(
    urdf: str | Path,
    *,
    reference_q: np.ndarray | None = None,
    tolerance: float = CLOSURE_TOLERANCE_M,
    assemble: bool = False,
    loops: str | Path | None = None,
    gravity: Sequence[float] | np.ndarray | None = None,
) -> ClosedChain:
    """Load a URDF (a path, or the URDF text itself) with its loop closures.

    An MJCF document (root element ``<mujoco>``, a path or the text) is read by
    :func:`~pus3sp.closedchain.formats.mjcf_read.load_closed_chain_mjcf` instead (connect/weld
    equalities as loops), an SDF (``<sdf>``) by :func:`~pus3sp.closedchain.formats.sdf.chain_from_sdf_text`
    (ball/fixed joints closing loops as cuts); any other registered format by its reader
    (:func:`register_reader`). A URDF file with a ``robot.yaml`` beside it (:func:`sidecar_yaml`), or
    any URDF with ``loops``, is read by :func:`load_closed_chain_urdf_yaml`: a plain tree, closed and
    actuated as the YAML file says.

    Args:
        urdf: path to a ``.urdf`` (or MJCF) file, or the XML text.
        reference_q: configuration at which the cut frames must coincide, shape (nq,);
            default ``pin.neutral(model)`` (the URDF's zero: an assembled pose by convention).
        tolerance: largest accepted gap between the two sides of a cut at ``reference_q`` [m].
        assemble: accept a file whose pose does not close its loops: the engine assembles the chain at the
            first sample of a motion (Newton, then Levenberg-Marquardt on the dependent joints, from the
            file's pose or a given ``q0``; :func:`~pus3sp.closedchain.assembly.closure_gaps` measures the
            file's gaps).
        loops: a robot.yaml giving the closures of a plain URDF (default: the ``robot.yaml`` beside a
            URDF file, if there is one).
        gravity: the gravity vector in world axes [m/s^2] (default the file's, Pinocchio's -9.81 along z).

    Raises:
        URDFError: malformed URDF, a closure naming a missing link, an unsupported loop type,
            cut frames that do not coincide at the reference configuration, or no closure; a URDF with
            both ``<loop_joint>`` elements and a robot.yaml; ``loops`` given with a document that is not a URDF.
    """
    chain = _read(urdf, reference_q, tolerance, assemble, loops)
    if gravity is not None:
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise InputError(f"gravity={gravity!r}: expected three finite numbers [m/s^2] in world axes")
        chain.model.gravity = pin.Motion(g, np.zeros(3))
    return chain


def _read(
    urdf: str | Path, reference_q: np.ndarray | None, tolerance: float, assemble: bool, loops: str | Path | None
) -> ClosedChain:
    text = read_text(urdf)
    source = None if not isinstance(urdf, Path) and "<" in str(urdf) else str(urdf)
    kind = format_of_text(text)
    closures = sidecar_yaml(urdf) if loops is None and kind == "urdf" else loops
    if closures is not None:
        if kind != "urdf":
            raise URDFError(f"{source or 'the text given'}: loops={str(loops)!r} closes a URDF, not a {kind} document")
        return load_closed_chain_urdf_yaml(
            urdf, closures, reference_q=reference_q, tolerance=tolerance, assemble=assemble
        )
    try:
        return _READERS[kind].load(urdf, text, reference_q, math.inf if assemble else tolerance)
    except URDFError as exc:
        if source is None or source in str(exc):
            raise
        raise URDFError(f"{source}: {exc}") from None


def _load_urdf(src: str | Path, text: str, reference_q: np.ndarray | None, tolerance: float) -> ClosedChain:
    return chain_from_urdf_text(text, reference_q=reference_q, tolerance=tolerance)


def _load_mjcf(src: str | Path, text: str, reference_q: np.ndarray | None, tolerance: float) -> ClosedChain:
    return load_closed_chain_mjcf(src, reference_q=reference_q, tolerance=tolerance)


def _load_sdf(src: str | Path, text: str, reference_q: np.ndarray | None, tolerance: float) -> ClosedChain:
    if not isinstance(src, Path) and "<" in str(src):  # the text itself: meshes from the current folder
        return chain_from_sdf_text(text, reference_q=reference_q, tolerance=tolerance)
    path = Path(src)
    return chain_from_sdf_text(text, source=str(src), folder=path.parent, reference_q=reference_q, tolerance=tolerance)


register_reader(Reader("urdf", root="robot", load=_load_urdf))
register_reader(Reader("mjcf", root="mujoco", load=_load_mjcf))
register_reader(Reader("sdf", root="sdf", load=_load_sdf))

__all__ = [
    "CONTACT_OF_EQUALITY",
    "DEFAULT_FORMAT",
    "EQUALITY_OF_CONTACT",
    "LOOP_TYPE_OF_CONTACT",
    "LWA",
    "MIN_BODY_INERTIA",
    "MIN_BODY_MASS",
    "MJ_MINVAL",
    "MODEL_PATH_VARIABLE",
    "NUMERIC_ATTRIBUTES",
    "RESERVED_BODY_NAMES",
    "ROBOT_YAML",
    "ChainLoader",
    "JointSpring",
    "MjcfEquality",
    "Reader",
    "Regularised",
    "RobotYaml",
    "SdfAsUrdf",
    "Side",
    "chain_from_sdf_text",
    "chain_from_urdf_and_yaml",
    "chain_from_urdf_text",
    "chain_to_mjcf",
    "format_of_text",
    "is_mjcf_text",
    "load_closed_chain",
    "load_closed_chain_mjcf",
    "load_closed_chain_sdf",
    "load_closed_chain_urdf_yaml",
    "mjcf_joint_locks",
    "model_search_path",
    "parser_constraint_mismatches",
    "read_actuated_joints",
    "read_loop_joints",
    "read_mjcf_actuated_joints",
    "read_mjcf_equalities",
    "read_robot_yaml",
    "read_text",
    "readers",
    "register_reader",
    "regularise_inertias",
    "resolve_model_uri",
    "sdf_to_urdf",
    "sidecar_yaml",
    "unregister_reader",
    "xml_root_tag",
]
