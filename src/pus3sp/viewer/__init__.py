"""meshcat view of the 3PUS-S(P) (:mod:`.scene`) or of any closed chain (:mod:`.generic`) in motion, with
force arrows (:mod:`.page`, shared by both): a loopback-only server, the scene, an offline HTML export.

Typical use::

    from pus3sp.viewer import MeshcatServer, build_scene, case_study_trajectory
    mech, traj = case_study_trajectory(RunConfig())
    with MeshcatServer() as server:
        build_scene(server.visualizer(), mech, traj)
        print(server.web_url)

Names are imported lazily so that the server's child process stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "MeshcatServer": "server",
    "ServerError": "server",
    "SceneOptions": "page",
    "SceneInfo": "scene",
    "ViewTrajectory": "scene",
    "ForceSeries": "page",
    "ArrowScale": "page",
    "HiddenArrows": "page",
    "PALETTE": "scene",
    "Swatch": "scene",
    "build_scene": "scene",
    "trajectory_from_motion": "scene",
    "case_study_trajectory": "scene",
    "RecordingWindow": "html_export",
    "recording_visualizer": "html_export",
    "write_html": "html_export",
    "render_html": "html_export",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
