"""The meshcat scene from Python (recorded commands and the Animation), the loopback server, the export."""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import pytest
import umsgpack

from pus3sp import cli
from pus3sp.dynamics.engines import inverse_dynamics as engine_inverse_dynamics
from pus3sp.dynamics.kinematics import tree_configurations
from pus3sp.dynamics.reference import inverse_dynamics
from pus3sp.errors import InputError
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import CaseStudyLaw, FunctionLaw, case_study_motion
from pus3sp.output.atomic import write_text_atomic
from pus3sp.params import MechanismParams, RunConfig
from pus3sp.tolerances import DEFAULT_TOLERANCES
from pus3sp.viewer.html_export import recording_visualizer, write_html
from pus3sp.viewer.overlay import OVERLAY_NODE
from pus3sp.viewer.page import HEAD_LENGTH_M, SceneOptions, round_up_125
from pus3sp.viewer.scene import (
    CUT,
    DRIVING,
    FIXED,
    FREE_COLOUR,
    LOCKED,
    LOCKED_COLOUR,
    MIDDLE,
    PALETTE,
    SLIDE_LOCK,
    build_scene,
    case_study_trajectory,
    geometry_roles,
)
from pus3sp.viewer.server import MeshcatServer
from viewer_support import alarm_fixture, gone, listening_sockets, ports_listening, track, wait_until, with_gaps

DT = 0.01  # the default: samples fall inside the parallel-singularity bands
TEST_TIMEOUT_S = 60


_timeout = alarm_fixture(TEST_TIMEOUT_S)


@pytest.fixture(scope="module")
def case():
    mech, traj = case_study_trajectory(RunConfig(), dt=DT)
    vis, window = recording_visualizer()
    info = build_scene(vis, mech, traj)
    return mech, traj, info, window


def test_scene_holds_mechanism_arrows_markers_legend(case):
    mech, _, info, window = case
    objects = {c.path for c in window.commands if c.type == "set_object"}
    names = [g.name for g in mech.chain.visual_model.geometryObjects]
    assert len(info.visual_nodes) == len(names) == 21
    for node in info.visual_nodes:
        assert f"/meshcat/{node}" in objects
    assert set(info.arrow_nodes) == {"Fd1", "Fd2", "Fd3", "F4"}
    for node in info.arrow_nodes.values():
        assert {f"/meshcat/{node}/shaft", f"/meshcat/{node}/head"} <= objects
    assert [n.split("/")[-1] for n in info.marker_nodes] == ["S_A1", "S_A2", "S_A3"]
    for node in (*info.marker_nodes, "slide_lock"):
        assert f"/meshcat/{node}" in objects
    assert not any("legend" in path for path in objects)  # no 3-D text: the legend is an HTML overlay
    overlay = [c for c in window.commands if c.type == "set_property" and c.path == OVERLAY_NODE]
    assert len(overlay) == 1
    assert {n.split("/")[-1] for n in info.slide_nodes} == {"mid_sleeve_1", "platform_1"}
    ordered = window.ordered()
    assert [c.type for c in ordered].count("set_animation") == 1 and ordered[-1].type == "set_animation"
    assert any(c.path == "/Cameras/default/rotated/<object>" and c.type == "set_property" for c in ordered)


def test_animation_duration_equals_trajectory(case):
    mech, traj, info, _ = case
    assert traj.duration_s == pytest.approx(RunConfig().case_study.t_end)
    ends = [max(np.array(t.frames) / c.fps) for c in info.animation.clips.values() for t in c.tracks.values()]
    assert max(ends) == pytest.approx(traj.duration_s, abs=1e-12)
    assert info.duration_s == pytest.approx(traj.duration_s)
    vis, _ = recording_visualizer()
    fast = build_scene(vis, mech, traj, SceneOptions(speed=2.0, forces=False))
    ends = [max(np.array(t.frames) / c.fps) for c in fast.animation.clips.values() for t in c.tracks.values()]
    assert max(ends) == pytest.approx(traj.duration_s / 2.0) == pytest.approx(fast.duration_s)
    assert not fast.arrow_nodes


def test_body_poses_match_pinocchio(case):
    mech, traj, info, _ = case
    model, gm = mech.chain.model, mech.chain.visual_model
    data, gdata = model.createData(), pin.GeometryData(gm)
    times, pos = track(info, "mechanism/visuals/platform_0", "position")
    _, quat = track(info, "mechanism/visuals/platform_0", "quaternion")  # (x, y, z, w)
    gid = gm.getGeometryId("platform_0")
    for k in range(0, len(traj.t), 23):
        pin.forwardKinematics(model, data, traj.q[k])
        pin.updateGeometryPlacements(model, data, gm, gdata)
        assert times[k] == pytest.approx(traj.t[k])
        np.testing.assert_allclose(pos[k], gdata.oMg[gid].translation, atol=1e-12)
        x, y, z, w = quat[k]
        np.testing.assert_allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), gdata.oMg[gid].rotation, atol=1e-9)


def test_arrows_match_computed_forces(case):
    mech, traj, info, _ = case
    cs = RunConfig().case_study
    motion = case_study_motion(cs, mech.params, traj.t)
    ft = inverse_dynamics(mech, CaseStudyLaw(cs, mech.params), traj.t)
    _, legs, pk = tree_configurations(mech, motion)
    expected = {
        f"Fd{i + 1}": (legs.U[:, i], ft.Fd[:, i, None] * np.array([0.0, 0.0, 1.0]), "driving") for i in range(3)
    }
    expected["F4"] = (pk.Q, np.einsum("nij,nj->ni", pk.R, ft.F4_Q), "middle")
    n_clipped = n_checked = 0
    for key, (origin, force, kind) in expected.items():
        node = info.arrow_nodes[key]
        _, pos = track(info, node, "position")
        _, quat = track(info, node, "quaternion")
        _, vis = track(info, node, "visible")
        _, head = track(info, f"{node}/head", "position")
        _, head_scale = track(info, f"{node}/head", "scale")
        scale = info.scales[kind]
        for k in range(len(traj.t)):
            mag = np.linalg.norm(force[k])
            if not np.isfinite(mag):
                assert not vis[k], f"{key} drawn at t = {traj.t[k]} where the force is not finite"
                continue
            want = min(mag * scale.metres_per_newton, scale.clip_m)
            assert vis[k]
            x, y, z, w = quat[k]
            direction = pin.Quaternion(w, x, y, z).toRotationMatrix()[:, 2]
            np.testing.assert_allclose(direction, force[k] / mag, atol=1e-9)
            np.testing.assert_allclose(pos[k], origin[k], atol=1e-12)
            length = head[k][2] + HEAD_LENGTH_M * head_scale[k][0]
            assert length == pytest.approx(want, rel=1e-9, abs=1e-9)
            n_clipped += mag * scale.metres_per_newton > scale.clip_m
            n_checked += 1
    assert n_checked > 3 * len(traj.t)
    assert n_clipped > 0  # the case study passes parallel singularities: some arrows are clipped


def test_slide_colour_and_lock_switch_at_configuration_change(case):
    _, traj, info, _ = case
    for node in info.slide_nodes:
        _, rgb = track(info, f"{node}/<object>", "material.color")
        before, after = traj.config == 1, traj.config == 2
        assert before.any() and after.any()
        np.testing.assert_allclose(rgb[before], np.tile(LOCKED_COLOUR, (before.sum(), 1)))
        np.testing.assert_allclose(rgb[after], np.tile(FREE_COLOUR, (after.sum(), 1)))
    _, lock = track(info, "slide_lock", "visible")
    np.testing.assert_array_equal(lock, traj.config == 1)


def test_cut_joint_markers_follow_the_closure(case):
    mech, traj, info, _ = case
    motion = case_study_motion(RunConfig().case_study, mech.params, traj.t)
    _, legs, _ = tree_configurations(mech, motion)
    for i, node in enumerate(info.marker_nodes):
        _, pos = track(info, node, "position")
        np.testing.assert_allclose(pos, legs.A[:, i], atol=1e-9)


# --- server -------------------------------------------------------------------------------------


def test_server_listens_on_loopback_only_and_is_cleaned_up():
    with MeshcatServer() as server:
        pid = server.pid
        socks = listening_sockets(pid)
        ports = {int(server.zmq_url.rsplit(":", 1)[1]), int(server.web_url.split(":")[2].split("/")[0])}
        assert {p for _, p in socks} == ports
        assert {a for a, _ in socks} == {"127.0.0.1"}, socks
        vis = server.visualizer()
        vis["probe"].set_object(mg.Box([0.1, 0.1, 0.1]))
    assert gone(pid)
    assert not ports & ports_listening()
    server.stop()  # idempotent


def test_server_dies_with_its_parent(tmp_path):
    code = textwrap.dedent("""
        import sys, time
        from pus3sp.viewer.server import MeshcatServer
        s = MeshcatServer(); s.start()
        print(s.pid, flush=True)
        time.sleep(60)
    """)
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        assert not gone(child)
        parent.kill()  # SIGKILL: no cleanup code runs in the parent
        parent.wait(timeout=10)
        wait_until(lambda: gone(child), 10, "the orphaned server to die")
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        parent.stdout.close()


# --- HTML export and the command -----------------------------------------------------------------


def test_html_export_is_self_contained_and_atomic(case, tmp_path):
    *_, window = case
    out = write_html(tmp_path / "scene.html", window)
    text = out.read_text()
    assert "window.__scene_ready = true" in text and "MeshCat.Viewer" in text
    assert "http://" not in text.split('<script id="scene-commands"')[1]
    assert os.listdir(tmp_path) == ["scene.html"]
    with pytest.raises(OSError):
        write_text_atomic(tmp_path / "missing" / "x.html", "x")
    out.write_text("old")
    with pytest.raises(TypeError):  # fails while writing: the old file stays, no temporary is left
        write_text_atomic(out, 123)  # type: ignore[arg-type]
    assert out.read_text() == "old" and os.listdir(tmp_path) == ["scene.html"]


def _parse(argv):
    return cli.build_parser().parse_args(argv)


def test_view_command_html_and_errors(tmp_path, capsys):
    out = tmp_path / "v.html"
    assert cli.main(["view", "--html", str(out), "--no-forces", "--dt", "0.05", "--speed", "2"]) == 0
    assert out.stat().st_size > 500_000
    bad = tmp_path / "bad.toml"
    bad.write_text("[mechanism]\nl1 = -1\n")
    assert cli.main(["view", "--config", str(bad), "--html", str(tmp_path / "b.html")]) != 0
    assert "l1" in capsys.readouterr().err
    assert cli.main(["view", "--html", str(tmp_path / "nodir" / "c.html")]) != 0
    assert "does not exist" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["bad.toml", "v.html"]
    with pytest.raises(SystemExit):
        _parse(["view", "--speed", "-1"])


def test_view_command_serves_on_loopback_until_interrupted():
    code = textwrap.dedent("""
        import sys
        from pus3sp import cli
        sys.exit(cli.main(["view", "--no-forces", "--dt", "0.1"]))
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line, line + proc.stderr.read()
        port = int(line.rsplit(":", 1)[1].split("/")[0])
        servers = [
            int(p)
            for p in os.listdir("/proc")
            if p.isdigit() and Path(f"/proc/{p}/stat").exists() and _ppid(int(p)) == proc.pid
        ]
        assert len(servers) == 1
        socks = listening_sockets(servers[0])
        assert port in {p for _, p in socks} and {a for a, _ in socks} == {"127.0.0.1"}
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
        assert gone(servers[0]) and port not in ports_listening()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()


def _ppid(pid: int) -> int:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (FileNotFoundError, IndexError, ValueError):
        return -1


# --- palette, arrow scales, hidden arrows, the overlay's data --------------------------------------


def unpacked(window, type_: str, path: str) -> list[dict]:
    return [umsgpack.unpackb(c.packed) for c in window.commands if c.type == type_ and c.path == path]


def material_rgb(window, path: str) -> tuple[float, float, float]:
    """The colour (RGB in [0, 1]) of the one material of the object set at ``path`` (below /meshcat)."""
    (cmd,) = unpacked(window, "set_object", f"/meshcat/{path}")
    (mat,) = cmd["object"]["materials"]
    c = int(mat["color"])
    return ((c >> 16) / 255, ((c >> 8) & 255) / 255, (c & 255) / 255)


HEX_STEP = 1e-12  # the palette is 8-bit exact: hex materials carry it without rounding


def test_each_palette_colour_means_one_thing():
    colours = [np.array(s.colour) for s in PALETTE.values()]
    meanings = [s.meaning for s in PALETTE.values()]
    assert len(set(meanings)) == len(meanings)
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(colours) for b in colours[i + 1 :]]
    assert min(gaps) > 0.15  # no two roles share (or nearly share) a colour


def test_every_body_has_its_role_colour_and_the_post_below_s_is_fixed_base(case):
    mech, _, info, window = case
    roles = geometry_roles(mech)
    assert roles["base_4"] == FIXED  # the post below S: part of the base, not of the slide
    assert {roles[n.split("/")[-1]] for n in info.slide_nodes} == {"slide"}
    for node in info.visual_nodes:
        name = node.split("/")[-1]
        want = LOCKED_COLOUR if roles[name] == "slide" else PALETTE[roles[name]].colour
        np.testing.assert_allclose(material_rgb(window, node), want, atol=HEX_STEP)
        np.testing.assert_allclose(info.colours[node], want)
    colour_tracks = {path.lower() for path, clip in info.animation.clips.items() if "material.color" in clip.tracks}
    assert colour_tracks == {f"/meshcat/{n}/<object>" for n in info.slide_nodes}  # only the slide switches


def test_arrows_markers_and_collar_have_their_palette_colours(case):
    _, _, info, window = case
    for key, node in info.arrow_nodes.items():
        kind = DRIVING if key.startswith("Fd") else MIDDLE
        for part in ("shaft", "head"):
            np.testing.assert_allclose(material_rgb(window, f"{node}/{part}"), PALETTE[kind].colour, atol=HEX_STEP)
    for node in info.marker_nodes:
        np.testing.assert_allclose(material_rgb(window, node), PALETTE[CUT].colour, atol=HEX_STEP)
    np.testing.assert_allclose(material_rgb(window, SLIDE_LOCK), PALETTE[LOCKED].colour, atol=HEX_STEP)


def test_the_legend_lists_every_colour_once_with_its_meaning(case):
    _, _, info, _ = case
    entries = info.overlay["entries"]
    assert [e["role"] for e in entries] == list(PALETTE)
    for e in entries:
        rgb = PALETTE[e["role"]].colour
        assert e["colour"] == "#{:02x}{:02x}{:02x}".format(*(round(255 * c) for c in rgb))
        assert e["text"].startswith(PALETTE[e["role"]].meaning)
    assert len({e["colour"] for e in entries}) == len(entries)


@pytest.mark.parametrize(
    ("x", "want"),
    [(9.9, 10.0), (11.6, 20.0), (91.5, 100.0), (1.0, 1.0), (2.0, 2.0), (2.01, 5.0), (5.0, 5.0), (5.01, 10.0),
     (0.031, 0.05), (0.0099, 0.01), (4.4e5, 5e5), (1e-3, 1e-3)],
)  # fmt: skip
def test_round_up_125(x, want):
    assert round_up_125(x) == want


@pytest.mark.parametrize("x", [0.0, -1.0, float("nan"), float("inf")])
def test_round_up_125_refuses_non_positive(x):
    with pytest.raises(InputError):
        round_up_125(x)


def test_arrow_scales_are_round_and_fit_the_reference_force(case):
    _, traj, info, _ = case
    opts = SceneOptions()
    regular = traj.singular == ""
    for kind, scale in info.scales.items():
        n = scale.newton_per_unit
        mantissa = n / 10 ** np.floor(np.log10(n))
        assert any(np.isclose(mantissa, m, rtol=1e-12) for m in (1.0, 2.0, 5.0)), n
        assert scale.metres_per_newton == pytest.approx(0.1 / n, rel=1e-15)
        mags = np.concatenate([np.linalg.norm(s.vector[regular], axis=1) for s in traj.forces if s.kind == kind])
        ref_len = np.percentile(mags, opts.reference_percentile) * scale.metres_per_newton
        # the next 1-2-5 step is at most 2.5 times the last: the reference arrow is 0.4-1 x arrow_length_m
        assert 0.4 * opts.arrow_length_m <= ref_len <= opts.arrow_length_m
        assert scale.clip_newton == pytest.approx(opts.arrow_clip_m / scale.metres_per_newton)
        entry = next(e for e in info.overlay["entries"] if e["role"] == kind)
        assert f"10 cm = {n:g} N" in entry["text"]


def test_grid_and_axes_are_hidden_and_the_grid_lies_flat_at_the_floor(case):
    _, _, info, window = case
    for node in ("/Grid", "/Axes"):
        (cmd,) = unpacked(window, "set_property", node)
        assert cmd["property"] == "visible" and cmd["value"] is False
    (grid,) = unpacked(window, "set_transform", "/Grid")
    T = np.array(grid["matrix"]).reshape(4, 4).T
    np.testing.assert_allclose(T[:3, 1], [0.0, 0.0, 1.0], atol=1e-7)  # three.js' grid normal (y) along z_O
    np.testing.assert_allclose(T[:3, 3], info.offset + np.array([0.0, 0.0, -0.02]), atol=1e-6)


def visible_tracks(info) -> dict[str, np.ndarray]:
    return {key: track(info, node, "visible")[1].astype(bool) for key, node in info.arrow_nodes.items()}


def test_hidden_arrows_are_counted_with_their_reasons_as_the_page_hides_them(case):
    mech, traj, _, _ = case
    gappy = with_gaps(traj, slice(10, 13), slice(50, 55))
    vis, _ = recording_visualizer()
    info = build_scene(vis, mech, gappy)
    hidden_in_page = sum(int(np.sum(~v)) for v in visible_tracks(info).values())
    flagged_before = int(np.sum(np.isin(traj.singular, ["parallel"])))
    assert info.hidden.total == hidden_in_page == 4 * 3 + 5
    assert info.hidden.no_force == {"parallel": 12}
    assert info.hidden.too_short == {"middle": 5}
    assert info.hidden.flagged == {"parallel": flagged_before}  # band samples with forces: drawn, flagged
    report = info.arrow_report()
    assert f"Force arrows hidden: 17 of {4 * len(traj.t)} (4 arrows x {len(traj.t)} samples):" in report
    assert "12 where no force exists" in report and "parallel singularity" in report
    assert f"5 shorter than 0.1 mm (F4 below {info.scales['middle'].min_newton:.3g} N)" in report
    assert f"Drawn but flagged: {flagged_before} of {len(traj.t)} samples" in report
    assert info.overlay["notes"][: len(info.hidden.lines())] == info.hidden.lines()
    status = np.array(info.overlay["status"])
    texts = info.overlay["status_text"]
    assert {texts[i] for i in status[10:13]} == {"No force arrow here: parallel singularity: no finite force exists."}
    assert all(texts[i] == "" for i in status[20:40])


def test_nothing_hidden_is_said_too(case):
    _, traj, info, _ = case
    assert sum(int(np.sum(~v)) for v in visible_tracks(info).values()) == 0 == info.hidden.total
    assert info.arrow_report().startswith(f"Force arrows hidden: 0 of {4 * len(traj.t)}")
    vis, _ = recording_visualizer()
    off = build_scene(vis, case[0], traj, SceneOptions(forces=False))
    assert off.arrow_report() == "Force arrows: off (no forces computed or drawn)."


def test_scale_comes_from_flagged_samples_when_none_is_regular(case):
    mech, traj, _, _ = case
    all_flagged = dataclasses.replace(traj, singular=np.full(len(traj.t), "parallel", dtype="<U13"))
    vis, _ = recording_visualizer()
    info = build_scene(vis, mech, all_flagged)
    assert all(s.from_flagged and s.metres_per_newton > 0 for s in info.scales.values())
    assert info.hidden.total == 0 and info.hidden.flagged == {"parallel": len(traj.t)}
    assert all("from flagged samples" in e["text"] for e in info.overlay["entries"][:2])


def test_overlay_data_follows_the_trajectory(case):
    _, traj, info, _ = case
    d = info.overlay
    np.testing.assert_array_equal(d["t"], traj.t)
    np.testing.assert_array_equal(d["config"], traj.config)
    assert d["t0"] == traj.t[0] and d["speed"] == 1.0 and d["decimals"] == 3  # dt = 0.01 s
    flagged = np.flatnonzero(np.isin(traj.singular, ["parallel"]))
    assert flagged.size == 4
    for k in flagged:
        assert "near a parallel singularity" in d["status_text"][d["status"][k]]
    assert umsgpack.unpackb(umsgpack.packb(d)) == d  # it travels as a meshcat property


def test_view_says_how_many_arrows_are_hidden(tmp_path, capsys):
    assert cli.main(["view", "--html", str(tmp_path / "v.html"), "--dt", "0.05"]) == 0
    err = capsys.readouterr().err
    assert "Force arrows hidden: 0 of 324 (4 arrows x 81 samples)." in err
    assert cli.main(["view", "--html", str(tmp_path / "w.html"), "--dt", "0.05", "--no-forces"]) == 0
    assert "Force arrows: off" in capsys.readouterr().err


# --- the example script -----------------------------------------------------------------------------

EXAMPLE = Path(__file__).resolve().parents[1] / "scripts" / "animate_trajectory.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("animate_trajectory_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def example_forces(example, source: str, torsion: float):
    params = MechanismParams()
    mech = build_mechanism(params)
    saved, example.TORSION_RAD = example.TORSION_RAD, torsion
    try:
        if source == "function":
            law = FunctionLaw(lambda t: example.my_motion(t, params), span=(0.0, 4.0), dt=0.02, switches=(2.0,))
            return law.sample(), engine_inverse_dynamics(mech, law)  # the law: limits at singular instants
        motion = example.motion_from_samples(*example.my_samples(params))
        return motion, engine_inverse_dynamics(mech, motion)
    finally:
        example.TORSION_RAD = saved


@pytest.mark.parametrize("source", ["function", "samples"])
def test_example_motions_are_well_conditioned(example, source):
    """Measured median cond: 23.2 (function) and 23.9 (samples) with the 0.3 rad torsion; 7450 and 2910
    without. Requiring a fifth of the well-conditioned limit (60) leaves margin for edits of the example
    while failing on the near-singular zero-torsion motion by two orders of magnitude."""
    motion, ft = example_forces(example, source, example.TORSION_RAD)
    np.testing.assert_allclose(motion.phi[:, 0] + motion.phi[:, 2], example.TORSION_RAD, atol=1e-12)
    assert example.TORSION_RAD == 0.3
    assert np.median(ft.cond) < 0.2 * DEFAULT_TOLERANCES.well_conditioned_cond
    assert not np.any(ft.singular == "parallel") and ft.determined.all()
    _, zero = example_forces(example, source, 0.0)  # the old example: near-singular throughout
    assert np.median(zero.cond) > 2000


def test_example_says_how_many_arrows_are_hidden(example, tmp_path, capsys):
    out = tmp_path / "x.html"
    assert example.main(["--html", str(out), "--dt", "0.02"]) == 0
    err = capsys.readouterr().err
    assert "Force arrows hidden: 0 of 804 (4 arrows x 201 samples)." in err
    assert "median 23.2" in err and "flagged samples: 0 of 201" in err
    assert out.stat().st_size > 500_000
    example.TORSION_RAD = 0.0
    try:  # the zero-torsion motion is now reported, not silently hidden
        assert example.main(["--html", str(tmp_path / "y.html"), "--dt", "0.02"]) == 0
    finally:
        example.TORSION_RAD = 0.3
    err = capsys.readouterr().err
    assert "Force arrows hidden: 0 of 804" in err and "flagged samples: 201 of 201" in err
    assert "Drawn but flagged: 199 of 201 samples near a parallel singularity" in err
