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


def _fourbar_without_visuals(tmp_path, p):
    import re

    text = re.sub(r"<visual\b.*?</visual>", "", fourbar_urdf(p), flags=re.S)
    assert "<visual" not in text
    urdf = tmp_path / "bare.urdf"
    urdf.write_text(text, encoding="utf-8")
    return urdf


def test_view_command_draws_a_chain_without_visuals(tmp_path, capsys):
    """A URDF without any <visual> is drawn (as a skeleton), not a traceback (issue 23, item 9)."""
    urdf = _fourbar_without_visuals(tmp_path, FourBarParams())
    t = np.linspace(0.0, 1.0, 51)
    motion = _motion(tmp_path / "m.csv", t, {"q_crank": 2 * np.pi * t})
    page = tmp_path / "bare.html"
    assert main(["view", "--urdf", str(urdf), "--motion", str(motion), "--html", str(page), "--dt", "0.05"]) == 0
    assert "Traceback" not in capsys.readouterr().err
    assert "__scene_ready" in page.read_text(encoding="utf-8")


def test_skeleton_rods_span_the_links_of_a_chain_without_visuals(tmp_path):
    """Each rod's rigid transform takes the ends (0, -+L/2, 0) of a cylinder of height L onto the joints it
    joins, and the rods are as long as the links the parameters give: |AB| = crank, |BC| = coupler,
    |DC| = rocker."""
    from pus3sp.closedchain.formats import load_closed_chain
    from pus3sp.viewer.generic import segment_transform

    p = FourBarParams()
    chain = load_closed_chain(str(_fourbar_without_visuals(tmp_path, p)))
    t = np.linspace(0.0, 1.0, 21)
    states = chain_view_states(chain, str(_motion(tmp_path / "m.csv", t, {"q_crank": 2 * np.pi * t})), 0.05)
    vis, _ = recording_visualizer()
    info = build_chain_scene(vis, chain, states)
    assert info.visual_nodes == ()
    expected = {"rod_coupler": p.crank.length, "rod_C_1": p.coupler.length, "rod_C_2": p.rocker.length}
    segments = {n.rsplit("/", 1)[1]: ab for n, ab in _skeleton(chain, states).items()}
    assert {f"chain/skeleton/{n}" for n in expected} <= set(info.skeleton_nodes)
    assert {f"chain/skeleton/joint_{j}" for j in ("crank", "coupler", "rocker")} <= set(info.skeleton_nodes)
    for name, length in expected.items():
        a, b = segments[name]
        np.testing.assert_allclose(np.linalg.norm(b - a, axis=1), length, atol=1e-9)  # closure holds to 1e-9 m
        for k in range(len(states)):
            T = segment_transform(a[k], b[k])
            np.testing.assert_allclose(T @ [0, -length / 2, 0, 1], [*a[k], 1], atol=1e-9)
            np.testing.assert_allclose(T @ [0, length / 2, 0, 1], [*b[k], 1], atol=1e-9)
            np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
            assert np.linalg.det(T[:3, :3]) > 0


def _skeleton(chain, states):
    from pus3sp.viewer.generic import skeleton_segments

    model, data = chain.model, chain.model.createData()
    origins = np.empty((len(states), model.njoints, 3))
    mounts = np.empty_like(origins)
    for k in range(len(states)):
        pin.forwardKinematics(model, data, states.q[k])
        origins[k] = [data.oMi[j].translation for j in range(model.njoints)]
        mounts[k] = [(data.oMi[model.parents[j]] * model.jointPlacements[j]).translation for j in range(model.njoints)]
    return skeleton_segments(chain, origins, mounts, states.cut_points)
