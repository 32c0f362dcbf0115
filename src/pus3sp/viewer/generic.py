"""The meshcat scene of any closed chain moving along a joint trajectory (``pus3sp view --urdf --motion``).

The chain's URDF visuals (Pinocchio's ``MeshcatVisualizer``; a chain without any ``<visual>`` is drawn as a
skeleton instead: a sphere at every joint, a rod from each joint to its children's and to the cut points of
its body), a marker at every cut, one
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
SKELETON = f"{ROOT}/skeleton"
SKELETON_RGB = 0x6C8EBF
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
    skeleton_nodes: tuple[str, ...] = ()
    """The rods and joint spheres drawn for a chain without visuals (empty when it has visuals)."""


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
    joints = range(model.njoints) if not names else range(0)  # a skeleton only where there are no visuals
    origins = np.empty((n, len(joints), 3))  # every joint's origin in the world [m]
    mounts = np.empty((n, len(joints), 3))  # where each joint sits on its parent body (its q = 0 origin) [m]
    for k in range(n):
        pin.forwardKinematics(model, data, states.q[k])
        pin.updateGeometryPlacements(model, data, gm, gdata)
        for i in range(len(names)):
            poses[k, i] = gdata.oMg[i].homogeneous
        for j in joints:
            origins[k, j] = data.oMi[j].translation
            mounts[k, j] = (data.oMi[model.parents[j]] * model.jointPlacements[j]).translation
    viz.display(states.q[0])
    cuts = states.cut_points[:, :, 0, :]  # (N, loops, 3): the cut point on link1 (on link2 alike)

    pts = np.concatenate([poses[:, :, :3, 3].reshape(-1, 3), cuts.reshape(-1, 3), origins.reshape(-1, 3)])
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

    skeleton = skeleton_segments(chain, origins, mounts, states.cut_points) if joints else {}
    for p, (a, b) in skeleton.items():
        length = float(np.linalg.norm(b[0] - a[0]))  # a rod lies on one body: its length is constant
        geometry = mg.Sphere(0.8 * size) if length == 0.0 else mg.Cylinder(length, 0.4 * size)
        vis[p].set_object(geometry, mg.MeshLambertMaterial(color=SKELETON_RGB))

    anim = Animation(default_framerate=speed)  # key "frames" are trajectory seconds
    idx = {name: i for i, name in enumerate(names)}
    for k in range(n):
        frame = anim.at_frame(vis, float(states.t[k] - states.t[0]))
        for p, (a, b) in skeleton.items():
            frame[p].set_transform(segment_transform(a[k], b[k]))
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
        skeleton_nodes=tuple(skeleton),
    )


def skeleton_segments(
    chain: ClosedChain, origins: np.ndarray, mounts: np.ndarray, cut_points: np.ndarray
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The skeleton of a chain without visuals: meshcat path -> (start, end), each (N, 3) [m] in the world.

    A joint sphere is a segment from the joint's origin to itself (``joint_<name>``). A rod lies on one body,
    so its length is constant: from a joint's parent joint's origin to where the joint is mounted on that
    parent body (``rod_<name>``, the joint's origin at q = 0; for a revolute joint its origin; none of zero
    length), and from a body's joint to each cut point on that body (``rod_<loop>_1``, ``rod_<loop>_2``).

    Args:
        origins: every joint's origin, (N, njoints, 3) [m] (index 0 the universe).
        mounts: every joint's placement on its parent body, ``oMi[parent] * jointPlacements[j]``,
            (N, njoints, 3) [m].
        cut_points: both cut points of every loop, (N, n_loops, 2, 3) [m].
    """
    model = chain.model
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for j in range(1, model.njoints):
        name = model.names[j]
        out[f"{SKELETON}/joint_{name}"] = (origins[:, j], origins[:, j])
        parent = model.parents[j]
        if np.any(mounts[:, j] != origins[:, parent]):
            out[f"{SKELETON}/rod_{name}"] = (origins[:, parent], mounts[:, j])
    for loop_index, lj in enumerate(chain.loops):
        for side_index, side in enumerate((lj.side1, lj.side2)):
            joint = model.frames[model.getFrameId(side.link)].parentJoint
            out[f"{SKELETON}/rod_{lj.name}_{side_index + 1}"] = (
                origins[:, joint],
                cut_points[:, loop_index, side_index],
            )
    return out


def segment_transform(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rigid 4x4 transform that takes a meshcat cylinder of height |b - a| (along its y axis, centred)
    onto the segment a-b (3,) [m]: its y axis along b - a, x and z orthogonal to it (meshcat's animation
    keeps position and rotation only, so the rod is made at its length). A point segment (a = b) gives a
    translation to a (a joint's sphere)."""
    T = np.eye(4)
    T[:3, 3] = 0.5 * (a + b)
    d = b - a
    length = float(np.linalg.norm(d))
    if length == 0.0:
        return T
    y = d / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, np.cross(x, y)
    return T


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
