"""The command's front door answers at once: ``--version`` and ``--help`` import nothing heavy."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("numpy", "pinocchio", "matplotlib", "numba", "pyarrow", "scipy", "meshcat")

PROBE = """
import runpy, sys
sys.argv = ["pus3sp", *sys.argv[1:]]
try:
    runpy.run_module("pus3sp.cli", run_name="__main__")
except SystemExit:
    pass
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(%r))
print("HEAVY:" + ",".join(heavy), file=sys.stderr)
"""


@pytest.mark.parametrize("flag", ["--version", "--help"])
def test_the_front_door_imports_nothing_heavy(flag):
    out = subprocess.run([sys.executable, "-c", PROBE % (HEAVY,), flag], capture_output=True, text=True, check=True)
    assert "HEAVY:\n" in out.stderr or out.stderr.strip().endswith("HEAVY:"), out.stderr
    assert out.stdout.strip()


def test_the_version_is_the_packages():
    from pus3sp import __version__
    from pus3sp._version import __version__ as source

    assert __version__ == source and __version__.count(".") == 2
