"""What a new user reads first: the install extras and the commands' help."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from pus3sp.cli import main

ROOT = Path(__file__).resolve().parents[1]

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def test_mujoco_installs_with_an_extra_of_its_own_as_the_readme_says():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    extra = project["optional-dependencies"]["mujoco"]
    assert [re.split(r"[<>=!~; ]", r, maxsplit=1)[0] for r in extra] == ["mujoco"]
    assert not any(r.startswith("mujoco") for r in project["dependencies"])  # not needed to write MJCF
    assert 'pip install "pus3sp[mujoco]"' in (ROOT / "README.md").read_text(encoding="utf-8")


def test_view_help_says_it_animates_any_chain_given_by_model_or_urdf(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["view", "--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    description = text.split("options:", 1)[0]
    assert all(option in description for option in ("--model", "--urdf", "--motion"))
    assert "--model FILE, --urdf FILE" in text


def test_the_readme_introduces_platform_motion_with_every_field_in_order():
    """Where the README first names PlatformMotion it spells out its constructor, field by field."""
    import dataclasses

    import pus3sp

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    first = text.index("PlatformMotion")
    signature = re.search(r"`PlatformMotion\(([^)]*)\)`", text)
    assert signature is not None and signature.start() - first < 400  # in the paragraph that introduces it
    fields = [f.name for f in dataclasses.fields(pus3sp.PlatformMotion)]
    assert [s.strip() for s in signature.group(1).split(",")] == fields


def test_the_readmes_function_law_example_defines_the_function_it_wraps():
    block = re.search(r"```python\n(.*?pus3sp\.FunctionLaw\((\w+).*?)```", (ROOT / "README.md").read_text(), re.S)
    assert block is not None
    assert re.search(rf"^def {block.group(2)}\(t\)", block.group(1), re.M)
