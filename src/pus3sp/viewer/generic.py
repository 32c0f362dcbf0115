"""The meshcat scene of any closed chain moving along a joint trajectory (``pus3sp view --urdf --motion``).

The chain's URDF visuals (Pinocchio's ``MeshcatVisualizer``), a marker at every cut, one
``meshcat.animation.Animation`` key per sample (page time = (t - t[0]) / speed) and a camera that
frames the swept volume. Served by :class:`~pus3sp.viewer.server.MeshcatServer` or recorded for
:func:`~pus3sp.viewer.html_export.write_html`, like the case study's scene.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.states import ChainStates
from pus3sp.errors import InputError

ROOT = "chain"
VISUALS = f"{ROOT}/visuals"
MARKERS = "cuts"
MARKER_RGB = 0xF233BF
CAMERA_FOV_DEG = 75.0


@dataclass(frozen=True)
class ChainSceneInfo:
    """What :func:`build_chain_scene` drew (meshcat paths below ``/meshcat``)."""

    visual_nodes: tuple[str, ...]
    moving_visuals: tuple[str, ...]
    marker_nodes: tuple[str, ...]
    camera_position: np.ndarray
    duration_s: float
    animation: Animation = field(repr=False)


def build_chain_scene(
    vis: meshcat.Visualizer, chain: ClosedChain, states: ChainStates, speed: float = 1.0
) -> ChainSceneInfo:
    """Draw the chain at the states' configurations (N samples) into a fresh scene and set the animation.

    Raises:
        InputError: ``speed`` is not a positive number, or there are no samples.
    """
    if not (np.isfinite(speed) and speed > 0):
        raise InputError(f"speed = {speed!r} must be a positive number")
    if len(states) == 0:
        raise InputError("no samples to animate")
    model, gm = chain.model, chain.visual_model
    viz = MeshcatVisualizer(model, visual_model=gm)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=ROOT)
    data, gdata = viz.data, viz.visual_data
    names = [g.name for g in gm.geometryObjects]
    moving = [g.name for g in gm.geometryObjects if g.parentJoint != 0]
    n = len(states)
    poses = np.empty((n, len(names), 4, 4))
    for k in range(n):
        pin.forwardKinematics(model, data, states.q[k])
        pin.updateGeometryPlacements(model, data, gm, gdata)
        poses[k] = [gdata.oMg[i].homogeneous for i in range(len(names))]
    viz.display(states.q[0])
    cuts = states.cut_points[:, :, 0, :]  # (N, loops, 3): the cut point on link1 (on link2 alike)

    pts = np.concatenate([poses[:, :, :3, 3].reshape(-1, 3), cuts.reshape(-1, 3)])
    lo, hi = pts.min(axis=0) - 0.05, pts.max(axis=0) + 0.05
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    for node in ("/meshcat", "/Grid", "/Axes"):
        T = np.eye(4)
        T[:3, 3] = -centre
        vis[node].set_transform(T)
    view_dir = np.array([0.35, -1.0, 0.45]) / np.linalg.norm([0.35, -1.0, 0.45])
    cam = 1.05 * radius / np.sin(np.radians(0.5 * CAMERA_FOV_DEG)) * view_dir
    vis["/Cameras/default/rotated/<object>"].set_property("position", [cam[0], cam[2], -cam[1]])

    markers = tuple(f"{MARKERS}/{lj.name}" for lj in chain.loops)
    size = max(0.008, 0.02 * radius)
    for p in markers:
        vis[p].set_object(mg.Sphere(size), mg.MeshLambertMaterial(color=MARKER_RGB, opacity=0.6))

    anim = Animation(default_framerate=speed)  # key "frames" are trajectory seconds
    idx = {name: i for i, name in enumerate(names)}
    for k in range(n):
        frame = anim.at_frame(vis, float(states.t[k] - states.t[0]))
        for name in moving:
            frame[f"{VISUALS}/{name}"].set_transform(poses[k, idx[name]])
        for j, p in enumerate(markers):
            T = np.eye(4)
            T[:3, 3] = cuts[k, j]
            frame[p].set_transform(T)
    vis.set_animation(anim, play=True, repetitions=1)
    return ChainSceneInfo(
        visual_nodes=tuple(f"{VISUALS}/{s}" for s in names),
        moving_visuals=tuple(f"{VISUALS}/{s}" for s in moving),
        marker_nodes=markers,
        camera_position=cam,
        duration_s=float(states.t[-1] - states.t[0]) / speed,
        animation=anim,
    )


def chain_view_states(chain: ClosedChain, motion_path: str, dt: float) -> ChainStates:
    """The states to animate: the motion file's independent joints (its ``q_<J>`` columns), resampled every
    ``dt`` seconds (and at its last sample) through its interpolant, completed on the closure.

    Raises:
        InputError: the file has no ``q_<J>`` column, a column names no one-dof joint, or any error
            of the motion file or of the state completion (naming the file, line or sample).
    """
    import csv

    from pus3sp.closedchain.motion import read_joint_motion
    from pus3sp.closedchain.states import complete_states
    from pus3sp.errors import ModelError, MotionError

    try:
        with open(motion_path, encoding="utf-8-sig") as fh:
            header = next(csv.reader(fh), [])
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read motion file {str(motion_path)!r}: {exc}") from None
    joints = tuple(h.strip()[2:] for h in header if h.strip().startswith("q_"))
    if not joints:
        raise MotionError(f"motion file {str(motion_path)!r} has no q_<joint> column (header: {header})")
    for j in joints:
        if not chain.model.existJointName(j) or chain.model.nvs[chain.model.getJointId(j)] != 1:
            raise ModelError(f"motion file {str(motion_path)!r}: column q_{j} names no one-dof joint of the URDF")
    motion = read_joint_motion(motion_path, joints)
    t0, t1 = motion.t_span
    t = np.unique(np.concatenate([np.arange(t0, t1, dt), [t1]]))
    return complete_states(chain, motion.at(t) if motion.law is not None else motion)
