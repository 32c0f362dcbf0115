"""Parameters: the paper's prototype by default, validated on construction, loadable from TOML."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pus3sp.errors import ParameterError
from pus3sp.model.slide_law import SlideLaw
from pus3sp.params import CaseStudy, MechanismParams, config_from_dict, load_config


def test_defaults_are_the_papers_prototype():
    p = MechanismParams()
    assert (p.a, p.b, p.l1, p.l0, p.d0, p.m, p.m_d, p.K, p.F_pre) == (
        0.2,
        0.25,
        0.28,
        0.55,
        0.15,
        2.0,
        0.5,
        600.0,
        40.0,
    )
    np.testing.assert_array_equal(p.inertia_matrix, np.diag([0.01, 0.01, 0.02]))
    assert p.m_rod == 0.0


def test_home_slider_height_puts_the_rod_at_its_length():
    p = MechanismParams()
    # U = (b cos s, b sin s, p_home), A = (a cos s, a sin s, l0 + d0) -> |A - U| = l1
    assert math.hypot(p.a - p.b, p.l0 + p.d0 - p.p_home) == pytest.approx(p.l1, abs=1e-15)


def test_spring_force_is_the_preload_at_the_locked_length():
    p = MechanismParams()
    law = SlideLaw.from_params(p)
    assert law.spring_force(p.d0) == p.F_pre
    assert law.spring_force(law.d_end_stop) == pytest.approx(p.F_max)


@pytest.mark.parametrize("key", ["a", "b", "l1", "l0", "d0", "m", "m_d", "K"])
def test_non_positive_values_are_rejected_by_name(key):
    with pytest.raises(ParameterError, match=f"{key} = -0.1 must be > 0"):
        MechanismParams(**{key: -0.1})


def test_nan_is_rejected():
    with pytest.raises(ParameterError, match="must be a finite number"):
        MechanismParams(l1=float("nan"))


def test_non_symmetric_inertia_is_rejected():
    with pytest.raises(ParameterError, match="not symmetric"):
        MechanismParams(inertia=((0.01, 0.001, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, 0.02)))


def test_indefinite_inertia_is_rejected():
    with pytest.raises(ParameterError, match="not positive definite"):
        MechanismParams(inertia=((0.01, 0.0, 0.0), (0.0, -0.01, 0.0), (0.0, 0.0, 0.02)))


def test_inertia_violating_the_triangle_inequality_is_rejected():
    with pytest.raises(ParameterError, match="triangle inequality"):
        MechanismParams(inertia=((0.01, 0.0, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, 0.05)))


def test_rods_too_short_to_reach_the_home_pose_are_rejected():
    with pytest.raises(ParameterError, match=r"short by 0\.01 m"):
        MechanismParams(a=0.2, b=0.25, l1=0.04)


def test_end_stop_must_lie_beyond_the_preload():
    with pytest.raises(ParameterError, match="F_max"):
        MechanismParams(F_pre=40.0, F_max=30.0)


def test_case_study_end_must_follow_the_switch():
    with pytest.raises(ParameterError, match="t_end"):
        CaseStudy(t_switch=2.0, t_end=1.0)


def test_toml_file_overrides_some_keys_and_keeps_the_rest(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(
        "[mechanism]\nm = 3.5\ninertia = [[0.02, 0, 0], [0, 0.02, 0], [0, 0, 0.03]]\n[case_study]\ndt = 0.01\n"
    )
    cfg = load_config(f)
    assert cfg.mechanism.m == 3.5 and cfg.mechanism.a == 0.2
    assert cfg.mechanism.inertia[2][2] == 0.03
    assert cfg.case_study.dt == 0.01


def test_unknown_key_names_the_key_and_the_valid_ones(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[mechanism]\nstiffness = 600\n")
    with pytest.raises(ParameterError, match=r"unknown key\(s\) \['stiffness'\]; valid keys are \[.*'K'"):
        load_config(f)


def test_unknown_section_is_rejected():
    with pytest.raises(ParameterError, match=r"unknown section\(s\) \['geometry'\]"):
        config_from_dict({"geometry": {}})


def test_wrong_type_names_the_key():
    with pytest.raises(ParameterError, match="K = '600' has type str"):
        config_from_dict({"mechanism": {"K": "600"}})


def test_invalid_toml_is_a_parameter_error(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[mechanism\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        load_config(f)


def test_missing_file_is_a_parameter_error(tmp_path):
    with pytest.raises(ParameterError, match="cannot read config file"):
        load_config(tmp_path / "nope.toml")


def test_switch_must_leave_room_for_configuration_1():
    with pytest.raises(ParameterError, match=r"t_switch = 0\.0 s must be at least one sample"):
        CaseStudy(t_switch=0.0)


def test_infinite_end_time_is_rejected():
    with pytest.raises(ParameterError, match=r"t_end = inf must be a finite number"):
        CaseStudy(t_end=float("inf"))


def test_the_attachment_twist_beta_is_a_parameter_and_reads_from_toml(tmp_path):
    cfg = tmp_path / "twist.toml"
    cfg.write_text("[mechanism]\nbeta = 1.0471975511965976\nl1 = 0.5\n")
    p = load_config(cfg).mechanism
    assert p.beta == pytest.approx(math.pi / 3)
    # the home-pose rod height follows from the horizontal distance |a e^(i beta) - b| (law of cosines)
    horizontal = math.sqrt(p.a**2 + p.b**2 - 2 * p.a * p.b * math.cos(p.beta))
    assert p.home_rod_height == pytest.approx(math.sqrt(p.l1**2 - horizontal**2), rel=1e-14)


@pytest.mark.parametrize(("key", "value"), [("m", 1e300), ("K", 1e300), ("a", 1e5), ("beta", 4.0)])
def test_values_that_would_overflow_the_forces_are_refused_naming_the_limit(key, value):
    with pytest.raises(ParameterError, match=rf"{key} = .* is out of range: \|{key}\| must be at most"):
        MechanismParams(**{key: value})


def test_a_boolean_inside_the_inertia_matrix_is_refused():
    with pytest.raises(ParameterError, match="holds a boolean"):
        MechanismParams(inertia=((True, 0, 0), (0, 0.01, 0), (0, 0, 0.02)))


def test_rods_exactly_as_long_as_the_home_distance_are_refused_with_a_clean_number():
    with pytest.raises(ParameterError, match=r"l1 = 0\.05 m cannot reach .* distance 0\.05 m") as exc:
        MechanismParams(l1=0.05)
    assert "0.0499999" not in str(exc.value)


def test_a_binary_config_file_is_a_parameter_error_naming_the_file(tmp_path):
    cfg = tmp_path / "binary.toml"
    cfg.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(ParameterError, match=r"binary\.toml.* is not UTF-8 text"):
        load_config(cfg)
