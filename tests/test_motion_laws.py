"""Motion laws: the configuration a law reports without evaluating the motion is the motion's own."""

from __future__ import annotations

import numpy as np
import pytest

import pus3sp
from pus3sp.motion.laws import MotionLaw

T = np.array([0.0, 0.5, 1.999999, 2.0, 2.000001, 3.7, 4.0])  # around the switch at t = 2 s


@pytest.mark.parametrize("force_config", [None, 1, 2])
def test_the_case_study_law_knows_its_configuration_without_evaluating_the_motion(force_config):
    law = pus3sp.CaseStudyLaw(pus3sp.CaseStudy(), pus3sp.MechanismParams(), force_config)
    np.testing.assert_array_equal(law.config_at(T), law(T).config)


def test_any_law_reports_the_configuration_of_its_motion_by_default():
    case = pus3sp.CaseStudyLaw(pus3sp.CaseStudy(), pus3sp.MechanismParams())
    np.testing.assert_array_equal(MotionLaw.config_at(case, T), [1, 1, 1, 2, 2, 2, 2])
