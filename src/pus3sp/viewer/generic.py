"""The meshcat scene of any closed chain moving along a joint trajectory (``pus3sp view --model --motion``).

The chain's URDF visuals (Pinocchio's ``MeshcatVisualizer``; a chain without any ``<visual>`` is drawn as a
skeleton instead: a sphere at every joint, a rod from each joint to its children's and to the cut points of
its body), a marker at every cut, the force arrows, one ``meshcat.animation.Animation`` key per sample
(page time = (t - t[0]) / speed) and a camera that frames the swept volume, with meshcat's grid and axes
hidden. Served by :class:`~pus3sp.viewer.server.MeshcatServer` or recorded for
:func:`~pus3sp.viewer.html_export.write_html`, like the case study's scene, with the same HTML overlay:
legend, time display, status line and hidden-arrow report (:mod:`pus3sp.viewer.page`).

Arrows (:func:`chain_force_series`, from the engine's :class:`~pus3sp.closedchain.forces.ChainForces`,
all in {world} axes):

* each actuated one-dof joint's generalized force u, at the joint's origin, on its child link: a
  prismatic joint's force [N] along its axis (u times the unit axis), a revolute joint's torque [N m]
  as a double-headed arrow along its axis, u times the unit axis (right-hand rule: a positive torque
  turns the child positively about the axis);
* each cut's force [N] on link2's body from link1's at the cut point (the table's ``<loop>_f*_N``), and for
  a fixed cut its moment [N m] about that point (double-headed). Components no motion determines
  (a planar loop cut by a ball: the engine's ``undetermined``) are drawn as 0, the minimum-norm cut force,
  and the legend says so.

Samples flagged with no force (parallel, unresolved, indeterminate, unbalanced) have no arrow; the
status line and the report say why. Each kind of arrow has one round scale (10 cm = 1, 2 or 5 x 10^k N
or N m), the reference arrow 0.3 times the scene's radius long (the 3PUS-S(P)'s 12 cm at its size).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.forces import ChainForces
from pus3sp.closedchain.motion import JointMotion
from pus3sp.closedchain.states import ChainStates
from pus3sp.errors import InputError
from pus3sp.viewer.overlay import OVERLAY_KEY, OVERLAY_NODE
from pus3sp.viewer.page import (
    FLAGGED_KINDS,
    ArrowKind,
    ArrowScale,
    ForceSeries,
    HiddenArrows,
    SceneOptions,
    arrow_legend,
    arrow_objects,
    arrow_scales,
    count_hidden,
    css,
    frame_scene,
    hex_colour,
    homogeneous,
    key_arrow,
    overlay_payload,
    rgb,
)

ROOT = "chain"
VISUALS = f"{ROOT}/visuals"
MARKERS = "cuts"
SKELETON = f"{ROOT}/skeleton"
FORCES = "forces"
ACT_FORCE, ACT_TORQUE, CUT_FORCE, CUT_MOMENT = "actuator_force", "actuator_torque", "cut_force", "cut_moment"
CUT, LINK, JOINT = "cut_joint", "link", "joint"
#: The colours of a closed chain's page, each meaning one thing (the legend's order); the bodies', joints'
#: and cuts' are the 3PUS-S(P) page's.
CHAIN_ARROWS: dict[str, ArrowKind] = {
    ACT_FORCE: ArrowKind(
        rgb(0xD91A1A),
        "actuator forces along the prismatic joints' axes, on the child link, at the joint",
        "actuator forces",
        "actuator forces",
    ),
    ACT_TORQUE: ArrowKind(
        rgb(0xF28C1A),
        "actuator torques on the child link, as double-headed arrows along the joint axis (right-hand rule)",
        "actuator torques",
        "actuator torques",
        unit="N m",
        moment=True,
    ),
    CUT_FORCE: ArrowKind(
        rgb(0x8C26D9), "cut forces on link2's body from link1's, at the cut point", "cut forces", "cut forces"
    ),
    CUT_MOMENT: ArrowKind(
        rgb(0xD94DA6),
        "cut moments (fixed cuts) on link2's body from link1's, about the cut point (double-headed)",
        "cut moments",
        "cut moments",
        unit="N m",
        moment=True,
    ),
}
CHAIN_COLOURS = {CUT: rgb(0x26B340), LINK: rgb(0x7394C7), JOINT: rgb(0x333333)}
SKELETON_RGB = hex_colour(CHAIN_COLOURS[LINK])
JOINT_RGB = hex_colour(CHAIN_COLOURS[JOINT])
MARKER_RGB = hex_colour(CHAIN_COLOURS[CUT])
ARROW_LENGTH_PER_RADIUS = 0.3  # the reference arrow's length over the scene's radius
CLIP_PER_LENGTH = 2.5  # the longest arrow over the reference one (the 3PUS-S(P) page's 0.3 m / 0.12 m)
#: Flagged kinds whose arrows are drawn: near-singular forces, and a removable singularity's continuous limit.
CHAIN_FLAGGED_KINDS = (*FLAGGED_KINDS, "removable")


@dataclass(frozen=True)
class ChainSceneInfo:
    """What :func:`build_chain_scene` drew (meshcat paths below ``/meshcat``).

    arrow_nodes: arrow key -> its node; forces: the arrows' series (world axes); scales: kind -> its round
    scale; hidden: what is not drawn and why; overlay: the HTML overlay's data; options: the drawing options
    (its arrow lengths from the scene's size); offset: the ``/meshcat`` node's translation [m].
    """

    visual_nodes: tuple[str, ...]
    moving_visuals: tuple[str, ...]
    marker_nodes: tuple[str, ...]
    camera_position: np.ndarray
    duration_s: float
    animation: Animation = field(repr=False)
    skeleton_nodes: tuple[str, ...] = ()
    """The rods and joint spheres drawn for a chain without visuals (empty when it has visuals)."""
    arrow_nodes: dict[str, str] = field(default_factory=dict)
    forces: tuple[ForceSeries, ...] = ()
    scales: dict[str, ArrowScale] = field(default_factory=dict)
    hidden: HiddenArrows | None = None
    overlay: dict = field(default_factory=dict, repr=False)
    options: SceneOptions | None = None
    offset: np.ndarray | None = None

    def arrow_report(self) -> str:
        """The hidden-arrows report for the terminal (the legend shows the same lines)."""
        return "" if self.hidden is None else "\n".join(self.hidden.lines())


def chain_force_series(forces: ChainForces) -> tuple[tuple[ForceSeries, ...], list[str]]:
    """The arrows of a run of the engine (module docstring), and the notes the legend adds: the cut-force
    components drawn as 0 (not determined by the motion) and the actuated coordinates not drawn (those of
    multi-dof joints)."""
    states = forces.states
    model = states.chain.model
    data = model.createData()
    n = len(states)
    has = np.all(np.isfinite(forces.u), axis=1)  # the samples with forces
    series: list[ForceSeries] = []
    notes: list[str] = []
    skipped = []
    for i, name in enumerate(forces.unknown):
        if not model.existJointName(name) or model.nvs[model.getJointId(name)] != 1:
            skipped.append(name)
            continue
        j = int(model.getJointId(name))
        iv = int(model.idx_vs[j])
        origin, axis = np.empty((n, 3)), np.empty((n, 3))
        torque = False
        for k in range(n):
            pin.forwardKinematics(model, data, states.q[k])
            S = pin.computeJointJacobian(model, data, states.q[k], j)[:, iv]  # [v; w] in the joint's frame
            R = data.oMi[j].rotation
            torque = bool(np.linalg.norm(S[3:]) > 1e-12)
            a = S[3:] if torque else S[:3]
            axis[k] = R @ (a / np.linalg.norm(a))
            origin[k] = data.oMi[j].translation
        kind = ACT_TORQUE if torque else ACT_FORCE
        series.append(ForceSeries(f"tau_{name}", f"tau_{name}", kind, origin, forces.u[:, i, None] * axis))
    if skipped:
        notes.append(f"Actuated coordinates of multi-dof joints not drawn: {', '.join(skipped)}.")
    for k, lj in enumerate(states.chain.loops):
        w = forces.loop_wrench(lj.name, on="link2").copy()
        parts = ("fx", "fy", "fz", "mx", "my", "mz")[: w.shape[1]]
        for c, part in enumerate(parts):
            if f"{lj.name}.{part}" in forces.undetermined:
                w[has, c] = np.where(np.isnan(w[has, c]), 0.0, w[has, c])
        point = states.cut_points[:, k, 1].copy()
        series.append(ForceSeries(f"{lj.name}_f", f"{lj.name}_f", CUT_FORCE, point, w[:, :3]))
        if w.shape[1] == 6:
            series.append(ForceSeries(f"{lj.name}_m", f"{lj.name}_m", CUT_MOMENT, point, w[:, 3:]))
    if forces.undetermined:
        notes.append(
            f"Not determined by the motion, drawn as 0 (the minimum-norm cut force): {', '.join(forces.undetermined)}."
        )
    return tuple(series), notes


def build_chain_scene(
    vis: meshcat.Visualizer,
    chain: ClosedChain,
    states: ChainStates,
    speed: float = 1.0,
    forces: ChainForces | None = None,
    title: str = "pus3sp: closed chain",
    notes: Sequence[str] = (),
) -> ChainSceneInfo:
    """Draw the chain at the states' configurations (N samples) into a fresh scene and set the animation;
    with ``forces`` (the engine's run on these states) the force arrows too. ``notes``: lines the legend
    adds.

    Raises:
        InputError: ``speed`` is not a positive number, there are no samples, or ``forces`` are not of
            ``states``' samples.
    """
    if not (np.isfinite(speed) and speed > 0):
        raise InputError(f"speed = {speed!r} must be a positive number")
    if len(states) == 0:
        raise InputError("no samples to animate")
    if forces is not None and (len(forces) != len(states) or not np.array_equal(forces.t, states.t)):
        raise InputError(f"the forces have {len(forces)} samples, the states {len(states)}: not the same motion")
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
    offset, cam, radius = frame_scene(vis, pts, np.array([0.35, -1.0, 0.45]))
    length = ARROW_LENGTH_PER_RADIUS * radius
    options = SceneOptions(
        forces=forces is not None,
        speed=speed,
        title=title,
        arrow_length_m=length,
        arrow_clip_m=CLIP_PER_LENGTH * length,
    )

    markers = tuple(f"{MARKERS}/{lj.name}" for lj in chain.loops)
    size = max(0.008, 0.02 * radius)
    for p in markers:
        vis[p].set_object(mg.Sphere(size), mg.MeshLambertMaterial(color=MARKER_RGB, opacity=0.6))

    skeleton = skeleton_segments(chain, origins, mounts, states.cut_points) if joints else {}
    for p, (a, b) in skeleton.items():
        rod = float(np.linalg.norm(b[0] - a[0]))  # a rod lies on one body: its length is constant
        if rod == 0.0:
            vis[p].set_object(mg.Sphere(0.8 * size), mg.MeshLambertMaterial(color=JOINT_RGB))
        else:
            vis[p].set_object(mg.Cylinder(rod, 0.4 * size), mg.MeshLambertMaterial(color=SKELETON_RGB))

    # Force arrows: the drawn length (NaN where there is no force) of every frame.
    series, force_notes = chain_force_series(forces) if forces is not None else ((), [])
    singular = forces.singular if forces is not None else np.full(n, "")
    scales = arrow_scales(singular, series, CHAIN_ARROWS, options) if series else {}
    arrow_nodes: dict[str, str] = {}
    lengths: dict[str, np.ndarray] = {}
    kind_of = {s.key: s.kind for s in series}
    for s in series:
        arrow_nodes[s.key] = f"{FORCES}/{s.key}"
        arrow_objects(vis, arrow_nodes[s.key], CHAIN_ARROWS[s.kind].colour, CHAIN_ARROWS[s.kind].moment)
        lengths[s.key] = np.asarray(scales[s.kind].length_m(np.linalg.norm(s.vector, axis=1)), dtype=float)
    hidden, status, status_text, clipped = count_hidden(
        singular, series, CHAIN_ARROWS, options, scales, lengths, bool(series), CHAIN_FLAGGED_KINDS
    )

    entries = arrow_legend(scales, clipped, CHAIN_ARROWS)
    roles = {CUT: f"cut joints {', '.join(lj.name for lj in chain.loops)} (where the loops are closed)"}
    if skeleton:
        roles[LINK] = "links: rods between joint origins and cut points (the file has no <visual>)"
        roles[JOINT] = "joints: a sphere at each joint origin"
    entries += [{"role": r, "colour": css(CHAIN_COLOURS[r]), "text": text} for r, text in roles.items()]
    page_notes = [*hidden.lines(), *force_notes, *notes]
    if not skeleton:
        page_notes.append("Links in the file's own <visual> colours.")
    overlay = overlay_payload(title, states.t, speed, entries, page_notes, status, status_text)
    vis[OVERLAY_NODE].set_property(OVERLAY_KEY, overlay)

    anim = Animation(default_framerate=speed)  # key "frames" are trajectory seconds
    idx = {name: i for i, name in enumerate(names)}
    for k in range(n):
        frame = anim.at_frame(vis, float(states.t[k] - states.t[0]))
        for p, (a, b) in skeleton.items():
            frame[p].set_transform(segment_transform(a[k], b[k]))
        for name in moving:
            frame[f"{VISUALS}/{name}"].set_transform(poses[k, idx[name]])
        for j, p in enumerate(markers):
            frame[p].set_transform(homogeneous(pos=cuts[k, j]))
        for s in series:
            moment = CHAIN_ARROWS[kind_of[s.key]].moment
            key_arrow(frame[arrow_nodes[s.key]], s.vector[k], s.origin[k], float(lengths[s.key][k]), moment)
    vis.set_animation(anim, play=True, repetitions=1)
    return ChainSceneInfo(
        visual_nodes=tuple(f"{VISUALS}/{s}" for s in names),
        moving_visuals=tuple(f"{VISUALS}/{s}" for s in moving),
        marker_nodes=markers,
        camera_position=cam,
        duration_s=float(states.t[-1] - states.t[0]) / speed,
        animation=anim,
        skeleton_nodes=tuple(skeleton),
        arrow_nodes=arrow_nodes,
        forces=series,
        scales=scales,
        hidden=hidden,
        overlay=overlay,
        options=options,
        offset=offset,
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


def chain_view_motion(chain: ClosedChain, motion_path: str, dt: float) -> JointMotion:
    """The motion to animate: the motion file's independent joints (its ``q_<J>`` columns), resampled every
    ``dt`` seconds (and at its last sample) through its interpolant.

    Raises:
        InputError: the file has no ``q_<J>`` column, a column names no one-dof joint, or any error
            of the motion file (naming the file, line or sample).
    """
    import csv

    from pus3sp.closedchain.motion import read_joint_motion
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
    return motion.at(t) if motion.law is not None else motion


def chain_view_states(chain: ClosedChain, motion_path: str, dt: float) -> ChainStates:
    """The states to animate: :func:`chain_view_motion` completed on the closure.

    Raises:
        InputError: as :func:`chain_view_motion`, or any error of the state completion.
    """
    from pus3sp.closedchain.states import complete_states

    return complete_states(chain, chain_view_motion(chain, motion_path, dt))


def chain_view_forces(chain: ClosedChain, motion: JointMotion, passive: bool = True) -> ChainForces:
    """The forces to draw along ``motion``, as ``pus3sp closed-chain`` computes them with its defaults: the
    actuated joints the file declares are the unknowns, every tree joint's wrench is solved for, and the
    file's springs, dampers and friction act (``passive``); gravity is the chain's.

    Raises:
        ModelError: the file declares no actuated joint, or the actuators do not match the motion.
    """
    from pus3sp.closedchain.forces import trajectory_inverse_dynamics
    from pus3sp.closedchain.passive import passive_elements, passive_known_forces
    from pus3sp.errors import ModelError

    if not chain.actuated:
        raise ModelError("the file declares no actuated joint (no <transmission>, no motor): no force to draw")
    known = passive_known_forces(chain, passive_elements(chain) if passive else None)
    return trajectory_inverse_dynamics(chain, motion, unknown=chain.actuated, wrench_joints="all", tau_known=known)
