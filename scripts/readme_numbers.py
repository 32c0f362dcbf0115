"""Write the README's table of checks from what the tests measure.

    python scripts/readme_numbers.py      # runs the measuring tests (~1 min), then rewrites the table

The numbers come from the tests that check them (the ``measured`` fixture of tests/conftest.py);
tests/test_zz_readme_numbers.py fails when the README and a test session disagree.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TESTS = [
    "test_forces.py",
    "test_independent_formulation.py",
    "test_power_balance.py",
    "test_forward_round_trip.py",
    "test_generic_core_ur5.py",
    "test_library_fourbar.py",
    "test_library_fivebar.py",
    "test_library_delta.py",
    "test_urdf.py",
    "test_simulation.py",
]


def main() -> int:
    sys.path.insert(0, str(ROOT / "tests"))
    import readme_checks as rc

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "measured.json"
        env = {**os.environ, "PUS3SP_MEASUREMENTS": str(out)}
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *(f"tests/{t}" for t in TESTS)]
        r = subprocess.run(cmd, cwd=ROOT, env=env)
        if r.returncode != 0:
            print("the measuring tests failed: the README is left as it was", file=sys.stderr)
            return 1
        values = json.loads(out.read_text(encoding="utf-8"))
    readme = ROOT / "README.md"
    text = readme.read_text(encoding="utf-8")
    start, end = text.index(rc.BEGIN), text.index(rc.END) + len(rc.END)
    text = text[:start] + rc.render_table(values) + text[end:]
    start, end = text.index(rc.SHOCK_BEGIN), text.index(rc.SHOCK_END) + len(rc.SHOCK_END)
    text = text[:start] + rc.render_shock(values) + text[end:]
    readme.write_text(text, encoding="utf-8")
    print(rc.render_table(values))
    print(rc.render_shock(values))
    return 0


if __name__ == "__main__":
    sys.exit(main())
