"""The tree shows the architecture: the generic core stands alone, imports form no circle, no module
reaches into another's private names, and the core's modules stay small enough to read.

All checks read the source (``ast``), lazy imports inside functions included; the one at run time
imports the core in a fresh interpreter and lists what it loaded.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "pus3sp"
APPLICATION = ("pus3sp.model", "pus3sp.dynamics", "pus3sp.motion", "pus3sp.studies", "pus3sp.simulation")
#: The core may import these leaves of the package, and nothing else of it outside pus3sp.closedchain.
CORE_MAY_IMPORT = ("pus3sp.errors", "pus3sp.tolerances", "pus3sp.vectors", "pus3sp.deprecation", "pus3sp.resources")
MAX_CORE_LINES = 700


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _type_checking_only(tree: ast.Module) -> set[int]:
    """ids of the import nodes under ``if TYPE_CHECKING:`` (never run)."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            skip |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return skip


def _imports(name: str, path: Path) -> list[tuple[str, list[str], int]]:
    """(module, names, line) of every import the file runs, wherever it stands (relative imports resolved;
    imports for type checkers only left out)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    skip = _type_checking_only(tree)
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(alias.name, [], node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, module] if module else base)
            out.append((module, [alias.name for alias in node.names], node.lineno))
    return out


def _package_of(name: str) -> str:
    return name if MODULES[name].name == "__init__.py" else name.rpartition(".")[0]


def _targets(module: str, names: list[str]) -> set[str]:
    """The project modules an import statement loads explicitly: the module, or the submodules it names
    (``from pkg import sub``; the package's own ``__init__`` then counts only if a name is not a submodule)."""
    subs = {f"{module}.{n}" for n in names if f"{module}.{n}" in MODULES}
    if module in MODULES and (not names or len(subs) < len(names)):
        subs.add(module)
    return subs


GRAPH = {
    name: set().union(*[_targets(m, ns) for m, ns, _ in _imports(name, path)] or [set()]) - {name}
    for name, path in MODULES.items()
}


def test_the_core_loads_nothing_of_the_application():
    code = (
        "import sys, pus3sp.closedchain, pus3sp.closedchain.formats\n"
        f"print([m for m in sys.modules if m.startswith({APPLICATION!r})])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_core_imports_only_itself_and_the_packages_leaves():
    offenders = []
    for name, path in MODULES.items():
        if not name.startswith("pus3sp.closedchain"):
            continue
        for module, _, line in _imports(name, path):
            inside = module.startswith("pus3sp.closedchain") or module in CORE_MAY_IMPORT
            if module.startswith("pus3sp") and not inside:
                offenders.append(f"{path.relative_to(SRC)}:{line} imports {module}")
    assert offenders == []


def test_no_module_imports_a_private_name_of_another():
    """A private name (``_x``, not a dunder) is never imported from another module; a private module
    (``pkg._m``) only from inside its own package."""
    offenders = []
    for name, path in MODULES.items():
        for module, names, line in _imports(name, path):
            if not module.startswith("pus3sp"):
                continue
            for n in names:
                full = f"{module}.{n}"
                if not n.startswith("_") or n.startswith("__"):
                    continue
                if full in MODULES and _package_of(name).startswith(module):
                    continue  # a private module of the importer's own package
                offenders.append(f"{path.relative_to(SRC)}:{line} imports {n} from {module}")
            parts = module.split(".")
            for i, part in enumerate(parts):
                if part.startswith("_") and not part.startswith("__"):
                    owner = ".".join(parts[:i])
                    if not _package_of(name).startswith(owner):
                        offenders.append(f"{path.relative_to(SRC)}:{line} imports the private module {module}")
    assert offenders == []


def test_there_is_no_import_circle():
    """Depth-first search for a back edge over every explicit import, lazy ones included."""
    state: dict[str, int] = {}
    circles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(GRAPH.get(node, ())):
            if state.get(nxt) == 1:
                circles.append(" -> ".join([*stack[stack.index(nxt) :], nxt]))
            elif nxt not in state:
                visit(nxt, [*stack, nxt])
        state[node] = 2

    for name in sorted(GRAPH):
        if name not in state:
            visit(name, [name])
    assert circles == []


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.startswith("pus3sp.closedchain")))
def test_no_module_of_the_core_is_longer_than_700_lines(name):
    lines = MODULES[name].read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_CORE_LINES, f"{MODULES[name].relative_to(SRC)} has {lines} lines"
