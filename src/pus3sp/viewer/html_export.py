"""Self-contained offline HTML of a meshcat scene, replayed in order with the animation last.

``meshcat.Visualizer.static_html`` replays its commands as unordered promises, before the objects for
the animation (so colour tracks on ``<object>`` nodes are lost), and never says when it is done.
Here a :class:`RecordingWindow` stands in for the server: build the scene into
``recording_visualizer()``, then :func:`write_html` embeds the viewer JS from the installed meshcat
wheel and every recorded command (msgpack, base64), replays them synchronously in recording order
with every ``set_animation`` moved to the end, and sets ``window.__scene_ready = true``
(``window.__scene_error`` holds the message if a command throws). The page carries the same HTML
overlay (legend, time, status: :mod:`pus3sp.viewer.overlay`) as the live viewer.
"""

from __future__ import annotations

import base64
import html
import json
from dataclasses import dataclass
from pathlib import Path

import meshcat
import umsgpack

from pus3sp.output.atomic import write_text_atomic
from pus3sp.viewer.overlay import OVERLAY_CSS, OVERLAY_JS

VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"


@dataclass(frozen=True)
class Command:
    """One lowered meshcat command: its type, path and msgpack bytes (what the server would get)."""

    type: str
    path: str
    packed: bytes


class RecordingWindow:
    """A stand-in for ``meshcat.visualizer.ViewerWindow`` that records commands instead of sending them."""

    def __init__(self) -> None:
        self.commands: list[Command] = []
        self.web_url = ""

    def send(self, command) -> None:
        data = command.lower()
        packed = umsgpack.packb(data, force_float_precision="single")  # float32: halves the page size
        self.commands.append(Command(str(data["type"]), str(data.get("path", "")), packed))

    def ordered(self) -> list[Command]:
        """Commands in recording order, animations moved last (they bind to existing objects)."""
        return [c for c in self.commands if c.type != "set_animation"] + [
            c for c in self.commands if c.type == "set_animation"
        ]


def recording_visualizer() -> tuple[meshcat.Visualizer, RecordingWindow]:
    """A ``meshcat.Visualizer`` at ``/meshcat`` whose commands are recorded; no server is started."""
    window = RecordingWindow()
    return meshcat.Visualizer(window=window), window


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
{overlay_css}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
<script id="scene-commands" type="application/json">{commands}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var commands = JSON.parse(document.getElementById("scene-commands").textContent);
  try {{
    for (var i = 0; i < commands.length; i++) {{
      var raw = atob(commands[i]);
      var bytes = new Uint8Array(raw.length);
      for (var j = 0; j < raw.length; j++) {{ bytes[j] = raw.charCodeAt(j); }}
      viewer.handle_command_bytearray(bytes);
    }}
    viewer.set_dirty();
    window.__scene_ready = true;
  }} catch (err) {{
    window.__scene_error = String(err);
    throw err;
  }}
}})();
</script>
<script>
{overlay_js}
</script>
</body>
</html>
"""


def render_html(commands: list[Command], title: str = "pus3sp") -> str:
    """The page text for ``commands`` (already ordered)."""
    js = VIEWER_JS.read_text(encoding="utf-8")
    if "</script" in js.lower():  # would end the inline script early
        js = js.replace("</script", "<\\/script").replace("</SCRIPT", "<\\/SCRIPT")
    payload = json.dumps([base64.b64encode(c.packed).decode("ascii") for c in commands])
    return _PAGE.format(
        title=html.escape(title), viewer_js=js, commands=payload, overlay_css=OVERLAY_CSS, overlay_js=OVERLAY_JS
    )


def write_html(path: str | Path, window: RecordingWindow, title: str = "pus3sp") -> Path:
    """Write the recorded scene as a self-contained HTML page, atomically; returns the path."""
    return write_text_atomic(path, render_html(window.ordered(), title))
