"""The batched engine: the same forces, singular instants and flags as the Pinocchio reference path."""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp.dynamics import batched, reference
from pus3sp.errors import SingularityError
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import case_study_motion
from pus3sp.params import CaseStudy, MechanismParams

CS = CaseStudy()
FIELDS = ("Fd", "rod_force", "F4_Q", "M4_Q", "F_ext", "F_spring", "p")


@pytest.fixture(scope="module")
def fast(case_study):
    mech = case_study.mechanism
    return batched.inverse_dynamics(mech, case_study.law, case_study.motion.t)


def _rows(a):
    return a if a.ndim == 2 else a[:, None]


def test_regular_samples_agree_with_the_reference_to_round_off(case_study, fast):
    """|x_fast - x_ref| <= 1e-13 cond max(1, |x|): two exact formulations differ by rounding, which the
    conditioning of the force system amplifies (measured: <= 4e-12 relative, 1e-14 relative / cond)."""
    ref = case_study.forces
    ok = ref.singular == ""
    for name in FIELDS:
        a, b = _rows(getattr(ref, name)), _rows(getattr(fast, name))
        scale = np.maximum(1.0, np.max(np.abs(a), axis=1))
        err = np.max(np.abs(a - b), axis=1)
        assert np.all(err[ok] <= 1e-13 * ref.cond[ok] * scale[ok]), name


def test_removable_limits_agree_with_the_reference(case_study, fast):
    ref = case_study.forces
    sing = ref.singular == "removable"
    assert sing.sum() == 5
    for name in FIELDS:
        np.testing.assert_allclose(_rows(getattr(fast, name))[sing], _rows(getattr(ref, name))[sing], atol=1e-9)


def test_same_singular_instants_and_flags_as_the_reference(case_study, fast):
    ref = case_study.forces
    assert [s.kind for s in fast.singularities] == [s.kind for s in ref.singularities]
    np.testing.assert_allclose([s.t_s for s in fast.singularities], [s.t_s for s in ref.singularities], atol=1e-9)
    assert np.array_equal(fast.singular, ref.singular)
    np.testing.assert_array_equal(fast.cond, ref.cond)


def test_rods_with_mass_are_refused():
    mech = build_mechanism(MechanismParams(m_rod=0.1))
    with pytest.raises(ValueError, match="massless rods"):
        batched.inverse_dynamics(mech, case_study_motion(CS, mech.params, np.array([0.3])))


def test_singular_sample_without_motion_function_is_an_error(mech):
    with pytest.raises(SingularityError, match="is singular"):
        batched.inverse_dynamics(mech, case_study_motion(CS, mech.params, np.array([1.0])))


def test_rod_length_closure_holds_with_its_rates(fast):
    """The batched engine's own closure check: | |A_i - U_i| - l1 | and its first two time derivatives."""
    assert np.max(fast.closure_residual[:, 0]) <= 1e-12
    assert np.max(fast.closure_residual[:, 1:]) <= 1e-10


def test_a_sign_change_between_samples_without_motion_function_is_unresolved(mech):
    """Without the motion as a function of time nothing can locate or classify it: say so."""
    mo = case_study_motion(CS, mech.params, np.arange(1, 201) * 0.0095)  # steps over t = 0.7295 and 1.0
    for engine in (batched, reference):
        kinds = {s.kind for s in engine.inverse_dynamics(mech, mo).singularities}
        assert kinds == {"unresolved"}, engine.ENGINE


def test_both_engines_report_one_inconsistency_per_pole(case_study, fast):
    """One definition (|M^T b| / |b| on the platform's 6 x 6 wrench system): at each parallel instant the two
    engines, which locate it to ~1e-12 s by different methods, give the same value to 1e-6 relative (it is
    continuous in t; it once differed by a factor of 7, 0.0052 against 0.036, when each engine used its own
    system)."""
    ref = [s for s in case_study.forces.singularities if s.kind == "parallel"]
    bat = [s for s in fast.singularities if s.kind == "parallel"]
    assert len(ref) == len(bat) == 4
    for a, b in zip(ref, bat):
        assert a.inconsistency == pytest.approx(b.inconsistency, rel=1e-6)
        assert a.inconsistency > 1e-3  # parallel: far above the consistency threshold
