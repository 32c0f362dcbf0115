"""The README describes the package as it is: its layout section lists every module of the tree, and its
Python example runs importing only ``pus3sp``."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _section(title: str) -> str:
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start : end if end > 0 else None]


def test_layout_section_names_every_module_of_the_package():
    layout = _section("Layout")
    words = set(re.findall(r"[A-Za-z_][\w]*\.py|[A-Za-z_]\w*/", layout))
    missing = []
    for path in sorted((ROOT / "src" / "pus3sp").rglob("*.py")):
        rel = path.relative_to(ROOT / "src" / "pus3sp")
        if rel.name == "__init__.py" and len(rel.parts) > 1:
            continue  # a package's __init__ is implied by its folder
        if rel.name not in words or any(f"{part}/" not in words for part in rel.parts[:-1]):
            missing.append(str(rel))
    assert not missing, f"README layout lacks {missing}"


def test_layout_section_names_no_module_that_does_not_exist():
    layout = _section("Layout")
    names = {p.name for p in (ROOT / "src" / "pus3sp").rglob("*.py")}
    stale = sorted(set(re.findall(r"\b([a-z_]+\.py)\b", layout)) - names)
    assert not stale, f"README layout names {stale}, which are not in the tree"


def test_python_example_runs_importing_only_pus3sp():
    block = re.search(r"```python\n(.*?)```", _section("Change the mechanism, the motion or the loads"), re.S)
    assert block is not None
    code = block.group(1)
    imports = re.findall(r"^\s*(?:from|import)\s+([\w.]+)", code, re.M)
    assert imports and set(imports) == {"pus3sp"}
    namespace: dict = {}
    exec(compile(code, "README example", "exec"), namespace)  # the README's own example
    forces = namespace["forces"]
    assert forces.is_valid() and len(forces.singularities) == 9
