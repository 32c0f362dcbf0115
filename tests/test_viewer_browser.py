"""End to end in a real headless Chromium (Debian's /usr/bin/chromium driven by Playwright), offline.

Every request that is not file:, data:, blob: or to 127.0.0.1 is aborted and fails the test. The live
viewer (loopback server) and the exported HTML must both render 3-D content, hold the mechanism and
its animation, place a body where Pinocchio does at a seeked time, and switch the slide's colour.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pus3sp.params import RunConfig
from pus3sp.viewer.html_export import recording_visualizer, write_html
from pus3sp.viewer.scene import FREE_COLOUR, LOCKED_COLOUR, VISUALS, build_scene, case_study_trajectory
from pus3sp.viewer.server import MeshcatServer
from viewer_support import alarm_fixture

CHROMIUM = Path("/usr/bin/chromium")
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (PyPI) is not installed")
Image = pytest.importorskip("PIL.Image")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason=f"{CHROMIUM} is not installed"),
]

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
TIMEOUT_MS = 20_000
TEST_TIMEOUT_S = 45
DT = 0.02  # a lighter scene than the default 0.01 s; the sample at SEEK_T exists at both
SEEK_T = (0.3, 2.6)  # one tilted pose per configuration (t_switch = 2 s), both sample times
BODIES = ("platform_0", "platform_2", "rod1_0", "slider2_0")  # platform centre Q, A1 ball, a rod, a slider
ALLOWED = ("file:", "data:", "blob:", "http://127.0.0.1:", "ws://127.0.0.1:")


_timeout = alarm_fixture(TEST_TIMEOUT_S)


@pytest.fixture(scope="module")
def case():
    return case_study_trajectory(RunConfig(), dt=DT)


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, timeout=TIMEOUT_MS)
        try:
            yield b
        finally:
            b.close()


class PageLog:
    """Page errors, console errors and blocked (non-local) requests of one page."""

    def __init__(self) -> None:
        self.errors: list[str] = []
        self.blocked: list[str] = []

    def console(self, msg) -> None:
        if msg.type == "error" or "Can not bind" in msg.text:
            self.errors.append(f"console {msg.type}: {msg.text}")


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 900, "height": 650})
    context.set_default_timeout(TIMEOUT_MS)
    log = PageLog()

    def route(r):
        url = r.request.url
        if url.startswith(ALLOWED):
            r.continue_()
        else:
            log.blocked.append(url)
            r.abort()

    context.route("**/*", route)
    pg = context.new_page()
    pg.on("pageerror", lambda e: log.errors.append(f"pageerror: {e}"))
    pg.on("console", log.console)
    try:
        yield pg, log
    finally:
        context.close()


JS_MESH_COUNT = "() => { let n = 0; viewer.scene.traverse(o => { if (o.isMesh) n++; }); return n; }"

JS_HAS_NODES = """(paths) => paths.filter(p => {
  let node = viewer.scene_tree;
  for (const name of ["meshcat", ...p.split("/")]) { node = node.children[name]; if (!node) return false; }
  return true; })"""

JS_STATE_AT = """([t, bodies, slide, arrows]) => {
  const node = (p) => p.split("/").reduce((n, k) => n.children[k], viewer.scene_tree.children["meshcat"]);
  viewer.animator.pause(); viewer.animator.seek(t); viewer.render();
  viewer.scene.updateMatrixWorld(true);
  const root = viewer.scene_tree.children["meshcat"].object;
  const pos = bodies.map(b => { const obj = node(b).object;
    const v = obj.getWorldPosition(new obj.position.constructor());
    root.worldToLocal(v);  // the /meshcat node's frame is {O}
    return [v.x, v.y, v.z]; });
  const c = node(slide + "/<object>").object.material.color;
  return {pos: pos, colour: [c.r, c.g, c.b],
          arrows: arrows.map(a => node(a).object.visible), time: viewer.animator.time}; }"""


def pinocchio_position(mech, q: np.ndarray, geometry: str) -> np.ndarray:
    model, gm = mech.chain.model, mech.chain.visual_model
    data, gdata = model.createData(), pin.GeometryData(gm)
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, gm, gdata)
    return gdata.oMg[gm.getGeometryId(geometry)].translation.copy()


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def check_page(pg, log: PageLog, mech, traj, info) -> None:
    """The assertions shared by the live viewer and the exported page."""
    n_meshes = pg.evaluate(JS_MESH_COUNT)
    assert n_meshes >= len(info.visual_nodes) + 2 * len(info.arrow_nodes) + len(info.marker_nodes)
    wanted = [*info.visual_nodes, *info.arrow_nodes.values(), *info.marker_nodes, *info.slide_nodes]
    assert pg.evaluate(JS_HAS_NODES, wanted) == wanted
    assert pg.evaluate("viewer.animator.duration") == pytest.approx(traj.duration_s, abs=1e-4)

    slide, arrows = info.slide_nodes[0], list(info.arrow_nodes.values())
    for t, colour in zip(SEEK_T, (LOCKED_COLOUR, FREE_COLOUR)):
        k = int(np.argmin(np.abs(traj.t - t)))
        assert traj.t[k] == pytest.approx(t) and traj.singular[k] == ""
        state = pg.evaluate(
            JS_STATE_AT, [float(traj.t[k] - traj.t[0]), [f"{VISUALS}/{b}" for b in BODIES], slide, arrows]
        )
        want = [pinocchio_position(mech, traj.q[k], b) for b in BODIES]
        np.testing.assert_allclose(state["pos"], want, atol=1e-5)
        np.testing.assert_allclose(state["colour"], colour, atol=2e-3)
        assert all(state["arrows"]), "force arrows hidden at a regular sample"

    shot = pixels(pg.screenshot())
    pg.evaluate("() => { viewer.scene_tree.children['meshcat'].object.visible = false; viewer.render(); }")
    empty = pixels(pg.screenshot())
    pg.evaluate("() => { viewer.scene_tree.children['meshcat'].object.visible = true; viewer.render(); }")
    changed = np.mean(np.abs(shot - empty).max(axis=2) > 30)
    assert shot.std() > 10 and changed > 0.03, f"blank 3-D view (std {shot.std():.1f}, changed {changed:.3f})"
    assert not log.errors, log.errors
    assert not log.blocked, f"non-local requests: {log.blocked}"


def test_live_viewer_renders_the_animated_mechanism(page, case):
    pg, log = page
    mech, traj = case
    with MeshcatServer() as server:
        info = build_scene(server.visualizer(), mech, traj)
        pg.goto(server.web_url)
        pg.wait_for_function("() => typeof viewer !== 'undefined' && viewer.animator.duration > 0")
        check_page(pg, log, mech, traj, info)
        pid = server.pid
    assert not Path(f"/proc/{pid}").exists() or Path(f"/proc/{pid}/stat").read_text().split(")")[1].split()[0] == "Z"


def test_exported_html_renders_offline(page, case, tmp_path):
    pg, log = page
    mech, traj = case
    vis, window = recording_visualizer()
    info = build_scene(vis, mech, traj)
    out = write_html(tmp_path / "scene.html", window)
    pg.goto(out.as_uri())
    pg.wait_for_function("() => window.__scene_ready === true || window.__scene_error !== undefined")
    assert pg.evaluate("window.__scene_error === undefined"), pg.evaluate("window.__scene_error")
    check_page(pg, log, mech, traj, info)
