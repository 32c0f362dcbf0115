"""The meshcat scene of the mechanism in motion: bodies, force arrows, cut-joint markers, legend.

Frames and units: every position is in the base frame {O} [m], forces in newtons. The scene's
meshcat root ``/meshcat`` (and the grid and axes) is translated by ``SceneInfo.offset`` so that the
camera's orbit centre (the viewer's origin) sits at the middle of the swept volume; positions
relative to the ``/meshcat`` node are therefore exactly those of {O}.

The motion is one ``meshcat.animation.Animation``: a key per sample for the pose of every moving
visual, the pose / shaft scale / head position and visibility of each force arrow, the cut-joint
markers, and the slide's colour and lock collar that switch at the configuration change. Key times
are ``(t - t[0]) / speed`` seconds of page time.

Colours (:data:`PALETTE`): each colour means one thing, and the legend lists them all. Arrow scales
are round: 10 cm of arrow is 1, 2 or 5 x 10^k N (:func:`~pus3sp.viewer.page.round_up_125`; the arrows,
scales, hidden-arrow report and overlay data are :mod:`pus3sp.viewer.page`'s, shared with any closed
chain's page). The legend, the on-screen
time, the configuration and the force status are a fixed HTML overlay (:mod:`pus3sp.viewer.overlay`)
whose data the scene carries (:func:`overlay_data`). Every arrow the page does not draw is counted
with its reason (:class:`HiddenArrows`), in the legend and in :meth:`SceneInfo.arrow_report`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import coal
import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from pus3sp.dynamics.kinematics import tree_configurations
from pus3sp.dynamics.reference import inverse_dynamics
from pus3sp.errors import InputError
from pus3sp.model.mechanism import SLIDE_JOINT, Mechanism, build_mechanism
from pus3sp.motion.laws import CaseStudyLaw, MotionLaw, sample_times_of
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import RunConfig
from pus3sp.resources import require_memory
from pus3sp.viewer.overlay import OVERLAY_KEY, OVERLAY_NODE
from pus3sp.viewer.page import (
    Y_TO_Z,
    ArrowKind,
    ArrowScale,
    ForceSeries,
    HiddenArrows,
    OffsetMesh,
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

BYTES_PER_FRAME = 40e3  # peak memory per animation frame while building the scene (measured: about 31 kB)
ROOT = "mechanism"  # Pinocchio's root node, under /meshcat
VISUALS = f"{ROOT}/visuals"
FORCES = "forces"
MARKERS = "cut_joints"
SLIDE_LOCK = "slide_lock"

DRIVING, MIDDLE = "driving", "middle"  # kinds of force arrows
LOCKED, FREE, CUT, LINK, JOINT, FIXED = "locked", "free", "cut_joint", "link", "joint", "fixed"


@dataclass(frozen=True)
class Swatch:
    """One colour of the scene (RGB in [0, 1], exact 8-bit values) and the one thing it means."""

    colour: tuple[float, float, float]
    meaning: str


#: Every colour of the scene, each meaning one thing (the order of the legend). Arrows: red, purple;
#: the slide's state: amber locked (the middle leg and its collar), cyan free; green the cut joints;
#: steel blue, dark grey and light grey the bodies by role.
PALETTE: dict[str, Swatch] = {
    DRIVING: Swatch(rgb(0xD91A1A), "Fd1-Fd3: driving forces on the sliders, along z_O"),
    MIDDLE: Swatch(rgb(0x8C26D9), "F4: force of the middle leg on the platform, at Q"),
    LOCKED: Swatch(rgb(0xF2B31A), "slide locked (configuration 1): middle leg and collar"),
    FREE: Swatch(rgb(0x1ABFD9), "slide free (configuration 2): middle leg"),
    CUT: Swatch(rgb(0x26B340), "cut joints A1-A3 (where the loops are closed)"),
    LINK: Swatch(rgb(0x7394C7), "moving links: sliders, rods, platform"),
    JOINT: Swatch(rgb(0x333333), "joints: U-joint crosses, balls A1-A3, centre S"),
    FIXED: Swatch(rgb(0x9E9EA3), "fixed base: floor, slider guides, post below S"),
}
KIND_COLOURS = {DRIVING: PALETTE[DRIVING].colour, MIDDLE: PALETTE[MIDDLE].colour}
#: The two kinds of force arrows: colour and legend text from the palette, the scale's label, a short label.
ARROW_KINDS = {
    DRIVING: ArrowKind(
        PALETTE[DRIVING].colour, PALETTE[DRIVING].meaning, "driving forces Fd1-Fd3 on the sliders, along z_O", "Fd1-Fd3"
    ),
    MIDDLE: ArrowKind(
        PALETTE[MIDDLE].colour, PALETTE[MIDDLE].meaning, "force F4 of the middle leg on the platform, at Q", "F4"
    ),
}
LOCKED_COLOUR = PALETTE[LOCKED].colour  # the slide and its collar in configuration 1
FREE_COLOUR = PALETTE[FREE].colour  # the slide in configuration 2 (free, spring loaded)
MARKER_COLOUR = PALETTE[CUT].colour
LOCK_COLOUR = LOCKED_COLOUR


@dataclass(frozen=True)
class ViewTrajectory:
    """What the viewer animates, at N samples.

    t (N,) [s]; q (N, nq) tree configurations on the closure; config (N,) 1 or 2;
    singular (N,) the samples' singular kinds ('' regular); forces: the arrows (empty when not
    computed); cond (N,): 1-norm condition number of the platform's wrench matrix (None when the
    forces were not computed).
    """

    t: np.ndarray
    q: np.ndarray
    config: np.ndarray
    singular: np.ndarray
    forces: tuple[ForceSeries, ...] = ()
    cond: np.ndarray | None = None

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class SceneInfo:
    """What :func:`build_scene` drew. Paths are meshcat paths below ``/meshcat``.

    colours: visual node -> its colour at the first sample (the slide's switches with the
    configuration); overlay: the data of the HTML overlay (:func:`overlay_data`).
    """

    visual_nodes: tuple[str, ...]
    moving_visuals: tuple[str, ...]
    slide_nodes: tuple[str, ...]
    arrow_nodes: dict[str, str]
    marker_nodes: tuple[str, ...]
    scales: dict[str, ArrowScale]
    hidden: HiddenArrows
    colours: dict[str, tuple[float, float, float]]
    overlay: dict = field(repr=False)
    offset: np.ndarray
    camera_position: np.ndarray
    duration_s: float
    animation: Animation = field(repr=False)

    def arrow_report(self) -> str:
        """The hidden-arrows report for the terminal (the legend shows the same lines)."""
        return "\n".join(self.hidden.lines())


def trajectory_from_motion(
    mech: Mechanism, motion: MotionLaw | PlatformMotion, t: np.ndarray | None = None, forces: bool = True
) -> ViewTrajectory:
    """Tree configurations and (optionally) the force arrows along a platform motion.

    Args:
        motion: a :class:`MotionLaw` (sampled at ``t``, default its sample times) or samples.

    Arrows: driving force Fd_i along +z_O at the U-joint centre U_i of slider i; the middle leg's
    force on the platform R F4_Q at Q. Samples where a force is not determined (a flagged
    singular sample) keep NaN: the arrow is hidden there.
    """
    samples = motion.sample(t) if isinstance(motion, MotionLaw) else motion
    q, legs, pk = tree_configurations(mech, samples)
    series: tuple[ForceSeries, ...] = ()
    singular = np.full(len(samples), "", dtype="<U13")
    cond = None
    if forces:
        ft = inverse_dynamics(mech, motion, samples.t if isinstance(motion, MotionLaw) else None)
        singular = ft.singular.astype("<U13")
        cond = ft.cond.copy()
        z = np.array([0.0, 0.0, 1.0])
        series = tuple(
            ForceSeries(f"Fd{i + 1}", f"Fd{i + 1}", DRIVING, legs.U[:, i].copy(), ft.Fd[:, i, None] * z)
            for i in range(3)
        )
        series += (ForceSeries("F4", "F4", MIDDLE, pk.Q.copy(), np.einsum("nij,nj->ni", pk.R, ft.F4_Q)),)
    return ViewTrajectory(samples.t.copy(), q, samples.config.copy(), singular, series, cond)


def case_study_trajectory(config: RunConfig, dt: float = 0.01, forces: bool = True) -> tuple[Mechanism, ViewTrajectory]:
    """The mechanism of ``config`` and its case-study motion sampled every ``dt`` [s] from 0, with t_switch
    and t_end exactly (:class:`~pus3sp.motion.laws.SampleTimes`), none past t_end."""
    if not (np.isfinite(dt) and 0 < dt <= config.case_study.t_end):
        raise InputError(f"dt = {dt!r} s must be in (0, t_end = {config.case_study.t_end} s]")
    cs = config.case_study
    frames = sample_times_of(0.0, cs.t_end, dt, must_include=(cs.t_switch,))
    require_memory(
        frames.n,
        BYTES_PER_FRAME,
        f"an animation of {frames.n:.3g} frames (dt = {dt!r} s)",
        "use a larger --dt (the page cannot show more frames than the screen refreshes anyway)",
    )
    mech = build_mechanism(config.mechanism)
    t = frames.times()
    return mech, trajectory_from_motion(mech, CaseStudyLaw(cs, mech.params), t, forces=forces)


def _slide_geometries(mech: Mechanism) -> tuple[list[str], str, float]:
    """Names of the slide's visuals (the middle leg's thin cylinders on both sides of the slide joint),
    the sleeve's name and its half length [m]."""
    model, gm = mech.chain.model, mech.chain.visual_model
    j_slide = int(model.getJointId(SLIDE_JOINT))
    j_sleeve = int(model.parents[j_slide])
    names, sleeve, half = [], "", 0.0
    for g in gm.geometryObjects:
        geo = g.geometry
        if isinstance(geo, coal.Cylinder) and geo.radius < 0.5 * mech.params.a and g.parentJoint in (j_slide, j_sleeve):
            names.append(g.name)
            if g.parentJoint == j_sleeve:
                sleeve, half = g.name, float(geo.halfLength)
    return names, sleeve, half


def _cut_points(mech: Mechanism, data: pin.Data) -> np.ndarray:
    """World positions of the cut joints (side 1 of each constraint), shape (3, 3) [m]."""
    return np.array([(data.oMi[c.joint1_id] * c.joint1_placement).translation for c in mech.chain.constraints])


def geometry_roles(mech: Mechanism) -> dict[str, str]:
    """The palette role of every visual: ``"slide"`` for the middle leg's slide (coloured by the
    configuration), JOINT for spheres (U-joint crosses, balls A1-A3, S), FIXED for the base's
    visuals, LINK for the other moving ones."""
    slide_names, _, _ = _slide_geometries(mech)
    roles = {}
    for g in mech.chain.visual_model.geometryObjects:
        if g.name in slide_names:
            roles[g.name] = "slide"
        elif isinstance(g.geometry, coal.Sphere):
            roles[g.name] = JOINT
        elif g.parentJoint == 0:
            roles[g.name] = FIXED
        else:
            roles[g.name] = LINK
    return roles


def overlay_data(
    traj: ViewTrajectory,
    options: SceneOptions,
    scales: dict[str, ArrowScale],
    clipped: dict[str, bool],
    hidden: HiddenArrows,
    status: np.ndarray,
    status_text: list[str],
) -> dict:
    """The HTML overlay's data (:mod:`pus3sp.viewer.overlay`), msgpack-able.

    Keys: title; t (N,) sample times [s], t0 [s], speed, decimals (of the time display);
    config (N,) 1 or 2 with config_text / config_colour ('1', '2' -> text, CSS colour); status (N,)
    index into status_text (what is special about a sample's forces, '' for nothing); entries: the
    legend, ``{"role", "colour", "text"}``, one per colour of :data:`PALETTE` in the scene; notes: the
    hidden-arrows report and how to play the animation.
    """
    entries = arrow_legend(scales, clipped, ARROW_KINDS)
    for role in (LOCKED, FREE, CUT, LINK, JOINT, FIXED):
        entries.append({"role": role, "colour": css(PALETTE[role].colour), "text": PALETTE[role].meaning})
    return overlay_payload(
        options.title,
        traj.t,
        options.speed,
        entries,
        hidden.lines(),
        status,
        status_text,
        config=traj.config,
        config_text={"1": "configuration 1: slide locked", "2": "configuration 2: slide free"},
        config_colour={"1": css(LOCKED_COLOUR), "2": css(FREE_COLOUR)},
    )


def build_scene(
    vis: meshcat.Visualizer, mech: Mechanism, traj: ViewTrajectory, options: SceneOptions | None = None
) -> SceneInfo:
    """Draw the mechanism and its motion into ``vis`` (a fresh scene) and set the animation.

    ``vis`` is any ``meshcat.Visualizer`` at path ``/meshcat``: connected to a
    :class:`~pus3sp.viewer.server.MeshcatServer`, or recording for an HTML export.
    """
    options = options or SceneOptions()
    model = mech.chain.model
    n = len(traj.t)

    # The visuals in the palette's colours (a copy: the mechanism's own model is left alone).
    gm = mech.chain.visual_model.copy()
    roles = geometry_roles(mech)
    start_slide = LOCKED_COLOUR if int(traj.config[0]) == 1 else FREE_COLOUR
    colours: dict[str, tuple[float, float, float]] = {}
    for g in gm.geometryObjects:
        colour = start_slide if roles[g.name] == "slide" else PALETTE[roles[g.name]].colour
        g.meshColor = np.array([*colour, float(g.meshColor[3])])
        colours[f"{VISUALS}/{g.name}"] = colour
    viz = MeshcatVisualizer(model, visual_model=gm)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=ROOT)
    data, gdata = viz.data, viz.visual_data

    # Poses of every visual at every sample (also frames the camera).
    names = [g.name for g in gm.geometryObjects]
    moving = [g.name for g in gm.geometryObjects if g.parentJoint != 0]
    poses = np.empty((n, len(names), 4, 4))
    cuts = np.empty((n, len(mech.chain.constraints), 3))
    for k in range(n):
        pin.forwardKinematics(model, data, traj.q[k])
        pin.updateGeometryPlacements(model, data, gm, gdata)
        poses[k] = [gdata.oMg[i].homogeneous for i in range(len(names))]
        cuts[k] = _cut_points(mech, data)
    viz.display(traj.q[0])

    offset, cam, _ = frame_scene(vis, poses[:, :, :3, 3].reshape(-1, 3), np.array([1.0, 0.45, 0.35]), floor_z=-0.02)

    # Slide state: colour of its visuals, a collar on the sleeve while locked.
    slide_names, sleeve, half = _slide_geometries(mech)
    slide_nodes = tuple(f"{VISUALS}/{s}" for s in slide_names)
    vis[SLIDE_LOCK].set_object(
        OffsetMesh(mg.Cylinder(0.012, 0.022), mg.MeshLambertMaterial(color=hex_colour(LOCK_COLOUR)), Y_TO_Z)
    )

    # Force arrows: the drawn length (NaN where there is no force) and visibility of every frame.
    draw = options.forces and bool(traj.forces)
    scales = arrow_scales(traj.singular, traj.forces, ARROW_KINDS, options) if draw else {}
    arrow_nodes: dict[str, str] = {}
    lengths: dict[str, np.ndarray] = {}
    for s in traj.forces if draw else ():
        arrow_nodes[s.key] = f"{FORCES}/{s.key}"
        arrow_objects(vis, arrow_nodes[s.key], KIND_COLOURS[s.kind])
        lengths[s.key] = np.asarray(scales[s.kind].length_m(np.linalg.norm(s.vector, axis=1)), dtype=float)
    hidden, status, status_text, clipped = count_hidden(
        traj.singular, traj.forces, ARROW_KINDS, options, scales, lengths, draw
    )

    # Cut-joint markers.
    marker_nodes = tuple(f"{MARKERS}/{c.name}" for c in mech.chain.constraints)
    for p in marker_nodes:
        vis[p].set_object(mg.Sphere(0.02), mg.MeshLambertMaterial(color=hex_colour(MARKER_COLOUR), opacity=0.55))

    # The legend, time and status: data for the HTML overlay, carried by the scene.
    overlay = overlay_data(traj, options, scales, clipped, hidden, status, status_text)
    vis[OVERLAY_NODE].set_property(OVERLAY_KEY, overlay)

    # The animation.
    anim = Animation(default_framerate=options.speed)  # key "frames" are trajectory seconds
    idx = {name: i for i, name in enumerate(names)}
    rgb = {1: list(LOCKED_COLOUR), 2: list(FREE_COLOUR)}
    sleeve_i = idx[sleeve] if sleeve else None
    for k in range(n):
        frame = anim.at_frame(vis, float(traj.t[k] - traj.t[0]))
        for name in moving:
            frame[f"{VISUALS}/{name}"].set_transform(poses[k, idx[name]])
        cfg = int(traj.config[k])
        for p in slide_nodes:
            frame[f"{p}/<object>"].set_property("material.color", "color", rgb[cfg])
        if sleeve_i is not None:
            T = poses[k, sleeve_i]
            frame[SLIDE_LOCK].set_transform(homogeneous(T[:3, :3], T[:3, 3] + half * T[:3, 2]))
        frame[SLIDE_LOCK].set_property("visible", "boolean", cfg == 1)
        for j, p in enumerate(marker_nodes):
            frame[p].set_transform(homogeneous(pos=cuts[k, j]))
        for s in traj.forces if draw else ():
            key_arrow(frame[arrow_nodes[s.key]], s.vector[k], s.origin[k], float(lengths[s.key][k]))
    vis.set_animation(anim, play=True, repetitions=1)

    return SceneInfo(
        visual_nodes=tuple(f"{VISUALS}/{s}" for s in names),
        moving_visuals=tuple(f"{VISUALS}/{s}" for s in moving),
        slide_nodes=slide_nodes,
        arrow_nodes=arrow_nodes,
        marker_nodes=marker_nodes,
        scales=scales,
        hidden=hidden,
        colours=colours,
        overlay=overlay,
        offset=offset,
        camera_position=cam,
        duration_s=traj.duration_s / options.speed,
        animation=anim,
    )
