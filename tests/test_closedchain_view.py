"""``pus3sp view --urdf FILE --motion FILE``: any closed chain animated along its joint motion."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pus3sp.cli import main
from pus3sp.library import DeltaParams, FourBarParams, build_delta, delta_urdf, fourbar_urdf
from pus3sp.viewer.generic import build_chain_scene, chain_view_states
from pus3sp.viewer.html_export import recording_visualizer


def _motion(path, t, cols):
    lines = [",".join(["t_s", *cols])]
    lines += [",".join(repr(float(x)) for x in (t[k], *(c[k] for c in cols.values()))) for k in range(t.size)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_delta_scene_animates_every_moving_visual_and_marks_every_cut(tmp_path):
    """The scene keys every moving visual at every sample; the cut markers sit where Pinocchio puts the
    elbow points (the scene's poses come from the completed states, closed to 1e-12 m)."""
    p = DeltaParams()
    chain = build_delta(p)
    urdf = tmp_path / "delta.urdf"
    urdf.write_text(delta_urdf(p), encoding="utf-8")
    t = np.linspace(0.0, 1.0, 51)
    path = _motion(tmp_path / "m.csv", t, {"q_px": 0.05 * np.sin(2 * np.pi * t), "q_py": 0 * t, "q_pz": 0.03 * t})
    states = chain_view_states(chain, str(path), 0.05)
    assert np.allclose(states.t, np.linspace(0.0, 1.0, 21))
    vis, window = recording_visualizer()
    info = build_chain_scene(vis, chain, states)
    assert len(info.marker_nodes) == 6 and info.duration_s == 1.0
    assert len(info.moving_visuals) == len([g for g in chain.visual_model.geometryObjects if g.parentJoint != 0]) > 10
    assert any(c.type == "set_animation" for c in window.commands)
    data = chain.model.createData()
    pin.forwardKinematics(chain.model, data, states.q[-1])
    cm = chain.constraints[0]
    elbow = (data.oMi[cm.joint1_id] * cm.joint1_placement).translation
    np.testing.assert_allclose(states.cut_points[-1, 0, 0], elbow, atol=1e-12)


def test_view_command_writes_an_offline_page_for_a_urdf_and_motion(tmp_path):
    urdf = tmp_path / "fb.urdf"
    urdf.write_text(fourbar_urdf(FourBarParams()), encoding="utf-8")
    t = np.linspace(0.0, 1.0, 101)
    motion = _motion(tmp_path / "m.csv", t, {"q_crank": 2 * np.pi * t})
    page = tmp_path / "fb.html"
    assert main(["view", "--urdf", str(urdf), "--motion", str(motion), "--html", str(page), "--dt", "0.02"]) == 0
    text = page.read_text(encoding="utf-8")
    assert "__scene_ready" in text and page.stat().st_size > 1e5


def test_view_needs_both_urdf_and_motion(tmp_path, capsys):
    urdf = tmp_path / "fb.urdf"
    urdf.write_text(fourbar_urdf(FourBarParams()), encoding="utf-8")
    assert main(["view", "--urdf", str(urdf), "--html", str(tmp_path / "x.html")]) == 2
    assert "--urdf and --motion go together" in capsys.readouterr().err


def test_view_motion_column_naming_no_joint_is_exit_2(tmp_path, capsys):
    urdf = tmp_path / "fb.urdf"
    urdf.write_text(fourbar_urdf(FourBarParams()), encoding="utf-8")
    motion = _motion(tmp_path / "m.csv", np.linspace(0, 1, 11), {"q_elbow": np.zeros(11)})
    assert main(["view", "--urdf", str(urdf), "--motion", str(motion), "--html", str(tmp_path / "x.html")]) == 2
    assert "q_elbow names no one-dof joint" in capsys.readouterr().err
