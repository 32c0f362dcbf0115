"""``pus3sp closed-chain``: a URDF and a joint-space motion in, inverse_dynamics.csv and summary.json out.

The done-when check of the library: a four-bar written by hand following docs/closedchain.md alone
(``tests/data/fourbar_handwritten.urdf``) goes through the command and its crank torque equals the
textbook formula (``fourbar_reference.py``) to 1e-8 N m.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import fourbar_reference as ref
from pus3sp.cli import main
from pus3sp.library import FourBarParams, Link, fourbar_urdf

HANDWRITTEN = Path(__file__).parent / "data" / "fourbar_handwritten.urdf"
# What the file's comment and numbers say (SI): lengths, masses, centres of mass, inertias about z.
A, B, C, D = 0.1, 0.35, 0.3, 0.35
TEXTBOOK = ref.FourBar(
    A, B, C, D, (0.4, 0.8, 0.6), (A / 2, B / 2, C / 2), (0.4 * A**2 / 12, 0.8 * B**2 / 12, 0.6 * C**2 / 12)
)
THETA2_0 = math.radians(60.0)


def _crank_law(t: np.ndarray):
    """q = pi t + 0.4 sin(2 pi t) [rad] (half a turn per second with a wobble)."""
    w = 2 * math.pi
    return math.pi * t + 0.4 * np.sin(w * t), math.pi + 0.4 * w * np.cos(w * t), -0.4 * w**2 * np.sin(w * t)


def _closed_chain(urdf, motion, out, *extra: str) -> int:
    return main(["closed-chain", "--urdf", str(urdf), "--motion", str(motion), "--out", str(out), *extra])


def _assembly_root() -> int:
    """The textbook root that is this assembly (C above BD: the rocker at 1.644072520071723 rad)."""
    for s in (1, -1):
        t4 = float(ref.positions(TEXTBOOK, np.array([THETA2_0]), s)[1][0])
        if abs(math.remainder(t4 - 1.644072520071723, 2 * math.pi)) < 1e-9:
            return s
    raise AssertionError("no textbook root is the file's assembly")


def _write_motion(path: Path, t: np.ndarray, cols: dict[str, np.ndarray]) -> Path:
    names = ["t_s", *cols]
    rows = [",".join(names)] + [
        ",".join(repr(float(x)) for x in (t[k], *(c[k] for c in cols.values()))) for k in range(t.size)
    ]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


def _read_csv(path: Path) -> tuple[list[str], dict[str, list[str]]]:
    with open(path, encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = list(reader)
    return header, {h: [r[i] for r in rows] for i, h in enumerate(header)}


def _floats(cells: list[str]) -> np.ndarray:
    return np.array([float(c) if c else np.nan for c in cells])


def test_handwritten_fourbar_crank_torque_equals_the_textbook_formula(tmp_path):
    """Motion with q, v and a given (no spline): the command's tau_crank_joint and the textbook energy
    method agree to 1e-8 N m at every sample (both exact; round-off ~1e-13). Gravity acts in the
    plane (-y), set by --gravity."""
    t = np.linspace(0.0, 1.0, 201)
    q, v, a = _crank_law(t)
    motion = _write_motion(tmp_path / "crank.csv", t, {"q_crank_joint": q, "v_crank_joint": v, "a_crank_joint": a})
    out = tmp_path / "out"
    code = _closed_chain(str(HANDWRITTEN), str(motion), str(out), "--gravity", "0", "-9.81", "0")
    assert code == 0
    _header, cols = _read_csv(out / "inverse_dynamics.csv")
    tau = _floats(cols["tau_crank_joint"])
    # the textbook root (sigma) that is this assembly: C above BD
    sigma = _assembly_root()
    expected = ref.crank_torque(TEXTBOOK, THETA2_0 + q, v, a, sigma, (0.0, -9.81))
    assert np.max(np.abs(expected)) > 0.1
    assert np.max(np.abs(tau - expected)) <= 1e-8
    np.testing.assert_array_equal(_floats(cols["q_crank_joint"]), q)


def test_output_columns_are_exactly_the_documented_ones(tmp_path):
    t = np.linspace(0.0, 0.5, 51)
    q, v, a = _crank_law(t)
    motion = _write_motion(tmp_path / "m.csv", t, {"q_crank_joint": q, "v_crank_joint": v, "a_crank_joint": a})
    out = tmp_path / "out"
    assert main(["closed-chain", "--urdf", str(HANDWRITTEN), "--motion", str(motion), "--out", str(out)]) == 0
    header, cols = _read_csv(out / "inverse_dynamics.csv")
    assert header == [
        "t_s",
        "tau_crank_joint",
        "q_crank_joint",
        "q_coupler_joint",
        "q_rocker_joint",
        "cond",
        "singular",
        "loop_residual_m",
        "C_fx_N",
        "C_fy_N",
        "C_fz_N",
    ] + [
        f"joint_{j}_{c}"
        for j in ("crank_joint", "coupler_joint", "rocker_joint")
        for c in ("fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm")
    ]
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [
            "inverse_dynamics.csv",
            "inverse_dynamics_columns.json",
            "summary.json",
            "actuator_forces.png",
            "cut_forces.png",
            "conditioning.png",
        ]
    )
    columns = json.loads((out / "inverse_dynamics_columns.json").read_text())
    assert list(columns) == header  # every column described, in the table's order
    assert all(entry["unit"] and entry["meaning"] for entry in columns.values())
    assert columns["tau_crank_joint"]["unit"] == "N m or N" and columns["C_fx_N"]["frame"] == "world"
    assert all((out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in ("actuator_forces.png", "conditioning.png"))
    summary = json.loads((out / "summary.json").read_text())
    # planar loop in x-y cut by a spherical joint: the force along z is not determined, its cells are empty
    assert summary["undetermined_cut_forces"] == ["C_fz_N"]
    assert all(c == "" for c in cols["C_fz_N"]) and all(c != "" for c in cols["C_fx_N"])
    # the cut's undetermined force along z reaches every joint's out-of-plane force and in-plane moments only
    out_of_plane = [
        f"joint_{j}_{c}" for j in ("crank_joint", "coupler_joint", "rocker_joint") for c in ("fz_N", "mx_Nm", "my_Nm")
    ]
    assert sorted(summary["undetermined_joint_wrench_components"]) == sorted(out_of_plane)
    assert all(c != "" for j in ("crank_joint", "rocker_joint") for c in cols[f"joint_{j}_fx_N"])
    assert summary["singularities"] == [] and summary["valid"] is True
    assert summary["derivatives"] == {"source": "file"}
    assert max(_floats(cols["loop_residual_m"])) <= 1e-12


def test_missing_derivatives_come_from_the_spline_with_their_error_estimate(tmp_path):
    """Only q in the file: the quintic spline supplies v and a; the torque then differs from the exact
    one by about the derivative errors times the inertia (~1e-5 N m here), which the summary's estimate
    bounds in size."""
    t = np.linspace(0.0, 1.0, 401)
    q, v, a = _crank_law(t)
    motion = _write_motion(tmp_path / "q_only.csv", t, {"q_crank_joint": q})
    out = tmp_path / "out"
    assert _closed_chain(str(HANDWRITTEN), str(motion), str(out), "--gravity", "0", "-9.81", "0") == 0
    _, cols = _read_csv(out / "inverse_dynamics.csv")
    summary = json.loads((out / "summary.json").read_text())
    est = summary["derivatives"]["estimated_error"]["crank_joint"]
    sigma = _assembly_root()
    expected = ref.crank_torque(TEXTBOOK, THETA2_0 + q, v, a, sigma, (0.0, -9.81))
    err = np.max(np.abs(_floats(cols["tau_crank_joint"]) - expected))
    assert 0 < est["acceleration"] < 1e-1 and 0 < est["velocity"] < 1e-2
    assert err < 1e-2


def test_singular_instants_are_listed_in_the_summary(tmp_path):
    """A generated non-Grashof four-bar driven by its rocker through the crank's dead point
    (--independent rocker): summary.json lists the located parallel instant with its band; the crank
    torque cells of the flagged samples nearest it are empty where no finite torque exists."""
    p = FourBarParams(
        ground=0.6, crank=Link(0.45, 0.5), coupler=Link(0.4, 0.6), rocker=Link(0.3, 0.4), crank_angle=math.radians(80.0)
    )
    urdf = tmp_path / "nongrashof.urdf"
    urdf.write_text(fourbar_urdf(p), encoding="utf-8")
    t = np.linspace(0.0, 0.8, 801)
    motion = _write_motion(
        tmp_path / "rocker.csv", t, {"q_rocker": 0.5 * t, "v_rocker": 0.5 + 0 * t, "a_rocker": 0 * t}
    )
    out = tmp_path / "out"
    assert (
        main(
            ["closed-chain", "--urdf", str(urdf), "--motion", str(motion), "--independent", "rocker", "--out", str(out)]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    (s,) = summary["singularities"]
    assert s["kind"] == "parallel" and 0.5 < s["t_s"] < 0.53 and s["band_s"][0] <= s["t_s"] <= s["band_s"][1]
    _, cols = _read_csv(out / "inverse_dynamics.csv")
    flagged = [k for k, c in enumerate(cols["singular"]) if c]
    assert flagged and all(cols["singular"][k] == "parallel" for k in flagged)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda s: s.replace('<loop_joint name="C"', '<loop_joint_off name="C"').replace(
                "</loop_joint>", "</loop_joint_off>"
            ),
            "no <loop_joint>",
        ),
        (lambda s: s.replace('<link2 link="rocker"', '<link2 link="rockr"'), "'rockr', which is not in the URDF"),
        (
            lambda s: s.replace('<joint name="crank_joint"/>', '<joint name="crank"/>'),
            "names joint 'crank', not in the URDF",
        ),
        (
            lambda s: s.replace('<loop_joint name="C" type="spherical">', '<loop_joint name="C" type="universal">'),
            "type='universal' is not supported",
        ),
        (
            lambda s: s.replace('<loop_joint name="C" type="spherical">', '<loop_joint name="C" type="revolute">'),
            "a revolute cut needs <axis xyz='...'/>",
        ),
    ],
)
def test_bad_urdfs_are_exit_2_naming_the_element(tmp_path, capsys, edit, message):
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(edit(HANDWRITTEN.read_text(encoding="utf-8")), encoding="utf-8")
    t = np.linspace(0.0, 0.1, 11)
    motion = _write_motion(tmp_path / "m.csv", t, {"q_crank_joint": 0 * t})
    out = tmp_path / "out"
    assert main(["closed-chain", "--urdf", str(urdf), "--motion", str(motion), "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_a_cut_point_off_the_file_pose_is_assembled_and_its_gap_reported(tmp_path):
    """The coupler's cut point 1 cm further out: the file's pose leaves the loop 1 cm open, the command
    assembles the (different) linkage at the first sample and says how far the file was from closing."""
    urdf = tmp_path / "moved.urdf"
    text = HANDWRITTEN.read_text(encoding="utf-8")
    urdf.write_text(text.replace('<link1 link="coupler" xyz="0.35 0 0"', '<link1 link="coupler" xyz="0.36 0 0"'))
    t = np.linspace(0.0, 0.1, 11)
    motion = _write_motion(tmp_path / "m.csv", t, {"q_crank_joint": 0 * t})
    out = tmp_path / "out"
    assert main(["closed-chain", "--model", str(urdf), "--motion", str(motion), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["assembly"]["file_pose_gap_m"] == pytest.approx(0.01, abs=1e-12)
    assert summary["valid"] is True


def test_closure_not_met_at_the_first_sample_is_exit_2_naming_the_sample(tmp_path, capsys):
    """A rocker angle the linkage cannot reach (the rocker along +x: C would be 0.65 m from A, the crank
    and coupler reach 0.45 m): the state completion cannot close the loop at the first sample; nothing
    is written."""
    t = np.linspace(0.0, 0.1, 11)
    motion = _write_motion(tmp_path / "m.csv", t, {"q_rocker_joint": -1.6 + 0 * t})
    out = tmp_path / "out"
    code = main(
        [
            "closed-chain",
            "--urdf",
            str(HANDWRITTEN),
            "--motion",
            str(motion),
            "--independent",
            "rocker_joint",
            "--out",
            str(out),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert "first sample" in err and "sample 0 (t = 0.0 s)" in err
    assert not out.exists()


def test_motion_file_missing_a_column_is_exit_2_naming_it(tmp_path, capsys):
    motion = tmp_path / "m.csv"
    motion.write_text("t_s,q_crank\n0,0\n0.1,0.1\n", encoding="utf-8")
    assert (
        main(["closed-chain", "--urdf", str(HANDWRITTEN), "--motion", str(motion), "--out", str(tmp_path / "o")]) == 2
    )
    err = capsys.readouterr().err
    assert "missing column(s) ['q_crank_joint']" in err and "unknown" not in err.split("missing")[0]


def test_unknown_independent_joint_is_exit_2(tmp_path, capsys):
    motion = _write_motion(tmp_path / "m.csv", np.linspace(0, 0.1, 11), {"q_crank_joint": np.zeros(11)})
    args = [
        "closed-chain",
        "--urdf",
        str(HANDWRITTEN),
        "--motion",
        str(motion),
        "--independent",
        "knee",
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(args) == 2
    assert "no joint named 'knee'" in capsys.readouterr().err
