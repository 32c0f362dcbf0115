"""``pus3sp view --urdf FILE --motion FILE``: any closed chain animated along its joint motion."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from pus3sp.cli import main
from pus3sp.library import DeltaParams, FourBarParams, build_delta, delta_urdf, fourbar_urdf
from pus3sp.viewer.generic import build_chain_scene, chain_view_states
from pus3sp.viewer.html_export import recording_visualizer
from pus3sp.viewer.page import HEAD_LENGTH_M
from viewer_support import track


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
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "Force arrows hidden: 0 of 42 (2 arrows x 21 samples)." in err  # the crank's torque, C's force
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


# --- force arrows -----------------------------------------------------------------------------------------
#
# Every expected arrow is computed here from ``pus3sp closed-chain``'s table (its tau_<joint> and
# <loop>_f*_N columns) and the URDF's joint axes through Pinocchio's forward kinematics, not from the viewer's
# code: the length is |force| x the round scale, the direction the force's world direction. The scene's forces
# come from its own run of the engine on the same motion, so the two agree to round-off (1e-9 relative: both
# solve the same equations at sample times equal to 1e-15 s; the quaternion track turns a unit vector to 1e-12).

SLIDER_CRANK = """<?xml version="1.0"?>
<robot name="slider_crank">
  <link name="ground"/>
  <link name="crank_link">
    <inertial><origin xyz="0.05 0 0"/><mass value="0.5"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="5e-4" iyz="0" izz="5e-4"/></inertial>
  </link>
  <link name="rod_link">
    <inertial><origin xyz="0.15 0 0"/><mass value="0.3"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="2.5e-3" iyz="0" izz="2.5e-3"/></inertial>
  </link>
  <link name="slider_link">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
  </link>
  <joint name="crank" type="revolute">
    <parent link="ground"/><child link="crank_link"/>
    <origin xyz="0 0 0" rpy="0 -1.0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e6" velocity="1e3"/>
  </joint>
  <joint name="rod" type="revolute">
    <parent link="crank_link"/><child link="rod_link"/>
    <origin xyz="0.1 0 0" rpy="0 1.295 0"/><axis xyz="0 1 0"/>
    <limit lower="-1e3" upper="1e3" effort="1e6" velocity="1e3"/>
  </joint>
  <joint name="slider" type="prismatic">
    <parent link="ground"/><child link="slider_link"/>
    <origin xyz="0.33 0 0" rpy="0 0.2 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1e6" velocity="1e3"/>
  </joint>
  <loop_joint name="C" type="spherical">
    <link1 link="rod_link" xyz="0.3 0 0" rpy="0 0 0"/>
    <link2 link="slider_link" xyz="0 0 0" rpy="0 0 0"/>
  </loop_joint>
  <transmission name="slider_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="slider"/>
  </transmission>
</robot>
"""
"""A slider-crank in the x-z plane driven by its slider, whose slide is tilted 0.2 rad below +x (a
hand-written file: no <visual>)."""


def _round_125(x: float) -> float:
    """The smallest {1, 2, 5} x 10^k >= x, by listing them (independent of the viewer's rounding)."""
    return min(m * 10.0**e for e in range(-12, 13) for m in (1.0, 2.0, 5.0) if m * 10.0**e >= x * (1 - 1e-12))


def _expected_metres_per_unit(magnitudes: np.ndarray, singular: list[str], arrow_length_m: float) -> float:
    """The 3PUS-S(P) page's rule: 10 cm of arrow is the smallest round force for which the 95th percentile of
    the regular samples' magnitudes is at most ``arrow_length_m`` long."""
    regular = np.array([s == "" for s in singular]) & np.isfinite(magnitudes)
    ref = float(np.percentile(magnitudes[regular], 95.0))
    return 0.1 / _round_125(ref * 0.1 / arrow_length_m)


def _drawn(info, key: str):
    """(origin, unit direction, length, visible) of arrow ``key`` at every sample, from the animation."""
    node = info.arrow_nodes[key]
    _, pos = track(info, node, "position")
    _, quat = track(info, node, "quaternion")
    _, visible = track(info, node, "visible")
    _, head = track(info, f"{node}/head", "position")
    _, head_scale = track(info, f"{node}/head", "scale")
    direction = np.array([pin.Quaternion(w, x, y, z).toRotationMatrix()[:, 2] for x, y, z, w in quat])
    return pos, direction, head[:, 2] + HEAD_LENGTH_M * head_scale[:, 0], visible.astype(bool)


def _closed_chain_table(tmp_path, urdf, motion):
    out = tmp_path / "run"
    assert main(["closed-chain", "--model", str(urdf), "--motion", str(motion), "--out", str(out)]) == 0
    with open(out / "inverse_dynamics.csv", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    cols = {h: [r[i] for r in rows[1:]] for i, h in enumerate(rows[0])}
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    return cols, summary


def _floats(cells: list[str]) -> np.ndarray:
    return np.array([float(c) if c else np.nan for c in cells])


def _configuration(chain, cols, k: int) -> np.ndarray:
    """The tree configuration of row k of the table (its q_<joint> columns; one-dof joints)."""
    model = chain.model
    q = pin.neutral(model)
    for j in range(1, model.njoints):
        q[model.idx_qs[j]] = float(cols[f"q_{model.names[j]}"][k])
    return q


def _urdf_axis(urdf_text: str, joint: str) -> np.ndarray:
    import xml.etree.ElementTree as ET

    el = next(e for e in ET.fromstring(urdf_text).iter("joint") if e.get("name") == joint)
    axis = np.array([float(x) for x in el.find("axis").get("xyz").split()])
    return axis / np.linalg.norm(axis)


def _scene_of(urdf, motion, dt):
    from pus3sp.closedchain.formats import load_closed_chain
    from pus3sp.viewer.generic import chain_view_forces, chain_view_motion

    chain = load_closed_chain(str(urdf), assemble=True)
    forces = chain_view_forces(chain, chain_view_motion(chain, str(motion), dt))
    vis, window = recording_visualizer()
    return chain, forces, build_chain_scene(vis, chain, forces.states, forces=forces), window


@pytest.fixture(scope="module")
def fourbar_run(tmp_path_factory):
    """The bare four-bar (no <visual>) driven by its crank one turn a second, 51 samples: closed-chain's table
    and the view's scene of the same motion (dt = the file's spacing)."""
    tmp = tmp_path_factory.mktemp("fourbar_arrows")
    urdf = _fourbar_without_visuals(tmp, FourBarParams())
    t = np.linspace(0.0, 1.0, 51)
    motion = _motion(tmp / "m.csv", t, {"q_crank": 2 * np.pi * t})
    cols, summary = _closed_chain_table(tmp, urdf, motion)
    chain, _, info, window = _scene_of(urdf, motion, 0.02)
    return urdf.read_text(encoding="utf-8"), chain, cols, summary, info, window


def test_torque_arrows_lie_along_the_joint_axis_by_the_right_hand_rule_at_torque_times_scale(fourbar_run):
    """The crank's torque arrow, at the crank's origin, points along sign(tau_crank) times the URDF axis
    turned into the world (a positive torque turns the child positively about +axis: the arrow along +axis),
    and is |tau_crank| x the round scale long (clipped at the clip length)."""
    from pus3sp.viewer.generic import ACT_TORQUE

    text, chain, cols, _, info, _ = fourbar_run
    tau = _floats(cols["tau_crank"])
    assert (tau > 0).any() and (tau < 0).any()  # both senses of the right-hand rule are drawn
    scale = info.scales[ACT_TORQUE]
    mpn = _expected_metres_per_unit(np.abs(tau), cols["singular"], info.options.arrow_length_m)
    assert scale.metres_per_newton == pytest.approx(mpn, rel=1e-12) and scale.unit == "N m"
    pos, direction, length, visible = _drawn(info, "tau_crank")
    model, data = chain.model, chain.model.createData()
    j = model.getJointId("crank")
    axis = _urdf_axis(text, "crank")
    for k in range(len(tau)):
        pin.forwardKinematics(model, data, _configuration(chain, cols, k))
        want = min(abs(tau[k]) * mpn, scale.clip_m)
        assert visible[k] == (want >= 1e-4)
        if not visible[k]:
            continue
        np.testing.assert_allclose(pos[k], data.oMi[j].translation, atol=1e-12)
        np.testing.assert_allclose(direction[k], np.sign(tau[k]) * data.oMi[j].rotation @ axis, atol=1e-9)
        assert length[k] == pytest.approx(want, rel=1e-9)


def test_cut_force_arrows_are_the_tables_cut_force_at_the_cut_point(fourbar_run):
    """The cut C's arrow, at the cut point on link2 (the rocker's end), is the table's force on link2's body
    from link1's (C_fx_N, C_fy_N, C_fz_N, world axes), |F| x its round scale long. C_fy_N (out of the plane)
    is one the summary names undetermined: the arrow is the minimum-norm force, 0 along it."""
    from pus3sp.viewer.generic import CUT_FORCE

    _, chain, cols, summary, info, _ = fourbar_run
    assert summary["undetermined_cut_forces"] == ["C_fy_N"]
    F = np.column_stack([_floats(cols[f"C_f{c}_N"]) for c in "xyz"])
    F[:, 1] = 0.0
    mag = np.linalg.norm(F, axis=1)
    mpn = _expected_metres_per_unit(mag, cols["singular"], info.options.arrow_length_m)
    scale = info.scales[CUT_FORCE]
    assert scale.metres_per_newton == pytest.approx(mpn, rel=1e-12) and scale.unit == "N"
    pos, direction, length, visible = _drawn(info, "C_f")
    model, data = chain.model, chain.model.createData()
    rocker = model.getFrameId("rocker_link")
    tip = pin.SE3(np.eye(3), np.array([FourBarParams().rocker.length, 0.0, 0.0]))
    assert visible.all()
    for k in range(len(mag)):
        pin.framesForwardKinematics(model, data, _configuration(chain, cols, k))
        np.testing.assert_allclose(pos[k], (data.oMf[rocker] * tip).translation, atol=1e-9)  # closure: 1e-9 m
        np.testing.assert_allclose(direction[k], F[k] / mag[k], atol=1e-9)
        assert length[k] == pytest.approx(min(mag[k] * mpn, scale.clip_m), rel=1e-9)
    assert any("C.fy" in n and "minimum-norm" in n for n in info.overlay["notes"])


def test_prismatic_force_arrows_lie_along_the_slide(tmp_path):
    """The slider-crank driven by its tilted slider: the slider's force arrow, at the slider's joint origin,
    points along sign(tau_slider) times the slide's world axis (cos 0.2, 0, -sin 0.2), |tau_slider| x the
    round scale long."""
    from pus3sp.viewer.generic import ACT_FORCE

    urdf = tmp_path / "slider_crank.urdf"
    urdf.write_text(SLIDER_CRANK, encoding="utf-8")
    t = np.linspace(0.0, 1.0, 51)
    motion = _motion(tmp_path / "m.csv", t, {"q_slider": 0.02 * np.sin(2 * np.pi * t)})
    cols, _ = _closed_chain_table(tmp_path, urdf, motion)
    chain, _, info, _ = _scene_of(urdf, motion, 0.02)
    tau = _floats(cols["tau_slider"])
    mpn = _expected_metres_per_unit(np.abs(tau), cols["singular"], info.options.arrow_length_m)
    scale = info.scales[ACT_FORCE]
    assert scale.metres_per_newton == pytest.approx(mpn, rel=1e-12)
    pos, direction, length, visible = _drawn(info, "tau_slider")
    model, data = chain.model, chain.model.createData()
    j = model.getJointId("slider")
    slide = np.array([np.cos(0.2), 0.0, -np.sin(0.2)])
    assert visible.all()
    for k in range(len(tau)):
        pin.forwardKinematics(model, data, _configuration(chain, cols, k))
        np.testing.assert_allclose(data.oMi[j].rotation @ _urdf_axis(SLIDER_CRANK, "slider"), slide, atol=1e-15)
        np.testing.assert_allclose(pos[k], data.oMi[j].translation, atol=1e-12)
        np.testing.assert_allclose(direction[k], np.sign(tau[k]) * slide, atol=1e-9)
        assert length[k] == pytest.approx(min(abs(tau[k]) * mpn, scale.clip_m), rel=1e-9)


NON_GRASHOF = dict(ground=0.6, crank=(0.45, 0.5), coupler=(0.4, 0.6), rocker=(0.3, 0.4), crank_angle_deg=80.0)


def _non_grashof(tmp_path, t_s: float, t: np.ndarray):
    """The non-Grashof four-bar of the library's tests driven by its rocker at 0.5 rad/s through the crank's
    dead point (coupler and rocker aligned: a parallel singularity of the crank, the actuator) at t_s: the
    rocker's angle there from the closed form cos(theta4) = (a^2 - d^2 - (b + c)^2) / (2 d (b + c))."""
    import math

    from pus3sp.library.planar import Link

    g = NON_GRASHOF
    p = FourBarParams(
        ground=g["ground"],
        crank=Link(*g["crank"]),
        coupler=Link(*g["coupler"]),
        rocker=Link(*g["rocker"]),
        crank_angle=math.radians(g["crank_angle_deg"]),
    )
    a, b, c, d = p.crank.length, p.coupler.length, p.rocker.length, p.ground
    q_s = math.acos((a**2 - d**2 - (b + c) ** 2) / (2 * d * (b + c))) - p.assembly()[2]
    urdf = tmp_path / "nongrashof.urdf"
    urdf.write_text(fourbar_urdf(p), encoding="utf-8")
    motion = _motion(tmp_path / "rocker.csv", t, {"q_rocker": q_s + 0.5 * (t - t_s)})
    return _scene_of(urdf, motion, float(t[1] - t[0]))


def test_a_sample_without_force_has_no_arrows_and_the_report_and_status_line_say_why(tmp_path):
    """A sample exactly at the parallel instant has no finite force (the engine gives none): both arrows
    are hidden there and drawn everywhere else; the report counts the two with their reason, the status
    line says it at that sample and nothing elsewhere."""
    t = np.round(np.arange(0.45, 0.55 + 1e-9, 1e-3), 12)
    _, forces, info, _ = _non_grashof(tmp_path, 0.5, t)
    none = forces.singular != ""
    assert list(forces.t[none]) == [0.5] and forces.singular[none][0] == "parallel"
    assert np.all(np.isnan(forces.u[none]))
    for key in ("tau_crank", "C_f"):
        _, _, _, visible = _drawn(info, key)
        np.testing.assert_array_equal(visible, ~none)
    n = len(t)
    assert info.hidden.no_force == {"parallel": 2}
    lines = info.arrow_report().splitlines()
    assert lines[0] == f"Force arrows hidden: 2 of {2 * n} (2 arrows x {n} samples):"
    why = "parallel singularity: no finite force exists"
    assert lines[1] == f"  2 where no force exists or is determined (parallel: {why})."
    assert info.overlay["notes"][: len(lines)] == lines
    texts = [info.overlay["status_text"][i] for i in info.overlay["status"]]
    assert {texts[k] for k in np.flatnonzero(none)} == {f"No force arrow here: {why}."}
    assert all(texts[k] == "" for k in np.flatnonzero(~none))


def test_flagged_samples_with_forces_are_drawn_clipped_and_the_status_line_says_so(tmp_path):
    """Samples 1 ms either side of the instant (not on it) are flagged parallel but carry their large
    forces: drawn, at most the clip length long, counted as drawn but flagged, and the status line says so."""
    t = np.round(np.arange(0.45, 0.6 + 1e-9, 1e-3), 12)
    _, forces, info, _ = _non_grashof(tmp_path, 0.5124, t)
    flagged = forces.singular == "parallel"
    assert flagged.sum() >= 1 and np.all(np.isfinite(forces.u[flagged]))
    _, _, length, visible = _drawn(info, "tau_crank")
    assert visible.all() and np.all(length <= info.options.arrow_clip_m * (1 + 1e-12))
    over = np.abs(forces.u[:, 0]) > info.scales["actuator_torque"].clip_newton
    assert over[flagged].any()  # the torque grows like 1 / |t - t_s|: the flagged samples' arrows are clipped
    np.testing.assert_allclose(length[over], info.options.arrow_clip_m, rtol=1e-12)
    assert info.hidden.total == 0 and info.hidden.flagged == {"parallel": int(flagged.sum())}
    texts = [info.overlay["status_text"][i] for i in info.overlay["status"]]
    for k in np.flatnonzero(flagged):
        assert texts[k] == "Forces flagged here: near a parallel singularity (they grow without bound; arrows clipped)."


def test_chain_page_hides_grid_and_axes_and_has_a_legend_without_configuration(fourbar_run):
    """meshcat's grid and axes are hidden (their red, green, blue would mean something else); the legend
    lists the arrows with their scales and the skeleton's colours; there is no configuration line."""
    _, _, _, _, info, window = fourbar_run
    for node in ("/Grid", "/Axes"):
        cmds = [c for c in window.commands if c.type == "set_property" and c.path == node]
        assert [umsgpack.unpackb(c.packed)["value"] for c in cmds] == [False]
    roles = [e["role"] for e in info.overlay["entries"]]
    assert roles == ["actuator_torque", "cut_force", "cut_joint", "link", "joint"]
    assert info.overlay["entries"][0]["text"].endswith(
        f"10 cm = {info.scales['actuator_torque'].newton_per_unit:g} N m"
    )
    assert info.overlay["config"] == [] and info.overlay["title"] == "pus3sp: closed chain"
    assert umsgpack.unpackb(umsgpack.packb(info.overlay)) == info.overlay


def test_view_of_a_chain_without_actuators_draws_it_and_says_there_is_no_force(tmp_path, capsys):
    urdf = _fourbar_without_visuals(tmp_path, FourBarParams())
    urdf.write_text(re.sub(r"<transmission\b.*?</transmission>", "", urdf.read_text(), flags=re.S))
    motion = _motion(tmp_path / "m.csv", np.linspace(0, 1, 11), {"q_crank": np.linspace(0, 1, 11)})
    page = tmp_path / "x.html"
    assert main(["view", "--urdf", str(urdf), "--motion", str(motion), "--html", str(page), "--dt", "0.1"]) == 0
    err = capsys.readouterr().err
    assert "declares no actuated joint" in err and "Force arrows: off" in err


def test_view_actuated_names_the_joints_whose_arrows_a_file_without_actuators_draws(tmp_path, capsys):
    """The same file with --actuated crank: the forces are computed (no note that there is none), and each of
    the 11 samples has two arrows: the crank's torque and the cut's force."""
    urdf = _fourbar_without_visuals(tmp_path, FourBarParams())
    urdf.write_text(re.sub(r"<transmission\b.*?</transmission>", "", urdf.read_text(), flags=re.S))
    motion = _motion(tmp_path / "m.csv", np.linspace(0, 1, 11), {"q_crank": np.linspace(0, 1, 11)})
    page = tmp_path / "x.html"
    argv = ["view", "--urdf", str(urdf), "--motion", str(motion), "--actuated", "crank", "--html", str(page)]
    assert main([*argv, "--dt", "0.1"]) == 0
    err = capsys.readouterr().err
    assert "declares no actuated joint" not in err and "Force arrows: off" not in err
    assert "(2 arrows x 11 samples)" in err


def test_view_actuated_without_a_model_is_exit_2(tmp_path, capsys):
    assert main(["view", "--actuated", "crank", "--html", str(tmp_path / "x.html")]) == 2
    assert "--actuated, --loops and --no-passive go with --model" in capsys.readouterr().err


def test_each_colour_of_a_chains_page_means_one_thing():
    """Arrows, cut markers, rods and joint spheres: distinct meanings, no two colours alike."""
    from pus3sp.viewer.generic import CHAIN_ARROWS, CHAIN_COLOURS

    colours = [np.array(k.colour) for k in CHAIN_ARROWS.values()] + [np.array(c) for c in CHAIN_COLOURS.values()]
    meanings = [k.meaning for k in CHAIN_ARROWS.values()]
    assert len(set(meanings)) == len(meanings)
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(colours) for b in colours[i + 1 :]]
    assert min(gaps) > 0.15


def test_view_with_actuators_that_do_not_match_the_mobility_is_exit_2_and_points_to_no_forces(tmp_path, capsys):
    """A four-bar (one degree of freedom) whose file declares two actuators, crank and rocker: the engine
    refuses the force problem, and the view says how to see the motion anyway."""
    urdf = tmp_path / "fb.urdf"
    text = fourbar_urdf(FourBarParams())
    extra = '<transmission name="rocker_transmission"><type>transmission_interface/SimpleTransmission</type>'
    urdf.write_text(text.replace("</robot>", f'{extra}<joint name="rocker"/></transmission></robot>'), encoding="utf-8")
    t = np.linspace(0.0, 1.0, 11)
    motion = _motion(tmp_path / "m.csv", t, {"q_crank": 0.1 * t})
    assert main(["view", "--urdf", str(urdf), "--motion", str(motion), "--html", str(tmp_path / "x.html")]) == 2
    assert "--no-forces draws the motion without forces" in capsys.readouterr().err
