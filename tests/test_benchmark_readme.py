"""The README's speed table is what scripts/benchmark.py rendered from the committed results."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(
    not (ROOT / "docs" / "benchmark.json").exists(),
    reason="no committed benchmark results: run python scripts/benchmark.py --readme README.md",
)


def _benchmark():
    spec = importlib.util.spec_from_file_location("benchmark", ROOT / "scripts" / "benchmark.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_readme_speed_table_is_the_rendering_of_the_committed_json():
    bench = _benchmark()
    data = json.loads((ROOT / "docs" / "benchmark.json").read_text(encoding="utf-8"))
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    block = readme[readme.index(bench.BEGIN) : readme.index(bench.END) + len(bench.END)]
    assert block == bench.render_table(data)


def test_every_benchmark_line_is_a_median_of_at_least_five_runs_with_its_spread():
    data = json.loads((ROOT / "docs" / "benchmark.json").read_text(encoding="utf-8"))
    assert data["repeat"] >= 5
    for row in data["rows"]:
        s = row["stats"]
        assert s["n"] >= 5 and s["min"] <= s["median"] <= s["max"], row["key"]
    assert data["last_line"].startswith("per_sample_us=")
