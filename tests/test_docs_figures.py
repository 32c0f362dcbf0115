"""The figures committed in docs/figures are what scripts/generate_figures.py makes now.

PNG bits differ between machines (fonts, libraries), so the check compares what is drawn: the script runs
the commands again and compares, figure by figure, the fingerprints of the data drawn with the manifest
committed beside the figures (tolerance and its derivation: the script's docstring), the input files'
hashes, and each committed PNG with the manifest's hash of it. Regenerate with
``PYTHONPATH=src python scripts/generate_figures.py`` when this fails.
"""

from __future__ import annotations

import copy
import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("generate_figures", ROOT / "scripts" / "generate_figures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def committed(script):
    return json.loads(script.MANIFEST.read_text(encoding="utf-8"))["figures"]


@pytest.fixture(scope="module")
def fresh(script, tmp_path_factory):
    """The manifest entries the script makes now (it runs the four commands: about 20 s of one core)."""
    return script.entries(script.run_all(tmp_path_factory.mktemp("figures")))


def test_every_committed_figure_is_in_the_manifest_with_its_png(script, committed):
    pngs = sorted(p.name for p in script.FIGURES_DIR.glob("*.png"))
    assert pngs == sorted(committed) == sorted(script.FIGURES)
    for name in pngs:
        assert script.sha256(script.FIGURES_DIR / name) == committed[name]["png_sha256"], name


def test_the_committed_figures_draw_what_the_commands_draw_now(script, committed, fresh):
    assert script.differences(committed, fresh, script.FIGURES_DIR) == []


def test_a_moved_number_or_a_changed_input_makes_a_figure_stale(script, committed, fresh):
    """The check can fail: a drawn maximum moved by 1e-4 of its size (a parameter's worth, far above another
    machine's rounding) and an edited input file are each reported, naming the figure."""
    moved = copy.deepcopy(fresh)
    stats = moved["fig3_driving_forces_config1.png"]["drawn"]["Fd1_N"]
    stats["max"] *= 1 + 1e-4
    reasons = script.differences(committed, moved, script.FIGURES_DIR)
    assert len(reasons) == 1 and reasons[0].startswith("fig3_driving_forces_config1.png: Fd1_N max")
    edited = copy.deepcopy(fresh)
    edited["workspace_singular_twisted.png"]["inputs_sha256"]["docs/twisted_design.toml"] = "0" * 64
    (reason,) = script.differences(committed, edited, script.FIGURES_DIR)
    assert reason.startswith("workspace_singular_twisted.png: inputs_sha256 changed")
