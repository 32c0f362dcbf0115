"""The README's table of checks shows what this test session measured (runs last: 'zz').

For every row whose numbers were all measured in this session, each bound in the README must hold
(measured <= bound) and be tight (bound <= 1.2 x measured, the rounding up to two digits adds at most
10 %); counts must be equal, and "up to" values within 1 %. Regenerate the table with
``python scripts/readme_numbers.py``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import readme_checks as rc
from conftest import MEASURED

README = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")


def _readme_rows() -> dict[str, str]:
    block = README[README.index(rc.BEGIN) : README.index(rc.END)]
    return {m.group(1).strip(): m.group(2).strip() for m in re.finditer(r"^\| (.+?) \| (.+) \|$", block, re.M)}


@pytest.mark.parametrize(("label", "template"), rc.ROWS, ids=[label for label, _ in rc.ROWS])
def test_the_readme_row_shows_what_the_tests_measured(label, template):
    needed = rc.keys(template)
    if not all(k in MEASURED for k in needed):
        pytest.skip(f"not measured in this session: {[k for k in needed if k not in MEASURED]}")
    rows = _readme_rows()
    assert label in rows, f"README table lacks the row {label!r}"
    shown = rows[label]
    pattern = re.escape(template)
    for k in re.findall(r"\{([#~]?\w+)\}", template):
        pattern = pattern.replace(re.escape("{" + k + "}"), r"([-+.\de]+)")
    m = re.fullmatch(pattern, shown)
    assert m, f"README row {label!r} reads {shown!r}; expected the shape {template!r}"
    for k, text in zip(re.findall(r"\{([#~]?\w+)\}", template), m.groups()):
        value, x = float(text), MEASURED[k.lstrip("#~")]
        if k.startswith("#"):
            assert value == x, (label, k, value, x)
        elif k.startswith("~"):
            assert value == pytest.approx(x, rel=0.01), (label, k, value, x)
        else:
            assert x <= value <= max(1.2 * x, 1e-300), (label, k, value, x)


def test_the_readme_shock_table_shows_the_default_scenario_as_measured():
    needed = [k for _, a, b in rc.SHOCK_ROWS for k in rc.keys(a + b)]
    if not all(k in MEASURED for k in needed):
        pytest.skip("the default shock scenario was not run in this session")
    block = README[README.index(rc.SHOCK_BEGIN) : README.index(rc.SHOCK_END) + len(rc.SHOCK_END)]
    assert block == rc.render_shock(MEASURED)
