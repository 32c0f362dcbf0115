"""The fixed HTML overlay of the viewer: legend, on-screen time, configuration and force status.

The overlay is plain HTML over the 3-D canvas, drawn by :data:`OVERLAY_JS`, and is the same in the
live viewer (the page :func:`live_page` that :class:`~pus3sp.viewer.server.MeshcatServer` serves)
and in the offline page (:mod:`pus3sp.viewer.html_export`). Its content travels with the scene: the
scene sets the property :data:`OVERLAY_KEY` of the (empty) meshcat node :data:`OVERLAY_NODE` to
the data (see :func:`pus3sp.viewer.page.overlay_payload` for the keys; meshcat lower-cases property
names, so the key is lower case), which the server
replays to every browser that connects and the export replays in order. The script polls for that
node on every animation frame, builds the overlay once the data is there and then shows, at each
frame, the trajectory time ``t0 + speed * viewer.animator.time`` (the animator's clock, which both
playback and the Animations scrubber set) with the configuration (a page without configurations has no
such line) and force status of the sample nearest to it. Every text is set with ``textContent`` (never parsed as HTML).

When built it sets ``window.__pus3sp_overlay_ready = true``.
"""

from __future__ import annotations

import html

OVERLAY_NODE = "/pus3sp_overlay"  # meshcat path (absolute) of the node carrying the overlay data
OVERLAY_KEY = "pus3sp"  # the node's property (on its three.js object) holding the data

OVERLAY_CSS = """
#pus3sp-overlay { position: fixed; top: 8px; left: 8px; z-index: 10; max-width: 420px;
  padding: 6px 9px; background: rgba(255, 255, 255, 0.88); color: #111; border-radius: 4px;
  font: 12px/1.35 "DejaVu Sans", Arial, sans-serif; box-shadow: 0 1px 4px rgba(0, 0, 0, 0.3); }
#pus3sp-overlay .pus3sp-title { font-weight: bold; cursor: pointer; user-select: none; }
#pus3sp-time { font: bold 18px/1.3 "DejaVu Sans Mono", monospace; }
#pus3sp-config { font-weight: bold; padding-left: 6px; border-left: 6px solid transparent; }
#pus3sp-status { color: #8a1c00; min-height: 1.35em; }
#pus3sp-legend { list-style: none; margin: 4px 0 0 0; padding: 0; }
#pus3sp-legend li { margin: 1px 0; }
#pus3sp-legend .pus3sp-swatch { display: inline-block; width: 11px; height: 11px; margin-right: 6px;
  vertical-align: -1px; border: 1px solid #333; }
#pus3sp-notes { margin-top: 4px; color: #333; }
#pus3sp-notes div { margin-top: 2px; }
#pus3sp-overlay.pus3sp-collapsed #pus3sp-legend, #pus3sp-overlay.pus3sp-collapsed #pus3sp-notes { display: none; }
"""

OVERLAY_JS = """
(function () {
  "use strict";
  var NODE = "__NODE__", KEY = "__KEY__";
  var built = null, els = {};
  function data() {
    if (typeof viewer === "undefined" || !viewer.scene_tree) { return null; }
    var n = viewer.scene_tree.children[NODE];
    return n && n.object && n.object[KEY] ? n.object[KEY] : null;
  }
  function el(tag, id, cls, text) {
    var e = document.createElement(tag);
    if (id) { e.id = id; }
    if (cls) { e.className = cls; }
    if (text !== undefined) { e.textContent = text; }
    return e;
  }
  function build(d) {
    var old = document.getElementById("pus3sp-overlay");
    if (old) { old.remove(); }
    var box = el("div", "pus3sp-overlay");
    var title = el("div", "pus3sp-title", "pus3sp-title", d.title);
    title.title = "click to show or hide the legend";
    title.addEventListener("click", function () { box.classList.toggle("pus3sp-collapsed"); });
    box.appendChild(title);
    els.time = box.appendChild(el("div", "pus3sp-time"));
    els.config = box.appendChild(el("div", "pus3sp-config"));
    els.status = box.appendChild(el("div", "pus3sp-status"));
    var list = box.appendChild(el("ul", "pus3sp-legend"));
    d.entries.forEach(function (e) {
      var li = el("li");
      var sw = el("span", null, "pus3sp-swatch");
      sw.style.background = e.colour;
      li.dataset.colour = e.colour;
      li.appendChild(sw);
      li.appendChild(el("span", null, "pus3sp-text", e.text));
      list.appendChild(li);
    });
    var notes = box.appendChild(el("div", "pus3sp-notes"));
    d.notes.forEach(function (t) { notes.appendChild(el("div", null, null, t)); });
    document.body.appendChild(box);
    built = d;
    window.__pus3sp_overlay_ready = true;
  }
  function nearest(ts, t) {
    var lo = 0, hi = ts.length - 1;
    while (hi - lo > 1) {
      var mid = (lo + hi) >> 1;
      if (ts[mid] <= t) { lo = mid; } else { hi = mid; }
    }
    return Math.abs(ts[hi] - t) < Math.abs(t - ts[lo]) ? hi : lo;
  }
  function update() {
    var d = data();
    if (d && d !== built) { build(d); }
    if (built && built.t.length) {
      var tau = viewer.animator ? Number(viewer.animator.time) || 0 : 0;
      var t = built.t0 + built.speed * tau;
      els.time.textContent = "t = " + t.toFixed(built.decimals) + " s";
      var k = nearest(built.t, t);
      if (built.config.length) {
        var c = String(built.config[k]);
        els.config.textContent = built.config_text[c] || ("configuration " + c);
        els.config.style.borderLeftColor = built.config_colour[c] || "transparent";
      } else {
        els.config.style.display = "none";
      }
      els.status.textContent = built.status_text[built.status[k]] || "";
    }
    window.requestAnimationFrame(update);
  }
  window.requestAnimationFrame(update);
})();
""".replace("__NODE__", OVERLAY_NODE.strip("/")).replace("__KEY__", OVERLAY_KEY)

_LIVE_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
{css}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script src="main.min.js"></script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
try {{ viewer.connect(); }} catch (e) {{ console.info("not connected to the meshcat websocket server: ", e); }}
</script>
<script>
{js}
</script>
</body>
</html>
"""


def live_page(title: str = "pus3sp viewer") -> str:
    """The live viewer's page: meshcat's viewer (``main.min.js`` beside it), its websocket, the overlay."""
    return _LIVE_PAGE.format(title=html.escape(title), css=OVERLAY_CSS, js=OVERLAY_JS)
