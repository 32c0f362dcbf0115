"""The meshcat scene of the mechanism in motion: bodies, force arrows, cut-joint markers, legend.

Frames and units: every position is in the base frame {O} [m], forces in newtons. The scene's
meshcat root ``/meshcat`` (and the grid and axes) is translated by ``SceneInfo.offset`` so that the
camera's orbit centre (the viewer's origin) sits at the middle of the swept volume; positions
relative to the ``/meshcat`` node are therefore exactly those of {O}.

The motion is one ``meshcat.animation.Animation``: a key per sample for the pose of every moving
visual, the pose / shaft scale / head position and visibility of each force arrow, the cut-joint
markers, and the slide's colour and lock collar that switch at the configuration change. Key times
are ``(t - t[0]) / speed`` seconds of page time.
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
from pus3sp.motion.laws import CaseStudyLaw, MotionLaw
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import RunConfig
from pus3sp.resources import require_memory

BYTES_PER_FRAME = 40e3  # peak memory per animation frame while building the scene (measured: about 31 kB)
ROOT = "mechanism"  # Pinocchio's root node, under /meshcat
VISUALS = f"{ROOT}/visuals"
FORCES = "forces"
MARKERS = "cut_joints"
LEGEND = "legend"
SLIDE_LOCK = "slide_lock"

DRIVING, MIDDLE = "driving", "middle"
KIND_COLOURS = {DRIVING: (0.85, 0.1, 0.1), MIDDLE: (0.55, 0.15, 0.85)}
LOCKED_COLOUR = (0.75, 0.2, 0.2)  # the URDF's "middle" colour: configuration 1
FREE_COLOUR = (0.1, 0.75, 0.85)  # configuration 2: slide free, spring loaded
MARKER_COLOUR = (0.95, 0.2, 0.75)
LOCK_COLOUR = (0.95, 0.8, 0.1)

HEAD_LENGTH_M = 0.03
HEAD_RADIUS_M = 0.012
SHAFT_RADIUS_M = 0.005
MIN_ARROW_M = 1e-4  # shorter arrows are hidden
CAMERA_FOV_DEG = 75.0
LEGEND_FONT_PX = 17  # of the viewer's 256 px text canvas (it shrinks the font of longer lines)
STATUS_FONT_PX = 22  # meshcat's default perspective camera


@dataclass(frozen=True)
class ForceSeries:
    """One force drawn as an arrow: applied at ``origin`` (N, 3) [m], ``vector`` (N, 3) [N], both {O}."""

    key: str
    label: str
    kind: str
    origin: np.ndarray
    vector: np.ndarray


@dataclass(frozen=True)
class ViewTrajectory:
    """What the viewer animates, at N samples.

    t (N,) [s]; q (N, nq) tree configurations on the closure; config (N,) 1 or 2;
    singular (N,) '' / 'removable' / 'parallel'; forces: the arrows (empty when not computed).
    """

    t: np.ndarray
    q: np.ndarray
    config: np.ndarray
    singular: np.ndarray
    forces: tuple[ForceSeries, ...] = ()

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True)
class SceneOptions:
    """Drawing options.

    speed: page seconds per trajectory second is 1 / speed. arrow_length_m: length of an arrow
    whose force is the ``reference_percentile`` of that kind's magnitudes (regular samples only);
    arrow_clip_m: longest arrow drawn (forces grow without bound near parallel singularities).
    """

    forces: bool = True
    speed: float = 1.0
    arrow_length_m: float = 0.12
    arrow_clip_m: float = 0.3
    reference_percentile: float = 95.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.speed) and self.speed > 0):
            raise InputError(f"speed = {self.speed!r} must be a positive number")
        if not 0 < self.arrow_length_m <= self.arrow_clip_m:
            raise InputError("need 0 < arrow_length_m <= arrow_clip_m")


@dataclass(frozen=True)
class ArrowScale:
    """Scale of one kind of arrow: metres of arrow per newton, and the force at the clip length."""

    kind: str
    label: str
    short: str
    colour: tuple[float, float, float]
    metres_per_newton: float
    clip_newton: float
    clip_m: float

    def length_m(self, force_n: np.ndarray | float) -> np.ndarray:
        """Drawn arrow length [m] of force magnitudes [N] (NaN stays NaN)."""
        return np.minimum(np.asarray(force_n) * self.metres_per_newton, self.clip_m)


@dataclass(frozen=True)
class SceneInfo:
    """What :func:`build_scene` drew. Paths are meshcat paths below ``/meshcat``."""

    visual_nodes: tuple[str, ...]
    moving_visuals: tuple[str, ...]
    slide_nodes: tuple[str, ...]
    arrow_nodes: dict[str, str]
    marker_nodes: tuple[str, ...]
    legend_nodes: tuple[str, ...]
    scales: dict[str, ArrowScale]
    offset: np.ndarray
    camera_position: np.ndarray
    duration_s: float
    animation: Animation = field(repr=False)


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
    if forces:
        ft = inverse_dynamics(mech, motion, samples.t if isinstance(motion, MotionLaw) else None)
        singular = ft.singular.astype("<U13")
        z = np.array([0.0, 0.0, 1.0])
        series = tuple(
            ForceSeries(f"Fd{i + 1}", f"Fd{i + 1}", DRIVING, legs.U[:, i].copy(), ft.Fd[:, i, None] * z)
            for i in range(3)
        )
        series += (ForceSeries("F4", "F4", MIDDLE, pk.Q.copy(), np.einsum("nij,nj->ni", pk.R, ft.F4_Q)),)
    return ViewTrajectory(samples.t.copy(), q, samples.config.copy(), singular, series)


def case_study_trajectory(config: RunConfig, dt: float = 0.01, forces: bool = True) -> tuple[Mechanism, ViewTrajectory]:
    """The mechanism of ``config`` and its case-study motion sampled every ``dt`` [s] from 0 to t_end."""
    if not (np.isfinite(dt) and 0 < dt <= config.case_study.t_end):
        raise InputError(f"dt = {dt!r} s must be in (0, t_end = {config.case_study.t_end} s]")
    cs = config.case_study
    n = round(cs.t_end / dt)
    require_memory(
        n + 1,
        BYTES_PER_FRAME,
        f"an animation of {n + 1:.3g} frames (dt = {dt!r} s)",
        "use a larger --dt (the page cannot show more frames than the screen refreshes anyway)",
    )
    mech = build_mechanism(config.mechanism)
    t = np.round(np.minimum(np.arange(n + 1) * dt, cs.t_end), 12)
    if t[-1] < cs.t_end - 1e-12:
        t = np.append(t, cs.t_end)
    return mech, trajectory_from_motion(mech, CaseStudyLaw(cs, mech.params), t, forces=forces)


def arrow_scales(traj: ViewTrajectory, options: SceneOptions) -> dict[str, ArrowScale]:
    """One scale per kind of force, from the magnitudes at regular (non-singular) samples."""
    labels = {
        DRIVING: ("driving forces Fd1-Fd3 on the sliders, along z_O", "Fd1-3 (sliders)"),
        MIDDLE: ("force F4 of the middle leg on the platform, at Q", "F4 (middle leg)"),
    }
    out = {}
    regular = traj.singular == ""
    for kind in (DRIVING, MIDDLE):
        mags = [np.linalg.norm(s.vector, axis=1) for s in traj.forces if s.kind == kind]
        if not mags:
            continue
        m = np.concatenate([v[regular] for v in mags])
        m = m[np.isfinite(m)]
        ref = float(np.percentile(m, options.reference_percentile)) if m.size else 0.0
        mpn = options.arrow_length_m / ref if ref > 0 else 0.0
        clip_n = options.arrow_clip_m / mpn if mpn > 0 else float("inf")
        out[kind] = ArrowScale(kind, *labels[kind], KIND_COLOURS[kind], mpn, clip_n, options.arrow_clip_m)
    return out


def arrow_geometry(length_m: float) -> tuple[float, float, float, bool]:
    """(shaft scale [m], head base position along the arrow [m], head scale, visible) of an arrow
    drawn ``length_m`` long; its tip is at head position + HEAD_LENGTH_M * head scale. Arrows shorter
    than the head are a shrunk head alone."""
    tiny = 1e-6  # instead of a zero scale (a singular matrix)
    if not np.isfinite(length_m) or length_m < MIN_ARROW_M:
        return tiny, 0.0, tiny, False
    if length_m >= HEAD_LENGTH_M:
        return length_m - HEAD_LENGTH_M, length_m - HEAD_LENGTH_M, 1.0, True
    return tiny, 0.0, length_m / HEAD_LENGTH_M, True


def _rotation_z_to(u: np.ndarray) -> np.ndarray:
    """A rotation taking +z to the unit vector u."""
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), u).toRotationMatrix()


def _homogeneous(rot: np.ndarray | None = None, pos: np.ndarray | None = None) -> np.ndarray:
    T = np.eye(4)
    if rot is not None:
        T[:3, :3] = rot
    if pos is not None:
        T[:3, 3] = pos
    return T


def _hex(rgb: tuple[float, ...]) -> int:
    r, g, b = (round(255 * c) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


class _OffsetMesh(mg.Mesh):
    """A mesh whose geometry carries an extra intrinsic transform (meshcat cylinders lie along y)."""

    def __init__(self, geometry: mg.Geometry, material: mg.Material, matrix: np.ndarray) -> None:
        super().__init__(geometry, material)
        self.matrix = matrix

    def lower(self) -> dict:
        data = super().lower()
        data["object"]["matrix"] = list(self.matrix.T.flatten())
        return data


class _TextSprite(mg.Object):
    """A camera-facing text label (the viewer's ``_text`` canvas texture on a Sprite), ``width`` m wide."""

    def __init__(self, text: str, width: float, font_size: int = 48) -> None:
        super().__init__(mg.Box([1, 1, 1]), mg.MeshBasicMaterial())
        self.text, self.width, self.font_size = text, width, font_size

    def lower(self) -> dict:
        tex = {
            "uuid": f"{self.uuid}-tex",
            "type": "_text",
            "text": self.text,
            "font_size": self.font_size,
            "font_face": "sans-serif",
        }
        mat = {
            "uuid": f"{self.uuid}-mat",
            "type": "SpriteMaterial",
            "map": tex["uuid"],
            "transparent": True,
            "color": 0xFFFFFF,
            "depthTest": False,
        }
        matrix = np.diag([self.width, self.width, 1.0, 1.0])
        return {
            "metadata": {"version": 4.5, "type": "Object"},
            "geometries": [],
            "materials": [mat],
            "textures": [tex],
            "object": {
                "uuid": self.uuid,
                "type": "Sprite",
                "material": mat["uuid"],
                "matrix": list(matrix.T.flatten()),
            },
        }


_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # Rx(+90 deg): y -> z


def _arrow_objects(vis: meshcat.Visualizer, path: str, colour: tuple[float, float, float]) -> None:
    """Unit shaft along +z from 0 to 1 (scaled per frame) and a fixed-size cone head."""
    mat = mg.MeshLambertMaterial(color=_hex(colour))
    shaft = _Y_TO_Z @ _homogeneous(pos=np.array([0.0, 0.5, 0.0]))
    vis[f"{path}/shaft"].set_object(_OffsetMesh(mg.Cylinder(1.0, SHAFT_RADIUS_M), mat, shaft))
    head = _Y_TO_Z @ _homogeneous(pos=np.array([0.0, 0.5 * HEAD_LENGTH_M, 0.0]))
    cone = mg.Cylinder(HEAD_LENGTH_M, radiusTop=0.0, radiusBottom=HEAD_RADIUS_M)
    vis[f"{path}/head"].set_object(_OffsetMesh(cone, mat, head))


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


def legend_lines(scales: dict[str, ArrowScale], clipped: dict[str, bool]) -> list[tuple[str, tuple | None]]:
    """Legend text lines (short: the viewer draws each on a 256 px canvas) and their swatch colours."""
    lines: list[tuple[str, tuple | None]] = [("time: Open Controls > Animations", None)]
    for s in scales.values():
        if s.metres_per_newton > 0:
            lines.append((f"{s.short}: 10 cm = {0.1 / s.metres_per_newton:.3g} N", s.colour))
        if clipped[s.kind]:
            lines.append((f"  clipped at {s.clip_newton:.3g} N ({s.clip_m:.2g} m)", s.colour))
    if any(clipped.values()):
        lines.append(("  (large near singularities)", None))
    lines.append(("slide: red locked, cyan free", FREE_COLOUR))
    lines.append(("yellow collar: slide locked", LOCK_COLOUR))
    lines.append(("magenta: cut joints A1-A3", MARKER_COLOUR))
    return lines


def build_scene(
    vis: meshcat.Visualizer, mech: Mechanism, traj: ViewTrajectory, options: SceneOptions | None = None
) -> SceneInfo:
    """Draw the mechanism and its motion into ``vis`` (a fresh scene) and set the animation.

    ``vis`` is any ``meshcat.Visualizer`` at path ``/meshcat``: connected to a
    :class:`~pus3sp.viewer.server.MeshcatServer`, or recording for an HTML export.
    """
    options = options or SceneOptions()
    model, gm = mech.chain.model, mech.chain.visual_model
    n = len(traj.t)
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

    pts = poses[:, :, :3, 3].reshape(-1, 3)
    lo, hi = pts.min(axis=0) - 0.05, pts.max(axis=0) + 0.05
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    offset = -centre
    for node in ("/meshcat", "/Grid", "/Axes"):
        vis[node].set_transform(_homogeneous(pos=offset))
    view_dir = np.array([1.0, 0.45, 0.35]) / np.linalg.norm([1.0, 0.45, 0.35])
    dist = 1.05 * radius / np.sin(np.radians(0.5 * CAMERA_FOV_DEG))
    cam = dist * view_dir
    vis["/Cameras/default/rotated/<object>"].set_property("position", [cam[0], cam[2], -cam[1]])

    # Slide state: colour of its visuals, a collar on the sleeve while locked.
    slide_names, sleeve, half = _slide_geometries(mech)
    slide_nodes = tuple(f"{VISUALS}/{s}" for s in slide_names)
    vis[SLIDE_LOCK].set_object(
        _OffsetMesh(mg.Cylinder(0.012, 0.022), mg.MeshLambertMaterial(color=_hex(LOCK_COLOUR)), _Y_TO_Z)
    )

    # Force arrows.
    scales = arrow_scales(traj, options) if options.forces else {}
    arrow_nodes: dict[str, str] = {}
    clipped = {kind: False for kind in scales}
    if options.forces:
        for s in traj.forces:
            arrow_nodes[s.key] = f"{FORCES}/{s.key}"
            _arrow_objects(vis, arrow_nodes[s.key], KIND_COLOURS[s.kind])
            mags = np.linalg.norm(s.vector, axis=1)
            clipped[s.kind] |= bool(np.any(mags[np.isfinite(mags)] > scales[s.kind].clip_newton))

    # Cut-joint markers.
    marker_nodes = tuple(f"{MARKERS}/{c.name}" for c in mech.chain.constraints)
    for p in marker_nodes:
        vis[p].set_object(mg.Sphere(0.02), mg.MeshLambertMaterial(color=_hex(MARKER_COLOUR), opacity=0.55))

    # Legend and the configuration label (camera-facing text; coloured swatches).
    right = np.cross(-view_dir, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -view_dir)
    width = 1.1 * radius
    top_left = centre - 1.1 * radius * right + 0.85 * radius * up
    step = 0.075 * radius
    legend_nodes = []
    lines = legend_lines(scales, clipped)
    for j, (text, colour) in enumerate(lines):
        p = f"{LEGEND}/line{j}"
        pos = top_left - j * step * up
        vis[p].set_object(_TextSprite(text, width, font_size=LEGEND_FONT_PX))
        vis[p].set_transform(_homogeneous(pos=pos))
        legend_nodes.append(p)
        if colour is not None:
            vis[f"{p}_swatch"].set_object(mg.Box([0.02, 0.02, 0.02]), mg.MeshBasicMaterial(color=_hex(colour)))
            vis[f"{p}_swatch"].set_transform(_homogeneous(pos=pos - 0.52 * width * right))
    status = top_left - (len(lines) + 0.7) * step * up
    for cfg, text in ((1, "config 1: slide locked"), (2, "config 2: slide free")):
        p = f"{LEGEND}/config{cfg}"
        vis[p].set_object(_TextSprite(text, width, font_size=STATUS_FONT_PX))
        vis[p].set_transform(_homogeneous(pos=status))
        vis[p].set_property("visible", bool(traj.config[0] == cfg))
        legend_nodes.append(p)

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
            frame[SLIDE_LOCK].set_transform(_homogeneous(T[:3, :3], T[:3, 3] + half * T[:3, 2]))
        frame[SLIDE_LOCK].set_property("visible", "boolean", cfg == 1)
        for c in (1, 2):
            frame[f"{LEGEND}/config{c}"].set_property("visible", "boolean", cfg == c)
        for j, p in enumerate(marker_nodes):
            frame[p].set_transform(_homogeneous(pos=cuts[k, j]))
        for s in traj.forces if options.forces else ():
            f = s.vector[k]
            mag = float(np.linalg.norm(f))
            length = float(scales[s.kind].length_m(mag))
            shaft, head_z, head, visible = arrow_geometry(length)
            node = frame[arrow_nodes[s.key]]
            rot = _rotation_z_to(f / mag) if visible else np.eye(3)
            node.set_transform(_homogeneous(rot, s.origin[k] if visible else np.zeros(3)))
            node.set_property("visible", "boolean", visible)
            node["shaft"].set_property("scale", "vector3", [1.0, 1.0, shaft])
            node["head"].set_property("position", "vector3", [0.0, 0.0, head_z])
            node["head"].set_property("scale", "vector3", [head, head, head])
    vis.set_animation(anim, play=True, repetitions=1)

    return SceneInfo(
        visual_nodes=tuple(f"{VISUALS}/{s}" for s in names),
        moving_visuals=tuple(f"{VISUALS}/{s}" for s in moving),
        slide_nodes=slide_nodes,
        arrow_nodes=arrow_nodes,
        marker_nodes=marker_nodes,
        legend_nodes=tuple(legend_nodes),
        scales=scales,
        offset=offset,
        camera_position=cam,
        duration_s=traj.duration_s / options.speed,
        animation=anim,
    )
