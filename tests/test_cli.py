"""The command line: the case study's files, and clear errors with nothing half-written on bad input."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from pus3sp import cli

REQUIRED = [
    "t_s",
    "config",
    "p1_m",
    "p2_m",
    "p3_m",
    "Fd1_N",
    "Fd2_N",
    "Fd3_N",
    "Fu_N_Q",
    "Fv_N_Q",
    "Fw_N_Q",
    "F_spring_N",
    "F_ext_N",
    "cond",
    "singular",
]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cs")
    assert cli.main(["case-study", "--dt", "0.01", "--out", str(out)]) == 0
    return out


def test_case_study_writes_table_dictionary_summary_and_six_figures(run_dir):
    names = sorted(p.name for p in run_dir.iterdir())
    assert names == sorted(
        [
            "case_study.csv",
            "case_study_columns.json",
            "summary.json",
            "fig3_driving_forces_config1.png",
            "fig4_driving_forces_config2.png",
            "fig5_platform_constraint_forces_config1.png",
            "fig6_platform_constraint_forces_config2.png",
            "fig7_external_and_spring_force_config2.png",
            "fig8_rod_forces_and_middle_leg_moment.png",
        ]
    )
    assert all((run_dir / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in names if n.endswith(".png"))


def test_csv_has_the_required_columns_and_a_dictionary_for_each(run_dir):
    with open(run_dir / "case_study.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0])
    assert [c for c in REQUIRED if c not in header] == []
    meta = json.loads((run_dir / "case_study_columns.json").read_text())
    assert set(meta) == set(header)
    assert meta["Fu_N_Q"]["frame"] == "Q" and meta["Fd1_N"]["unit"] == "N"
    assert len(rows) == 401
    assert {r["config"] for r in rows} == {"1", "2"}
    assert float(rows[200]["t_s"]) == 2.0 and rows[200]["config"] == "2"


def test_csv_numbers_are_finite_and_singular_samples_labelled(run_dir):
    with open(run_dir / "case_study.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["singular"] for r in rows} <= {"", "removable", "parallel"}
    assert [float(r["t_s"]) for r in rows if r["singular"] == "removable"] == [0.0, 1.0, 2.0, 3.0, 4.0]
    for r in rows:
        for k, v in r.items():
            if k not in ("singular", "regime", "law_consistent"):
                assert np.isfinite(float(v)), (k, r["t_s"])


def test_summary_lists_singularities_jumps_and_checked_claims(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    kinds = [(x["kind"], x["config"]) for x in s["singularities"]]
    assert kinds.count(("parallel", 1)) == 2 and kinds.count(("parallel", 2)) == 2
    assert kinds.count(("removable", 1)) == 2 and kinds.count(("removable", 2)) == 3
    assert s["jumps_at_switch"]["Fw_N_Q"]["right"] == pytest.approx(40.0)
    assert all(isinstance(c["holds"], bool) and c["numbers"] for c in s["paper_claims"])


def test_driving_force_jump_at_the_switch_is_the_slider_inertia(run_dir):
    """Rod forces do not jump (the w line passes through S); Fd_i jumps by m_d times the jump of p_i''."""
    s = json.loads((run_dir / "summary.json").read_text())
    for k in (1, 2, 3):
        assert s["jumps_at_switch"][f"f{k}_N"]["jump"] == pytest.approx(0.0, abs=1e-9)
    # at the symmetric pose p_i'' jumps by exactly d''(2+) = -2 pi^2 0.12
    assert s["jumps_at_switch"]["Fd1_N"]["jump"] == pytest.approx(0.5 * -2 * np.pi**2 * 0.12, abs=1e-9)


def test_unknown_config_key_exits_2_and_writes_nothing(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[mechanism]\nmass = 2\n")
    out = tmp_path / "out"
    assert cli.main(["case-study", "--config", str(cfg), "--out", str(out)]) == 2
    assert "unknown key(s) ['mass']" in capsys.readouterr().err
    assert not out.exists()


def test_non_physical_config_value_exits_2(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[mechanism]\nl1 = -0.28\n")
    assert cli.main(["case-study", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    assert "l1 = -0.28 must be > 0" in capsys.readouterr().err


def test_unreachable_trajectory_names_the_leg_and_time(tmp_path, capsys):
    cfg = tmp_path / "short.toml"
    cfg.write_text("[mechanism]\nl1 = 0.07\n")  # reaches the home pose, not the tilted ones
    out = tmp_path / "o"
    assert cli.main(["case-study", "--config", str(cfg), "--out", str(out), "--dt", "0.01"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach" in err and "at t = " in err and "by " in err
    assert not out.exists()  # the folder the failed run created is removed again


def test_unwritable_output_folder_exits_3(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert cli.main(["case-study", "--dt", "0.01", "--out", str(blocker / "sub")]) == 3
    assert "cannot be written" in capsys.readouterr().err


def test_a_failure_while_drawing_writes_no_file_at_all(tmp_path, monkeypatch, capsys):
    """Everything is rendered before anything is written: no new CSV next to an older run's figures."""
    from matplotlib.figure import Figure  # the figures module imports matplotlib on its first figure

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", boom)
    out = tmp_path / "o"
    assert cli.main(["case-study", "--dt", "0.05", "--out", str(out)]) == 3  # an OS error: exit 3, one line
    assert "disk full" in capsys.readouterr().err
    assert not out.exists()  # nothing written, no folder left


def test_urdf_command_writes_the_prototype(tmp_path):
    target = tmp_path / "m.urdf"
    assert cli.main(["urdf", "-o", str(target)]) == 0
    from pathlib import Path

    assert target.read_text() == (Path(__file__).resolve().parent.parent / "urdf" / "pus3sp.urdf").read_text()


def test_each_sample_reports_its_joint_law_regime_and_consistency(run_dir):
    """Configuration 2 obeys the spring law everywhere; the locked phase would need Fw > F_pre (and so
    unlock) only on the approach to the parallel singularities."""
    with open(run_dir / "case_study.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        assert r["regime"] == ("locked" if r["config"] == "1" else "spring")
        if r["config"] == "2" and r["singular"] != "parallel":
            assert r["law_consistent"] == "true", r["t_s"]
    s = json.loads((run_dir / "summary.json").read_text())
    intervals = s["joint_law"]["intervals_violating_the_law_s"]
    assert len(intervals) == 2 and 0.7 < intervals[0][0] < intervals[0][1] < 0.8


def test_fast_engine_with_massive_rods_is_an_input_error(tmp_path, capsys):
    cfg = tmp_path / "rods.toml"
    cfg.write_text("[mechanism]\nm_rod = 0.3\n")
    assert cli.main(["case-study", "--engine", "fast", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    assert "m_rod = 0.3" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_view_of_an_unreachable_motion_exits_2(tmp_path, capsys):
    cfg = tmp_path / "short.toml"
    cfg.write_text("[mechanism]\nl1 = 0.07\n")
    assert cli.main(["view", "--config", str(cfg), "--html", str(tmp_path / "v.html")]) == 2
    assert "cannot reach" in capsys.readouterr().err
    assert not (tmp_path / "v.html").exists()


def test_view_into_a_missing_folder_exits_3(tmp_path):
    assert cli.main(["view", "--html", str(tmp_path / "no" / "v.html")]) == 3


def test_simulate_into_an_unwritable_folder_exits_3(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert cli.main(["simulate", "--out", str(blocker / "sub")]) == 3
    assert "cannot be written" in capsys.readouterr().err


def test_simulate_window_backwards_names_the_problem(tmp_path, capsys):
    assert cli.main(["simulate", "--t0", "2.5", "--t1", "1.9", "--out", str(tmp_path / "s")]) == 2
    assert "t0 must be before t1" in capsys.readouterr().err
