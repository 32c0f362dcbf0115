"""The meshcat scene from Python (recorded commands and the Animation), the loopback server, the export."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import pytest
from meshcat.path import Path as MPath

from pus3sp import cli
from pus3sp.dynamics.kinematics import tree_configurations
from pus3sp.dynamics.reference import inverse_dynamics
from pus3sp.motion.laws import CaseStudyLaw, case_study_motion
from pus3sp.output.atomic import write_text_atomic
from pus3sp.params import RunConfig
from pus3sp.viewer.html_export import recording_visualizer, write_html
from pus3sp.viewer.scene import (
    FREE_COLOUR,
    HEAD_LENGTH_M,
    LOCKED_COLOUR,
    SceneOptions,
    build_scene,
    case_study_trajectory,
)
from pus3sp.viewer.server import MeshcatServer
from viewer_support import alarm_fixture

DT = 0.01  # the default: samples fall inside the parallel-singularity bands
TEST_TIMEOUT_S = 60


_timeout = alarm_fixture(TEST_TIMEOUT_S)


@pytest.fixture(scope="module")
def case():
    mech, traj = case_study_trajectory(RunConfig(), dt=DT)
    vis, window = recording_visualizer()
    info = build_scene(vis, mech, traj)
    return mech, traj, info, window


def track(info, node: str, prop: str) -> tuple[np.ndarray, np.ndarray]:
    """(key times in page seconds, values) of one animation track of ``node`` (path below /meshcat)."""
    clip = info.animation.clips[MPath(("meshcat", *node.split("/")))]
    tr = clip.tracks[prop]
    return np.array(tr.frames) / clip.fps, np.array(tr.values)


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
    for node in (*info.marker_nodes, *info.legend_nodes, "slide_lock"):
        assert f"/meshcat/{node}" in objects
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


def listening_sockets(pid: int) -> set[tuple[str, int]]:
    """(address, port) of the TCP sockets in LISTEN state owned by process ``pid`` (from /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    return {s for s, inode in all_listening() if inode in inodes}


def all_listening() -> list[tuple[tuple[str, int], str]]:
    out = []
    for table, v6 in (("/proc/net/tcp", False), ("/proc/net/tcp6", True)):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] != "0A":  # LISTEN
                continue
            addr_hex, port_hex = f[1].split(":")
            if v6:
                raw = bytes.fromhex(addr_hex)
                words = [raw[i : i + 4][::-1] for i in range(0, 16, 4)]
                addr = ":".join(b"".join(words)[i : i + 2].hex() for i in range(0, 16, 2))
            else:
                addr = ".".join(str(b) for b in bytes.fromhex(addr_hex)[::-1])
            out.append(((addr, int(port_hex, 16)), f[9]))
    return out


def ports_listening() -> set[int]:
    return {port for (_, port), _ in all_listening()}


def wait_until(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.02)


def gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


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
