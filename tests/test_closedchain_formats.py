"""The closed-chain core's model formats: one reader registry, the old module names as deprecation shims,
and the layering (the chain description knows no format; no module reaches into another's private names).

``pus3sp.closedchain.chain`` holds the chain description, ``assembly`` the readers' one assembly check,
``formats`` the readers (URDF, MJCF) and the MJCF writer, dispatched by :func:`load_closed_chain` on the
document's root element. ``model``, ``loops`` and ``mjcf`` forward their old names with a DeprecationWarning.
"""

from __future__ import annotations

import ast
import importlib
import re
import sys
import warnings
from pathlib import Path

import pytest

from pus3sp.closedchain import chain as chain_module
from pus3sp.closedchain.formats import (
    Reader,
    format_of_text,
    load_closed_chain,
    readers,
    register_reader,
    unregister_reader,
    xml_root_tag,
)
from pus3sp.closedchain.formats.mjcf_write import chain_to_mjcf
from pus3sp.errors import InputError, ModelError
from pus3sp.library.planar import FiveBarParams, FourBarParams, fivebar_urdf, fourbar_urdf

ROOT = Path(__file__).resolve().parents[1]
CLOSEDCHAIN = ROOT / "src" / "pus3sp" / "closedchain"
C = "pus3sp.closedchain.chain"
F = "pus3sp.closedchain.formats"
U = "pus3sp.closedchain.formats.urdf"
R = "pus3sp.closedchain.formats.mjcf_read"
W = "pus3sp.closedchain.formats.mjcf_write"
M = "pus3sp.closedchain.formats.mjcf_common"
E = "pus3sp.errors"

MOVED = {
    "model": {
        "CLOSURE_TOLERANCE_M": C,
        "ClosedChain": C,
        "LoopJoint": C,
        "constraint_models": C,
        "load_closed_chain": F,
        "read_actuated_joints": U,
        "read_loop_joints": U,
        "InputError": E,
        "URDFError": E,
    },
    "loops": {
        "LOOP_ROWS": C,
        "SUPPORTED_LOOP_TYPES": C,
        "CutSide": C,
        "LoopJoint": C,
        "read_actuated_joints": U,
        "read_loop_joints": U,
        "URDFError": E,
    },
    "mjcf": {
        "MIN_BODY_INERTIA": W,
        "MIN_BODY_MASS": W,
        "MJ_MINVAL": W,
        "RESERVED_BODY_NAMES": W,
        "JointSpring": W,
        "Regularised": W,
        "chain_to_mjcf": W,
        "regularise_inertias": W,
        "LWA": R,
        "NUMERIC_ATTRIBUTES": R,
        "MjcfEquality": R,
        "Side": R,
        "is_mjcf_text": R,
        "load_closed_chain_mjcf": R,
        "mjcf_joint_locks": R,
        "parser_constraint_mismatches": R,
        "read_mjcf_actuated_joints": R,
        "read_mjcf_equalities": R,
        "CONTACT_OF_EQUALITY": M,
        "EQUALITY_OF_CONTACT": M,
        "LOOP_TYPE_OF_CONTACT": M,
        "CLOSURE_TOLERANCE_M": C,
        "ClosedChain": C,
        "CutSide": C,
        "LoopJoint": C,
        "ModelError": E,
    },
}
OLD_NAMES = [(old, name, new) for old, table in MOVED.items() for name, new in table.items()]


# --- (a) the old names: the same objects, with a DeprecationWarning -------------------------------------


@pytest.mark.parametrize(("old", "name", "new"), OLD_NAMES, ids=[f"{o}.{n}" for o, n, _ in OLD_NAMES])
def test_an_old_name_is_the_new_object_and_warns(old, name, new):
    shim = importlib.import_module(f"pus3sp.closedchain.{old}")
    match = re.escape(
        f"pus3sp.closedchain.{old}.{name} moved to {new}.{name}; the old name is removed in the next release"
    )
    with pytest.warns(DeprecationWarning, match=match):
        value = getattr(shim, name)
    assert value is getattr(importlib.import_module(new), name)


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_name_imports_with_from_and_warns_at_the_importing_line(old):
    name, new = next(iter(MOVED[old].items()))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        namespace: dict = {}
        exec(f"from pus3sp.closedchain.{old} import {name} as value", namespace)
    assert namespace["value"] is getattr(importlib.import_module(new), name)
    assert [w.category for w in caught] == [DeprecationWarning]
    assert caught[0].filename == "<string>"  # stacklevel=2: the line that used the old name


@pytest.mark.parametrize("old", sorted(MOVED))
def test_a_shim_has_no_other_name(old):
    shim = importlib.import_module(f"pus3sp.closedchain.{old}")
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        _ = shim.no_such_name
    assert not hasattr(shim, "_load")
    with pytest.raises(ImportError):
        exec(f"from pus3sp.closedchain.{old} import no_such_name", {})


@pytest.mark.parametrize("old", sorted(MOVED))
def test_a_shim_imports_only_the_moved_names_helper_when_it_runs(old):
    tree = ast.parse((CLOSEDCHAIN / f"{old}.py").read_text(encoding="utf-8"))
    imported = set()
    for node in tree.body:  # module level, outside `if TYPE_CHECKING:` (which never runs)
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module)
    assert imported <= {"__future__", "pus3sp.deprecation"}


# --- (b) the readers dispatch through load_closed_chain -----------------------------------------------------


@pytest.mark.parametrize("urdf_text", [fourbar_urdf(FourBarParams()), fivebar_urdf(FiveBarParams())])
def test_urdf_and_mjcf_texts_dispatch_to_their_readers_and_give_the_same_chain(urdf_text, tmp_path):
    from_urdf = load_closed_chain(urdf_text)
    mjcf_text = chain_to_mjcf(from_urdf)
    assert (format_of_text(urdf_text), format_of_text(mjcf_text)) == ("urdf", "mjcf")
    from_mjcf = load_closed_chain(mjcf_text)
    path = tmp_path / "chain.xml"
    path.write_text(mjcf_text, encoding="utf-8")
    from_file = load_closed_chain(path)
    assert from_urdf.urdf_text == urdf_text and from_mjcf.urdf_text == mjcf_text == from_file.urdf_text
    for other in (from_mjcf, from_file):
        assert (other.model.nq, other.model.nv, other.nc) == (from_urdf.model.nq, from_urdf.model.nv, from_urdf.nc)
        assert [lj.type for lj in other.loops] == [lj.type for lj in from_urdf.loops]
        assert other.actuated == from_urdf.actuated


def test_the_registry_holds_urdf_mjcf_and_sdf_and_takes_a_new_format():
    assert {n: r.root for n, r in readers().items()} == {"urdf": "robot", "mjcf": "mujoco", "sdf": "sdf"}
    four_bar = load_closed_chain(fourbar_urdf(FourBarParams()))
    seen = []

    def read_scene(src, text, reference_q, tolerance):
        seen.append((src, text, reference_q, tolerance))
        return four_bar

    scene = '<?xml version="1.0"?>\n<!-- a comment -->\n<scene version="1.0"><model name="m"/></scene>'
    assert xml_root_tag(scene) == "scene" and format_of_text(scene) == "urdf"  # unclaimed: the default reader
    register_reader(Reader("scene", root="scene", load=read_scene))
    try:
        with pytest.raises(InputError, match="registered already"):
            register_reader(Reader("scene", root="other", load=read_scene))
        with pytest.raises(InputError, match="registered already"):
            register_reader(Reader("other", root="sdf", load=read_scene))
        assert load_closed_chain(scene, tolerance=1e-6) is four_bar
        assert seen == [(scene, scene, None, 1e-6)]
    finally:
        unregister_reader("scene")
    assert sorted(readers()) == ["mjcf", "sdf", "urdf"]
    with pytest.raises(ModelError, match=r"root element is <scene>, expected <robot>"):
        load_closed_chain(scene)


def test_a_path_in_an_unreadable_or_unknown_format_names_itself(tmp_path):
    path = tmp_path / "model.scene"
    path.write_text('<scene version="1.0"/>', encoding="utf-8")
    with pytest.raises(ModelError, match=rf"^{re.escape(str(path))}: root element is <scene>, expected <robot>"):
        load_closed_chain(path)
    with pytest.raises(ModelError, match="cannot read URDF file"):
        load_closed_chain(tmp_path / "missing.urdf")
    sdf = tmp_path / "model.sdf"
    sdf.write_text('<sdf version="1.9"/>', encoding="utf-8")
    with pytest.raises(ModelError, match=rf"^{re.escape(str(sdf))}, line 1: <sdf>: holds 0 <model> elements"):
        load_closed_chain(sdf)


# --- (c) layering: no private names across modules, the chain knows no format, sizes ---------------------


def _layered_modules() -> list[Path]:
    return [CLOSEDCHAIN / "chain.py", CLOSEDCHAIN / "assembly.py", *sorted((CLOSEDCHAIN / "formats").glob("*.py"))]


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT / "src").with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[str, str | None, str | None]]:
    """(module, imported name or None, local name) of every import of a file, at any depth (lazy ones too)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path).rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, None, a.asname or a.name.partition(".")[0]) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, *([module] if module else [])])
            out += [(module, a.name, a.asname or a.name) for a in node.names]
    return out


@pytest.mark.parametrize("path", _layered_modules(), ids=lambda p: p.name)
def test_no_layered_module_imports_a_private_name_of_another(path):
    private = [
        f"{module}.{name}"
        for module, name, _ in _imports(path)
        if module != "__future__" and name is not None and name.startswith("_")
    ]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    modules = {local for module, name, local in _imports(path) if module.startswith("pus3sp") and local}
    private += [
        f"{node.value.id}.{node.attr}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and node.value.id in modules
        and node.attr.startswith("_")
        and not node.attr.startswith("__")
    ]
    assert private == []


@pytest.mark.parametrize("name", ["chain.py", "assembly.py"])
def test_the_chain_description_and_the_assembly_check_import_nothing_from_formats(name):
    project = {module for module, _, _ in _imports(CLOSEDCHAIN / name) if module.startswith("pus3sp")}
    project |= {
        f"{module}.{imported}"
        for module, imported, _ in _imports(CLOSEDCHAIN / name)
        if module == "pus3sp.closedchain" and imported
    }
    assert not any(m.startswith("pus3sp.closedchain.formats") for m in project)
    allowed = {"chain.py": {"pus3sp.errors"}, "assembly.py": {"pus3sp.errors", "pus3sp.closedchain.chain"}}[name]
    assert project <= allowed
    third_party = {m.partition(".")[0] for m, _, _ in _imports(CLOSEDCHAIN / name) if not m.startswith("pus3sp")}
    assert third_party - set(sys.stdlib_module_names) - {"__future__"} <= {"numpy", "pinocchio"}


@pytest.mark.parametrize("path", sorted((CLOSEDCHAIN / "formats").glob("*.py")), ids=lambda p: p.name)
def test_a_format_module_imports_neither_the_formats_package_nor_the_old_modules(path):
    modules = {module for module, _, _ in _imports(path)}
    old = {f"pus3sp.closedchain.{m}" for m in MOVED}
    assert not (modules & old)
    if path.name != "__init__.py":  # a submodule importing its package's __init__ would close a circle
        assert "pus3sp.closedchain.formats" not in modules


@pytest.mark.parametrize("path", _layered_modules(), ids=lambda p: p.name)
def test_no_layered_module_is_over_700_lines(path):
    assert len(path.read_text(encoding="utf-8").splitlines()) <= 700


def test_the_helpers_the_readers_share_are_public_and_documented():
    for name in ("cut_placement", "rigid_constraint", "check_inertias", "constraint_models"):
        assert getattr(chain_module, name).__doc__
