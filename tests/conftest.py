"""Shared fixtures: the prototype model and the paper's case study, computed once per session."""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp.closedchain.state import Workspace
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
