"""Shared fixtures: the prototype model and the paper's case study, computed once per session."""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp.closedchain.workspace import Workspace
from pus3sp.model.mechanism import Mechanism, build_mechanism
from pus3sp.motion.laws import case_study_motion
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import CaseStudy, MechanismParams
from pus3sp.studies.case_study import CaseStudyResult, run_case_study


@pytest.fixture(scope="session")
def mech() -> Mechanism:
    return build_mechanism(MechanismParams())


@pytest.fixture()
def ws(mech: Mechanism) -> Workspace:
    return Workspace.for_chain(mech.chain)


@pytest.fixture(scope="session")
def motion(mech: Mechanism) -> PlatformMotion:
    return case_study_motion(CaseStudy(), mech.params)


@pytest.fixture(scope="session")
def case_study() -> CaseStudyResult:
    return run_case_study()


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20141111)


# --- measured numbers: the README's check table is the rendering of what the tests measure -------------

#: key -> the largest value a test measured this session (see tests/test_zz_readme_numbers.py).
MEASURED: dict[str, float] = {}


@pytest.fixture()
def measured():
    """``measured(key, value)``: record a number a test checks, for the README's table of checks."""

    def record(key: str, value: float) -> None:
        MEASURED[key] = max(MEASURED.get(key, float("-inf")), float(value))

    return record


def pytest_sessionfinish(session, exitstatus):
    """With PUS3SP_MEASUREMENTS=FILE, write the measured numbers as JSON (scripts/readme_numbers.py)."""
    import json
    import os

    path = os.environ.get("PUS3SP_MEASUREMENTS")
    if path and MEASURED:
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(MEASURED, fh, indent=1, sort_keys=True)


@pytest.fixture(scope="session")
def cassie_file():
    """example-robot-data's cassie_v2.sdf (the test is skipped where it is not installed)."""
    from robot_files import cassie_path

    path = cassie_path()
    if path is None:
        pytest.skip("example-robot-data's cassie_v2.sdf is not installed")
    return path


@pytest.fixture(scope="session")
def cassie(cassie_file):
    """Cassie loaded from its SDF, with no warning (no mesh missing, no default inertia)."""
    import warnings

    from pus3sp.closedchain import load_closed_chain

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return load_closed_chain(cassie_file)
