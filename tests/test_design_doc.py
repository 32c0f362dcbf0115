"""docs/design.md quotes how far the prototype's singular surface is from zero torsion: the numbers are what
scripts/singular_surface_torsion.py measures with the workspace map's singularity measure."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import pus3sp

ROOT = Path(__file__).resolve().parents[1]
DESIGN = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location(
        "singular_surface_torsion", ROOT / "scripts" / "singular_surface_torsion.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def mech():
    return pus3sp.build_mechanism(pus3sp.MechanismParams())


def _largest(script, mech, tilt: float, d: float, config: int) -> float:
    """max |tau*| over a period of the pattern (the legs repeat every 120 deg, the surface every 60 deg)."""
    return max(abs(script.surface_torsion(mech, math.radians(a), tilt, d, config)) for a in np.arange(0.0, 60.0, 1.0))


def test_the_quoted_distance_at_a_tilt_of_0_3_rad_is_measured(script, mech):
    law = mech.slide_law
    locked = _largest(script, mech, 0.3, law.d0, 1)
    end_stop = _largest(script, mech, 0.3, law.d_end_stop, 2)
    assert 1e-4 < end_stop < locked < 1e-2  # near zero torsion, not on it
    quoted = f"at most {locked:.2e} rad with the slide locked (d = d0) and {end_stop:.2e} rad at the end stop"
    assert quoted.replace("e-03", "e-3").replace("e-04", "e-4") in " ".join(DESIGN.split())


def test_the_surface_passes_through_zero_torsion_at_the_quoted_azimuths(script, mech):
    """tau* vanishes at psi = 30 deg + k 60 deg (the doc's azimuths) and not in between."""
    d0 = mech.slide_law.d0
    for azimuth in (30.0, 90.0, 150.0):
        assert abs(script.surface_torsion(mech, math.radians(azimuth), 0.3, d0, 1)) < 1e-12
    assert abs(script.surface_torsion(mech, 0.0, 0.3, d0, 1)) > 1e-3
    assert "ψ = 30°, 90°, ..., 330°" in DESIGN
