"""Read a closed chain from an SDF model (SDFormat 1.5 and later), by way of an equivalent URDF.

No SDF library is used (PyPI has none; Pinocchio's wheel is built without SDFormat). The document is
read with ``xml.parsers.expat``, which keeps every element's line for the messages, and translated
into a URDF text with ``<loop_joint>`` cuts (:func:`sdf_to_urdf`); the URDF reader
(:func:`~pus3sp.closedchain.formats.urdf.chain_from_urdf_text`) builds the chain, so Pinocchio makes
the tree and every check of the URDF path runs (inertias, the assembly of every cut).

SDF conventions read (SDFormat 1.6/1.7):

* a ``<link>``'s ``<pose>`` is in the model frame, a ``<joint>``'s relative to its CHILD link; a
  ``relative_to`` (1.7+; ``frame`` in 1.5/1.6) may name a link or a joint of the model, or ``__model__``;
* ``<inertial><pose>`` and ``<visual><pose>`` are in the link frame (or ``relative_to`` as above);
* ``<axis><xyz>`` is in the joint frame; in the model frame with ``<use_parent_model_frame>true``
  (1.5/1.6); in the frame ``expressed_in`` names (1.7+);
* a pose is ``x y z roll pitch yaw`` [m, rad] (fixed-axis roll-pitch-yaw, as URDF), in degrees with
  ``degrees="true"``, or ``x y z qx qy qz qw`` with ``rotation_format="quat_xyzw"``;
* every joint value is zero in the pose the file describes (so the cuts are assembled there).

The tree: the root is the link that is no joint's child, or the child of the one joint whose parent is
``world`` (it must be ``fixed``); the root is fixed to the world at its pose (the model's ``<pose>``
composed with the link's). Only fixed bases are read so far. The tree grows breadth-first from the
root, each link's joints in file order; a joint whose child is in the tree already is a cut: ``ball``
-> ``<loop_joint type="spherical">`` at the joint's origin (link1 its parent, link2 its child),
``fixed`` -> ``<loop_joint type="fixed">`` (the joint frame on both links), ``revolute`` and
``continuous`` -> ``<loop_joint type="revolute">``, ``prismatic`` -> ``<loop_joint type="prismatic">`` (the
joint frame on both links, ``<axis>`` the joint's axis in it; a cut's ``<limit>`` is not a constraint of the
engine's: the loop's angle or slide is not bounded).

Tree joints: ``revolute`` (without ``<limit>`` it has SDF's default limits, +-1e16, and stays a
one-coordinate revolute), ``continuous`` (URDF ``continuous``: (cos, sin) in q), ``prismatic`` and
``fixed``; a multi-dof tree joint (``ball``, ``universal``, ``revolute2``, ``screw``, ...) is refused.
A joint whose frame is not its child's frame gets a massless URDF link ``<joint>__frame`` between them,
so every SDF link keeps its own frame (its BODY frame in the model).

What is read, and what is not:

* inertias, with SDF's defaults for what ``<inertial>`` leaves out (mass 1 kg, unit inertia, the link
  frame); a moving link without ``<inertial>`` gets them too, with a warning;
* visuals: ``<box>``, ``<cylinder>``, ``<sphere>``, ``<mesh>`` (``<uri>``, ``<scale>``), coloured by
  ``<material><diffuse>`` (else ``<ambient>``); other shapes are left out with a warning;
* passive elements, ``<axis><dynamics>`` (``damping``, ``friction``, ``spring_stiffness``,
  ``spring_reference``), of every joint, cuts included: :attr:`ClosedChain.passive
  <pus3sp.closedchain.chain.ClosedChain.passive>` (:class:`~pus3sp.closedchain.chain.JointDynamics`);
  a tree joint's damping and friction also go to its URDF ``<dynamics>``. They are recorded, not
  applied: the inverse dynamics adds no spring, damper or friction force;
* ignored: ``<collision>`` (not dynamics), ``<plugin>``, ``<sensor>``, ``<self_collide>`` and the like.
  SDF has no actuators: the chain's ``actuated`` is empty (name the unknown joints);
* refused: a nested ``<model>`` or ``<include>``, an ``<sdf>`` without exactly one ``<model>``, a
  ``<world>``, a ``<static>`` model.

Mesh URIs: ``model://NAME/rest`` and ``package://NAME/rest`` are looked for as ``<folder>/NAME/rest``,
then ``<folder>/rest``, for the SDF file's folder and each of its parents, nearest first, then for every
folder of the environment variable ``PUS3SP_MODEL_PATH`` (:data:`MODEL_PATH_VARIABLE`; folders
separated by ``os.pathsep``). ``file://`` URIs and absolute paths are taken as they are, a relative path
beside the file (an SDF given as text: in the current folder). A mesh not found is left out with a
warning naming the file and the URI, and listed in :attr:`ClosedChain.missing_meshes
<pus3sp.closedchain.chain.ClosedChain.missing_meshes>`; Pinocchio is never given a path that does not
exist.

Every refusal is a :class:`~pus3sp.errors.ModelError` naming the file, the element and its line; a
malformed number (``1,5``, ``nan``, too few values) is refused, never guessed.
"""

from __future__ import annotations

import math
import os
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import CLOSURE_TOLERANCE_M, ClosedChain, JointDynamics
from pus3sp.closedchain.formats.sniff import parse_with_lines
from pus3sp.closedchain.formats.urdf import chain_from_urdf_text
from pus3sp.closedchain.numbers import PLAIN_NUMBER, plain_number
from pus3sp.errors import ModelError

#: The environment variable listing more folders to look for ``model://`` and ``package://`` meshes in.
MODEL_PATH_VARIABLE = "PUS3SP_MODEL_PATH"
#: SDF's default limits (position, effort, velocity) where ``<limit>`` leaves them out.
UNLIMITED = 1e16
#: SDF joint types read as tree joints, and the URDF type of each.
TREE_JOINT_TYPES = {"revolute": "revolute", "continuous": "continuous", "prismatic": "prismatic", "fixed": "fixed"}
#: SDF joint types read as cuts, and the ``<loop_joint>`` type of each.
CUT_JOINT_TYPES = {
    "ball": "spherical",
    "fixed": "fixed",
    "revolute": "revolute",
    "continuous": "revolute",
    "prismatic": "prismatic",
}
#: The oldest SDFormat version read (``use_parent_model_frame`` and the joint-frame axis start there).
OLDEST_VERSION = (1, 5)
#: The name given to the world in the URDF written (an SDF link may not have it).
WORLD = "world"
MODEL_FRAME = "__model__"
TEXT_SOURCE = "<SDF text>"

_BOOLEANS = {"true": True, "1": True, "false": False, "0": False}
_NOT_READ = ("model", "include")


@dataclass(frozen=True)
class SdfAsUrdf:
    """An SDF model translated to URDF (:func:`sdf_to_urdf`).

    Attributes:
        urdf: the URDF text, with a ``<loop_joint>`` per cut and absolute mesh paths.
        passive: the ``<axis><dynamics>`` of every joint that has one, in file order.
        missing_meshes: the mesh URIs not found, as written, in file order (their visuals are left out).
    """

    urdf: str
    passive: tuple[JointDynamics, ...]
    missing_meshes: tuple[str, ...]


def model_search_path() -> tuple[Path, ...]:
    """The folders of :data:`MODEL_PATH_VARIABLE`, in order (empty entries skipped)."""
    return tuple(Path(p) for p in os.environ.get(MODEL_PATH_VARIABLE, "").split(os.pathsep) if p)


def resolve_model_uri(uri: str, folder: str | Path, search: Sequence[str | Path] | None = None) -> Path | None:
    """The file a mesh URI of an SDF in ``folder`` names, or None when there is none (see the module docstring).

    Args:
        uri: ``model://NAME/rest``, ``package://NAME/rest``, ``file:///path``, or a path.
        folder: the folder of the SDF file.
        search: the folders looked in after ``folder`` and its parents; default :func:`model_search_path`.
    """
    base = Path(os.path.abspath(folder))
    extra = model_search_path() if search is None else tuple(Path(s) for s in search)
    uri = uri.strip()
    for scheme in ("model://", "package://"):
        if uri.startswith(scheme):
            name, _, rest = uri[len(scheme) :].partition("/")
            if not rest:
                return None
            for root in (base, *base.parents, *extra):
                for candidate in (root / name / rest, root / rest):
                    if candidate.is_file():
                        return candidate
            return None
    if uri.startswith("file://"):
        path = Path(unquote(urlparse(uri).path))
    elif "://" in uri:
        return None
    else:
        path = Path(uri) if Path(uri).is_absolute() else base / uri
    return path if path.is_file() else None


def _tag(el: ET.Element) -> str:
    name = el.get("name")
    return f"<{el.tag}>" if name is None else f"<{el.tag} name={name!r}>"


def _rotation(rpy: Sequence[float]) -> np.ndarray:
    return np.asarray(pin.rpy.rpyToMatrix(float(rpy[0]), float(rpy[1]), float(rpy[2])))


def _quaternion_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _num(x: float) -> str:
    return repr(float(x))


def _vec(v: Sequence[float] | np.ndarray) -> str:
    return " ".join(_num(x) for x in v)


def _origin(parent: ET.Element, M: pin.SE3) -> None:
    rpy = pin.rpy.matrixToRpy(np.asarray(M.rotation))
    ET.SubElement(parent, "origin", {"xyz": _vec(np.asarray(M.translation)), "rpy": _vec(rpy)})


class _Translator:
    """One SDF model and the URDF it is written as (state of one :func:`sdf_to_urdf` call)."""

    def __init__(self, text: str, source: str, folder: Path) -> None:
        self.source, self.folder = source, folder
        self.root, self.lines = parse_with_lines(text, source)
        self.model = self._the_model()
        self.links = self._named("link")
        self.joints = self._named("joint")
        clash = sorted(set(self.links) & set(self.joints))
        if clash:
            raise self.fail(self.joints[clash[0]], "a link has the same name (Pinocchio makes frames of both)")
        if WORLD in self.links:
            raise self.fail(self.links[WORLD], f"{WORLD!r} is the world's name in SDF, not a link's")
        self.poses: dict[str, pin.SE3] = {}
        self.resolving: set[str] = set()
        self.missing: list[str] = []

    # -- messages and numbers ---------------------------------------------------------------------

    def fail(self, el: ET.Element, message: str, owner: ET.Element | None = None) -> ModelError:
        """A refusal naming the file, the element (and the one it belongs to) and its line."""
        of = "" if owner is None or owner is el else f" of {_tag(owner)}"
        return ModelError(f"{self.source}, line {self.lines.get(id(el), 0)}: {_tag(el)}{of}: {message}")

    def warn(self, el: ET.Element, message: str, owner: ET.Element | None = None) -> None:
        of = "" if owner is None or owner is el else f" of {_tag(owner)}"
        warnings.warn(f"{self.source}, line {self.lines.get(id(el), 0)}: {_tag(el)}{of}: {message}", UserWarning, 4)

    def numbers(self, el: ET.Element, owner: ET.Element, counts: tuple[int, ...]) -> list[float]:
        """The numbers of an element's text: ``counts`` tells how many may be given."""
        text = (el.text or "").strip()
        tokens = text.split()
        values = [plain_number(t) for t in tokens]
        if len(tokens) not in counts or any(v is None for v in values):
            want = " or ".join(str(c) for c in counts)
            raise self.fail(el, f"{text!r} is not {want} number(s) separated by spaces, each {PLAIN_NUMBER}", owner)
        return [float(v) for v in values if v is not None]

    def number(self, parent: ET.Element | None, tag: str, default: float, owner: ET.Element) -> float:
        el = None if parent is None else parent.find(tag)
        return default if el is None else self.numbers(el, owner, (1,))[0]

    def flag(self, el: ET.Element, owner: ET.Element, text: str | None = None) -> bool:
        value = (el.text if text is None else text) or ""
        if value.strip().lower() not in _BOOLEANS:
            raise self.fail(el, f"{value.strip()!r} is not a boolean (true, false, 1, 0)", owner)
        return _BOOLEANS[value.strip().lower()]

    # -- the document -----------------------------------------------------------------------------

    def _the_model(self) -> ET.Element:
        root = self.root
        if root.tag != "sdf":
            raise self.fail(root, "the root element is not <sdf>")
        version = root.get("version", "")
        if not re.fullmatch(r"\d+\.\d+", version.strip()):
            raise self.fail(root, f"version={version!r}: an SDF names its version (e.g. version='1.7')")
        if tuple(int(p) for p in version.strip().split(".")) < OLDEST_VERSION:
            oldest = ".".join(str(v) for v in OLDEST_VERSION)
            raise self.fail(root, f"version {version!r} is older than {oldest}, the oldest read (joint-frame axes)")
        for world in root.findall("world"):
            raise self.fail(world, "a <world> is not read: give the <model> alone")
        models = root.findall("model")
        if len(models) != 1:
            raise self.fail(root, f"holds {len(models)} <model> elements: exactly one is read")
        model = models[0]
        for child in model:
            if child.tag in _NOT_READ:
                raise self.fail(child, f"a nested <{child.tag}> is not read (give one flat model)", model)
        static = model.find("static")
        if static is not None and self.flag(static, model):
            raise self.fail(static, "a static model does not move: it has no dynamics", model)
        return model

    def _named(self, tag: str) -> dict[str, ET.Element]:
        out: dict[str, ET.Element] = {}
        for el in self.model.findall(tag):
            name = (el.get("name") or "").strip()
            if not name:
                raise self.fail(el, "has no name", self.model)
            if name in out:
                raise self.fail(el, f"a second <{tag}> of this name (the first is at line {self.lines[id(out[name])]})")
            out[name] = el
        return out

    # -- frames -----------------------------------------------------------------------------------

    def pose(self, el: ET.Element, owner: ET.Element) -> tuple[pin.SE3, str | None, ET.Element]:
        """An element's own ``<pose>`` (identity if none), the frame it names (None: the default) and the
        element to name in a message."""
        pose = el.find("pose")
        if pose is None:
            return pin.SE3.Identity(), None, el
        relative = (pose.get("relative_to") or pose.get("frame") or "").strip() or None
        if not (pose.text or "").strip():
            return pin.SE3.Identity(), relative, pose
        degrees = self.flag(pose, owner, pose.get("degrees", "false"))
        form = pose.get("rotation_format", "euler_rpy")
        if form == "euler_rpy":
            v = self.numbers(pose, owner, (6,))
            rpy = [math.radians(a) for a in v[3:]] if degrees else v[3:]
            R = _rotation(rpy)
        elif form == "quat_xyzw":
            v = self.numbers(pose, owner, (7,))
            if not any(v[3:]):
                raise self.fail(pose, "the quaternion is zero", owner)
            R = _quaternion_matrix(*v[3:])
        else:
            raise self.fail(pose, f"rotation_format={form!r}: expected 'euler_rpy' or 'quat_xyzw'", owner)
        return pin.SE3(R, np.array(v[:3])), relative, pose

    def frame(self, name: str, el: ET.Element, owner: ET.Element) -> pin.SE3:
        """The placement in the model frame of the frame ``name`` (a link, a joint or ``__model__``)."""
        if name == MODEL_FRAME:
            return pin.SE3.Identity()
        if name not in self.links and name not in self.joints:
            raise self.fail(el, f"{name!r} names neither a link nor a joint of the model (nor {MODEL_FRAME!r})", owner)
        if name not in self.poses:
            if name in self.resolving:
                raise self.fail(el, f"the poses' relative_to form a cycle through {name!r}", owner)
            self.resolving.add(name)
            target = self.links.get(name)
            if target is None:
                target = self.joints[name]
                default = self.endpoint(target, "child")
            else:
                default = MODEL_FRAME
            local, relative, where = self.pose(target, target)
            self.poses[name] = self.frame(relative or default, where, target) * local
            self.resolving.discard(name)
        return self.poses[name]

    def local(self, el: ET.Element, link: str, owner: ET.Element) -> pin.SE3:
        """The placement of an inertial or visual in its link's frame."""
        local, relative, where = self.pose(el, owner)
        if relative is None or relative == link:
            return local
        return self.frame(link, where, owner).actInv(self.frame(relative, where, owner) * local)

    def endpoint(self, joint: ET.Element, tag: str) -> str:
        el = joint.find(tag)
        name = "" if el is None else (el.text or "").strip()
        if el is None or not name:
            raise self.fail(joint, f"has no <{tag}>")
        if name not in self.links and not (tag == "parent" and name == WORLD):
            raise self.fail(el, f"names {name!r}, which is not a link of the model", joint)
        return name

    # -- the tree ---------------------------------------------------------------------------------

    def spanning_tree(self) -> tuple[str, ET.Element | None, list[ET.Element], list[ET.Element]]:
        """(the root link, the joint fixing it to the world or None, the tree joints breadth-first, the cuts)."""
        ends = {name: (self.endpoint(j, "parent"), self.endpoint(j, "child")) for name, j in self.joints.items()}
        for name, (parent, child) in ends.items():
            if parent == child:
                raise self.fail(self.joints[name], f"its parent and child are the same link {child!r}")
        to_world = [name for name, (parent, _) in ends.items() if parent == WORLD]
        if len(to_world) > 1:
            raise self.fail(self.joints[to_world[1]], f"a second joint to the world (the first is {to_world[0]!r})")
        world_joint = self.joints[to_world[0]] if to_world else None
        if world_joint is not None:
            kind = world_joint.get("type")
            if kind != "fixed":
                raise self.fail(world_joint, f"type={kind!r} to the world: only fixed bases are read so far")
            root = ends[to_world[0]][1]
        else:
            children = {child for _, child in ends.values()}
            roots = [name for name in self.links if name not in children]
            if len(roots) != 1:
                what = "every link is a joint's child" if not roots else f"the links {roots} are no joint's child"
                raise self.fail(self.model, f"{what}: the model needs exactly one root link")
            root = roots[0]
        by_parent: dict[str, list[str]] = {}
        for name, (parent, _) in ends.items():
            by_parent.setdefault(parent, []).append(name)
        in_tree, queue, tree, cuts = {root}, [root], [], []
        while queue:
            for name in by_parent.get(queue.pop(0), []):
                joint, child = self.joints[name], ends[name][1]
                if child in in_tree:
                    cuts.append(joint)
                else:
                    tree.append(joint)
                    in_tree.add(child)
                    queue.append(child)
        for name, link in self.links.items():
            if name not in in_tree:
                raise self.fail(link, f"is not reached from the root link {root!r} through parent-to-child joints")
        return root, world_joint, tree, cuts

    # -- the URDF ---------------------------------------------------------------------------------

    def urdf(self) -> SdfAsUrdf:
        root, world_joint, tree, cuts = self.spanning_tree()
        if not cuts:
            raise self.fail(self.model, "no joint closes a loop: the model is a tree, not a closed chain")
        placed, relative, where = self.pose(self.model, self.model)
        if relative not in (None, WORLD):
            raise self.fail(where, f"relative_to={relative!r}: a model's pose is in the world", self.model)
        robot = ET.Element("robot", {"name": self.model.get("name", "sdf")})
        ET.SubElement(robot, "link", {"name": WORLD})
        base_name = f"{root}__to_world" if world_joint is None else str(world_joint.get("name"))
        base = self._joint(robot, base_name, "fixed", WORLD, root)
        _origin(base, placed * self.frame(root, self.model, self.model))
        for name, link in self.links.items():
            self._link(robot, name, link, moving=name != root)
        for joint in tree:
            self._tree_joint(robot, joint)
        for joint in cuts:
            self._cut(robot, joint)
        passive = tuple(d for d in (self._dynamics(j) for j in self.joints.values()) if d is not None)
        ET.indent(robot)
        text = '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
        return SdfAsUrdf(text, passive, tuple(self.missing))

    def _fresh(self, name: str, el: ET.Element) -> str:
        if name in self.links or name in self.joints:
            raise self.fail(self.links.get(name, self.joints.get(name, el)), f"the name {name!r} is the reader's own")
        return name

    def _joint(self, robot: ET.Element, name: str, kind: str, parent: str, child: str) -> ET.Element:
        joint = ET.SubElement(robot, "joint", {"name": name, "type": kind})
        ET.SubElement(joint, "parent", {"link": parent})
        ET.SubElement(joint, "child", {"link": child})
        return joint

    def _link(self, robot: ET.Element, name: str, link: ET.Element, moving: bool) -> None:
        out = ET.SubElement(robot, "link", {"name": name})
        inertial = link.find("inertial")
        if inertial is None and moving:
            self.warn(link, "has no <inertial>: SDF's default, 1 kg with a unit inertia at the link origin, is used")
        mass = self.number(inertial, "mass", 1.0, link)
        tensor = None if inertial is None else inertial.find("inertia")
        moments = {k: self.number(tensor, k, 1.0 if k in ("ixx", "iyy", "izz") else 0.0, link) for k in _INERTIA}
        el = ET.SubElement(out, "inertial")
        _origin(el, pin.SE3.Identity() if inertial is None else self.local(inertial, name, link))
        ET.SubElement(el, "mass", {"value": _num(mass)})
        ET.SubElement(el, "inertia", {k: _num(v) for k, v in moments.items()})
        for i, visual in enumerate(link.findall("visual")):
            self._visual(out, f"{name}_visual{i}", name, link, visual)

    def _visual(self, out: ET.Element, default: str, name: str, link: ET.Element, visual: ET.Element) -> None:
        geometry = visual.find("geometry")
        shape = None if geometry is None or len(geometry) == 0 else geometry[0]
        if shape is None or shape.tag not in ("box", "cylinder", "sphere", "mesh"):
            kind = "no geometry" if shape is None else f"a <{shape.tag}>"
            self.warn(visual, f"{kind} is not drawn (box, cylinder, sphere and mesh are)", link)
            return
        attrs: dict[str, str]
        if shape.tag == "box":
            size = shape.find("size")
            attrs = {"size": "1 1 1" if size is None else _vec(self.numbers(size, visual, (3,)))}
        elif shape.tag == "cylinder":
            attrs = {k: _num(self.number(shape, k, 1.0, visual)) for k in ("radius", "length")}
        elif shape.tag == "sphere":
            attrs = {"radius": _num(self.number(shape, "radius", 1.0, visual))}
        else:
            uri_el = shape.find("uri")
            uri = "" if uri_el is None else (uri_el.text or "").strip()
            if uri_el is None or not uri:
                raise self.fail(shape, "has no <uri>", visual)
            path = resolve_model_uri(uri, self.folder)
            if path is None:
                self.missing.append(uri)
                self.warn(uri_el, f"mesh {uri!r} not found: the visual is left out", visual)
                return
            scale = shape.find("scale")
            attrs = {
                "filename": str(path),
                "scale": "1 1 1" if scale is None else _vec(self.numbers(scale, visual, (3,))),
            }
        el = ET.SubElement(out, "visual", {"name": visual.get("name") or default})
        _origin(el, self.local(visual, name, link))
        ET.SubElement(ET.SubElement(el, "geometry"), shape.tag, attrs)
        material = visual.find("material")
        colours = (
            []
            if material is None
            else [c for c in (material.find("diffuse"), material.find("ambient")) if c is not None]
        )
        if colours:
            colour = colours[0]
            rgba = self.numbers(colour, visual, (3, 4))
            mat = ET.SubElement(el, "material", {"name": f"{name}__{el.get('name')}__colour"})
            ET.SubElement(mat, "color", {"rgba": _vec([*rgba, 1.0][:4])})

    def _axis(self, joint: ET.Element, placement: pin.SE3) -> np.ndarray:
        """The unit axis of a joint in its own frame (``placement``: the joint frame in the model frame)."""
        axis = joint.find("axis")
        xyz = None if axis is None else axis.find("xyz")
        a = np.array([0.0, 0.0, 1.0]) if xyz is None else np.array(self.numbers(xyz, joint, (3,)))
        norm = float(np.linalg.norm(a))
        if norm == 0.0:
            raise self.fail(joint if xyz is None else xyz, "the axis is zero", joint)
        expressed = None if xyz is None else (xyz.get("expressed_in") or "").strip() or None
        parent_frame = None if axis is None else axis.find("use_parent_model_frame")
        if expressed is None and parent_frame is not None and self.flag(parent_frame, joint):
            expressed = MODEL_FRAME
        if expressed is not None:
            where = xyz if xyz is not None else joint
            a = placement.rotation.T @ self.frame(expressed, where, joint).rotation @ a
        return a / norm

    def _limits(self, joint: ET.Element) -> dict[str, str]:
        axis = joint.find("axis")
        limit = None if axis is None else axis.find("limit")
        lower = self.number(limit, "lower", -UNLIMITED, joint)
        upper = self.number(limit, "upper", UNLIMITED, joint)
        if lower > upper:
            raise self.fail(joint if limit is None else limit, f"lower {lower!r} > upper {upper!r}", joint)
        out = {"lower": _num(lower), "upper": _num(upper)}
        for key in ("effort", "velocity"):
            value = self.number(limit, key, -1.0, joint)  # SDF: -1 is no limit
            out[key] = _num(UNLIMITED if value < 0.0 else value)
        return out

    def _tree_joint(self, robot: ET.Element, joint: ET.Element) -> None:
        name, kind = str(joint.get("name")), joint.get("type") or ""
        if kind not in TREE_JOINT_TYPES:
            raise self.fail(
                joint,
                f"type={kind!r} in the spanning tree is not read yet (tree joints: {sorted(TREE_JOINT_TYPES)}; "
                "a ball joint may close a loop)",
            )
        parent, child = self.endpoint(joint, "parent"), self.endpoint(joint, "child")
        X_parent, X_child = self.frame(parent, joint, joint), self.frame(child, joint, joint)
        if kind == "fixed":
            _origin(self._joint(robot, name, "fixed", parent, child), X_parent.actInv(X_child))
            return
        X_joint = self.frame(name, joint, joint)
        in_joint = X_joint.actInv(X_child)
        own_frame = bool(np.max(np.abs(in_joint.homogeneous - np.eye(4))) <= 1e-15)
        body = child if own_frame else self._fresh(f"{name}__frame", joint)
        out = self._joint(robot, name, TREE_JOINT_TYPES[kind], parent, body)
        _origin(out, X_parent.actInv(X_joint))
        ET.SubElement(out, "axis", {"xyz": _vec(self._axis(joint, X_joint))})
        limits = self._limits(joint)
        if kind == "continuous":
            limits = {k: limits[k] for k in ("effort", "velocity")}
        ET.SubElement(out, "limit", limits)
        dynamics = self._dynamics(joint)
        if dynamics is not None and (dynamics.damping or dynamics.friction):
            ET.SubElement(out, "dynamics", {"damping": _num(dynamics.damping), "friction": _num(dynamics.friction)})
        if not own_frame:
            ET.SubElement(robot, "link", {"name": body})
            _origin(self._joint(robot, self._fresh(f"{body}_to_{child}", joint), "fixed", body, child), in_joint)

    def _cut(self, robot: ET.Element, joint: ET.Element) -> None:
        name, kind = str(joint.get("name")), joint.get("type") or ""
        if kind not in CUT_JOINT_TYPES:
            raise self.fail(joint, f"type={kind!r} closes a loop: cuts are {sorted(CUT_JOINT_TYPES)}")
        loop = ET.SubElement(robot, "loop_joint", {"name": name, "type": CUT_JOINT_TYPES[kind]})
        X_joint = self.frame(name, joint, joint)
        for tag, side in (("link1", "parent"), ("link2", "child")):
            link = self.endpoint(joint, side)
            cut = self.frame(link, joint, joint).actInv(X_joint)
            rpy = (0.0, 0.0, 0.0) if kind == "ball" else pin.rpy.matrixToRpy(np.asarray(cut.rotation))
            ET.SubElement(loop, tag, {"link": link, "xyz": _vec(np.asarray(cut.translation)), "rpy": _vec(rpy)})
        if CUT_JOINT_TYPES[kind] in ("revolute", "prismatic"):  # both cut frames are the joint frame
            ET.SubElement(loop, "axis", {"xyz": _vec(self._axis(joint, X_joint))})

    def _dynamics(self, joint: ET.Element) -> JointDynamics | None:
        axis = joint.find("axis")
        el = None if axis is None else axis.find("dynamics")
        if el is None:
            return None
        values = {k: self.number(el, k, 0.0, joint) for k in _DYNAMICS}
        return JointDynamics(str(joint.get("name")), **values)


_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
_DYNAMICS = ("damping", "friction", "spring_stiffness", "spring_reference")


def sdf_to_urdf(text: str, *, source: str | None = None, folder: str | Path | None = None) -> SdfAsUrdf:
    """The URDF (with ``<loop_joint>`` cuts) an SDF model translates to, with what URDF cannot hold.

    Args:
        text: the SDF text.
        source: the file's name for the messages; default ``<SDF text>``.
        folder: where meshes are looked for first (the file's folder); default the current folder.

    Raises:
        ModelError: what the module docstring lists as refused, naming the file, element and line.
    """
    return _Translator(text, source or TEXT_SOURCE, Path(folder) if folder is not None else Path.cwd()).urdf()


def chain_from_sdf_text(
    text: str,
    *,
    source: str | None = None,
    folder: str | Path | None = None,
    reference_q: np.ndarray | None = None,
    tolerance: float = CLOSURE_TOLERANCE_M,
) -> ClosedChain:
    """The closed chain an SDF model describes (see the module docstring).

    Args:
        text, source, folder: as for :func:`sdf_to_urdf`.
        reference_q: configuration at which every cut must be assembled, shape (nq,); default
            ``pin.neutral(model)``: the pose the file describes.
        tolerance: largest gap accepted there [m] (and angle [rad] for a fixed cut).

    Raises:
        ModelError: a refused model (:func:`sdf_to_urdf`), or one the URDF reader refuses (its message,
            after the file's name; a loop is named after its SDF joint).
    """
    translated = sdf_to_urdf(text, source=source, folder=folder)
    try:
        chain = chain_from_urdf_text(translated.urdf, reference_q=reference_q, tolerance=tolerance)
    except ModelError as exc:
        raise ModelError(f"{source or TEXT_SOURCE}: {exc}") from None
    return replace(chain, passive=translated.passive, missing_meshes=translated.missing_meshes)


def load_closed_chain_sdf(
    sdf: str | Path, *, reference_q: np.ndarray | None = None, tolerance: float = CLOSURE_TOLERANCE_M
) -> ClosedChain:
    """The closed chain of an SDF file (a path), or of an SDF text (holds a ``<``; meshes from the current folder).

    Raises:
        ModelError: the file cannot be read, or the model is refused (:func:`chain_from_sdf_text`).
    """
    if isinstance(sdf, str) and "<" in sdf:
        return chain_from_sdf_text(sdf, reference_q=reference_q, tolerance=tolerance)
    path = Path(sdf)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelError(f"cannot read SDF file {str(path)!r}: {exc.strerror}") from None
    return chain_from_sdf_text(text, source=str(path), folder=path.parent, reference_q=reference_q, tolerance=tolerance)
