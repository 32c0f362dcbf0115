"""The one reader of motion tables (CSV) and the spline that supplies missing derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp.closedchain.motion import read_motion_table, spline_derivatives
from pus3sp.errors import InputError, MotionError


def _write(tmp_path, text: str, name: str = "motion.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_reads_required_and_present_optional_columns(tmp_path):
    path = _write(tmp_path, "t_s,q_a,v_a\n0,1.5,2\n0.1,1.25,-3e-1\n")
    t, cols = read_motion_table(path, ["q_a"], ["v_a", "a_a"])
    assert t.tolist() == [0.0, 0.1]
    assert sorted(cols) == ["q_a", "v_a"]
    assert cols["q_a"].tolist() == [1.5, 1.25] and cols["v_a"].tolist() == [2.0, -0.3]


def test_blank_lines_are_skipped_and_line_numbers_stay_those_of_the_file(tmp_path):
    path = _write(tmp_path, "t_s,q_a\n\n0,1\n\n0.1,x\n")
    with pytest.raises(MotionError, match=r"line 5, column 'q_a': 'x' is not a number"):
        read_motion_table(path, ["q_a"])


def test_missing_file_is_an_input_error_naming_it(tmp_path):
    with pytest.raises(InputError, match=r"cannot read motion file .*nope.csv"):
        read_motion_table(tmp_path / "nope.csv", ["q_a"])


def test_non_utf8_file_is_an_input_error_naming_it(tmp_path):
    path = tmp_path / "latin.csv"
    path.write_bytes("t_s,q_\xe9\n0,1\n".encode("latin-1"))
    with pytest.raises(InputError, match=r"latin.csv.*not UTF-8"):
        read_motion_table(path, ["q_a"])


def test_a_header_of_numbers_is_reported_as_no_header(tmp_path):
    path = _write(tmp_path, "0,1\n0.1,2\n")
    with pytest.raises(MotionError, match=r"no header row.*valid ones: \['t_s', 'q_a'\]"):
        read_motion_table(path, ["q_a"])


def test_missing_columns_are_named_with_the_valid_ones(tmp_path):
    path = _write(tmp_path, "t_s,q_a\n0,1\n")
    with pytest.raises(
        MotionError, match=r"missing column\(s\) \['q_b'\]; valid columns: \['t_s', 'q_a', 'q_b', 'v_a'\]"
    ):
        read_motion_table(path, ["q_a", "q_b"], ["v_a"])


def test_a_misspelt_optional_column_is_not_silently_dropped(tmp_path):
    path = _write(tmp_path, "t_s,q_a,v_aa\n0,1,2\n")
    with pytest.raises(MotionError, match=r"unknown column\(s\) \['v_aa'\]"):
        read_motion_table(path, ["q_a"], ["v_a"])
    _, cols = read_motion_table(path, ["q_a"], ["v_a"], allow_extra=True)
    assert list(cols) == ["q_a"]


def test_repeated_column_is_refused(tmp_path):
    path = _write(tmp_path, "t_s,q_a,q_a\n0,1,2\n")
    with pytest.raises(MotionError, match="'q_a' appears twice"):
        read_motion_table(path, ["q_a"])


@pytest.mark.parametrize("cell", ["nan", "inf", "-inf", ""])
def test_non_finite_cells_name_line_column_and_value(tmp_path, cell):
    path = _write(tmp_path, f"t_s,q_a\n0,1\n0.1,{cell}\n")
    with pytest.raises(MotionError, match=rf"line 3, column 'q_a': '{cell}' is not a"):
        read_motion_table(path, ["q_a"])


def test_row_with_wrong_cell_count_names_the_line(tmp_path):
    path = _write(tmp_path, "t_s,q_a\n0,1\n0.1,2,3\n")
    with pytest.raises(MotionError, match="line 3: 3 cells, but the header"):
        read_motion_table(path, ["q_a"])


def test_times_must_increase_strictly_naming_the_line(tmp_path):
    path = _write(tmp_path, "t_s,q_a\n0,1\n0.1,2\n0.1,3\n")
    with pytest.raises(MotionError, match=r"line 4: t_s = 0.1 does not exceed the previous time 0.1 \(line 3\)"):
        read_motion_table(path, ["q_a"])


def test_header_without_rows_is_refused(tmp_path):
    with pytest.raises(MotionError, match="no data rows"):
        read_motion_table(_write(tmp_path, "t_s,q_a\n"), ["q_a"])


def test_spline_derivatives_of_a_smooth_motion_are_accurate_and_their_estimate_bounds_the_error():
    """y = sin(3 t) on 201 samples over 2 s (h = 0.01 s). The quintic's derivative errors scale like
    h^5 |y^(6)| ~ 1e-10 * 729 (velocity) and h^4 |y^(6)| ~ 1e-8 * 729 (acceleration) away from the
    ends and a few times more at the not-a-knot ends; the cubic's are h^3, h^2 times smaller powers,
    so the estimate (their difference) exceeds the quintic's actual error."""
    t = np.linspace(0.0, 2.0, 201)
    y = np.stack([np.sin(3 * t), t**2], axis=1)
    dy, ddy, err = spline_derivatives(t, y)
    true_dy = np.stack([3 * np.cos(3 * t), 2 * t], axis=1)
    true_ddy = np.stack([-9 * np.sin(3 * t), 2 + 0 * t], axis=1)
    actual_v = np.max(np.abs(dy - true_dy), axis=0)
    actual_a = np.max(np.abs(ddy - true_ddy), axis=0)
    assert actual_v[0] < 1e-6 and actual_a[0] < 1e-4
    assert actual_v[1] < 1e-10 and actual_a[1] < 1e-8  # a quadratic is reproduced exactly (to round-off)
    assert err.velocity[0] >= actual_v[0] and err.acceleration[0] >= actual_a[0]
    assert err.velocity[1] < 1e-9 and err.acceleration[1] < 1e-7  # both splines reproduce it: no error


def test_spline_needs_six_samples():
    with pytest.raises(MotionError, match="at least 6"):
        spline_derivatives(np.arange(5.0), np.arange(5.0))


def test_a_joint_motion_file_without_derivatives_gets_the_splines_and_their_error_estimates(tmp_path):
    """q = sin(2 t) sampled every 0.05 s: the spline's q' and q'' match 2 cos(2 t) and -4 sin(2 t) (its
    error ~ h^4 |q^(5)| ~ 2e-4 at the ends, far less inside), and the estimate is reported."""
    from pus3sp.closedchain import read_joint_motion

    t = np.round(np.arange(0.0, 1.0 + 1e-9, 0.05), 12)
    rows = "".join(f"{float(x)!r},{float(np.sin(2 * x))!r}\n" for x in t)
    motion = read_joint_motion(_write(tmp_path, "t_s,q_crank\n" + rows), ("crank",))
    assert motion.joints == ("crank",) and motion.t.tolist() == t.tolist()
    np.testing.assert_allclose(motion.v[:, 0], 2 * np.cos(2 * t), atol=1e-3)
    np.testing.assert_allclose(motion.a[5:-5, 0], -4 * np.sin(2 * t[5:-5]), atol=1e-3)
    assert motion.derivative_errors is not None and np.isfinite(motion.derivative_errors.velocity[0])


def test_a_joint_motion_file_with_its_derivatives_is_taken_as_given(tmp_path):
    from pus3sp.closedchain import read_joint_motion

    path = _write(tmp_path, "t_s,q_a,v_a,a_a\n0,0,1,0\n0.5,0.5,1,0\n1,1,1,0\n")
    motion = read_joint_motion(path, ("a",))
    assert motion.v[:, 0].tolist() == [1.0, 1.0, 1.0] and motion.a[:, 0].tolist() == [0.0, 0.0, 0.0]
    assert motion.derivative_errors is None
