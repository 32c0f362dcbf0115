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
are round: 10 cm of arrow is 1, 2 or 5 x 10^k N (:func:`round_up_125`). The legend, the on-screen
time, the configuration and the force status are a fixed HTML overlay (:mod:`pus3sp.viewer.overlay`)
whose data the scene carries (:func:`overlay_data`). Every arrow the page does not draw is counted
with its reason (:class:`HiddenArrows`), in the legend and in :meth:`SceneInfo.arrow_report`.
"""

from __future__ import annotations

import math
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


def _rgb(code: int) -> tuple[float, float, float]:
    """0xRRGGBB as RGB in [0, 1]: 8-bit exact, so the page's hex materials and float colour tracks agree."""
    return ((code >> 16) / 255, ((code >> 8) & 255) / 255, (code & 255) / 255)


#: Every colour of the scene, each meaning one thing (the order of the legend). Arrows: red, purple;
#: the slide's state: amber locked (the middle leg and its collar), cyan free; green the cut joints;
#: steel blue, dark grey and light grey the bodies by role.
PALETTE: dict[str, Swatch] = {
    DRIVING: Swatch(_rgb(0xD91A1A), "Fd1-Fd3: driving forces on the sliders, along z_O"),
    MIDDLE: Swatch(_rgb(0x8C26D9), "F4: force of the middle leg on the platform, at Q"),
    LOCKED: Swatch(_rgb(0xF2B31A), "slide locked (configuration 1): middle leg and collar"),
    FREE: Swatch(_rgb(0x1ABFD9), "slide free (configuration 2): middle leg"),
    CUT: Swatch(_rgb(0x26B340), "cut joints A1-A3 (where the loops are closed)"),
    LINK: Swatch(_rgb(0x7394C7), "moving links: sliders, rods, platform"),
    JOINT: Swatch(_rgb(0x333333), "joints: U-joint crosses, balls A1-A3, centre S"),
    FIXED: Swatch(_rgb(0x9E9EA3), "fixed base: floor, slider guides, post below S"),
}
KIND_COLOURS = {DRIVING: PALETTE[DRIVING].colour, MIDDLE: PALETTE[MIDDLE].colour}
LOCKED_COLOUR = PALETTE[LOCKED].colour  # the slide and its collar in configuration 1
FREE_COLOUR = PALETTE[FREE].colour  # the slide in configuration 2 (free, spring loaded)
MARKER_COLOUR = PALETTE[CUT].colour
LOCK_COLOUR = LOCKED_COLOUR
BACKGROUND = ((0.97, 0.97, 0.97), (0.78, 0.79, 0.82))  # top and bottom of the page's gradient

HEAD_LENGTH_M = 0.03
HEAD_RADIUS_M = 0.012
SHAFT_RADIUS_M = 0.005
MIN_ARROW_M = 1e-4  # shorter arrows are hidden (and counted)
ARROW_UNIT_M = 0.1  # the legend gives the force of 10 cm of arrow
ROUND_STEPS = (1.0, 2.0, 5.0)  # arrow scales: 10 cm = 1, 2 or 5 x 10^k N
CAMERA_FOV_DEG = 75.0  # meshcat's default perspective camera

#: Why a sample has no force to draw, by its singular kind.
NO_FORCE_REASONS = {
    "parallel": "parallel singularity: no finite force exists",
    "indeterminate": "singular over an interval: the motion does not determine the forces",
    "unresolved": "an unclassified sign change of det A between samples",
    "removable": "no force value at a removable singularity",
    "": "no force value",
}
#: Flagged kinds whose samples may still carry (large, near-singular) forces.
FLAGGED_KINDS = ("parallel", "unresolved", "indeterminate")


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
class SceneOptions:
    """Drawing options.

    speed: page seconds per trajectory second is 1 / speed. arrow_length_m: the longest an arrow
    whose force is the ``reference_percentile`` of that kind's magnitudes (regular samples only)
    may be: the scale is the next round one (10 cm = 1, 2 or 5 x 10^k N), so that arrow is between
    0.4 and 1 times this long; arrow_clip_m: longest arrow drawn (forces grow without bound near
    parallel singularities). title: the first line of the legend.
    """

    forces: bool = True
    speed: float = 1.0
    title: str = "pus3sp: 3PUS-S(P)"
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
    """Scale of one kind of arrow: metres of arrow per newton (0: no force to scale by), and the force
    at the clip length. ``from_flagged``: no regular sample had a force of this kind, so the scale was
    set from the flagged ones."""

    kind: str
    label: str
    colour: tuple[float, float, float]
    metres_per_newton: float
    clip_newton: float
    clip_m: float
    from_flagged: bool = False

    @property
    def newton_per_unit(self) -> float:
        """Force [N] of ARROW_UNIT_M (10 cm) of arrow: 1, 2 or 5 x 10^k (inf when unscaled)."""
        return ARROW_UNIT_M / self.metres_per_newton if self.metres_per_newton > 0 else math.inf

    @property
    def min_newton(self) -> float:
        """Smallest force [N] drawn (shorter arrows than MIN_ARROW_M are hidden)."""
        return MIN_ARROW_M / self.metres_per_newton if self.metres_per_newton > 0 else math.inf

    def length_m(self, force_n: np.ndarray | float) -> np.ndarray:
        """Drawn arrow length [m] of force magnitudes [N] (NaN stays NaN)."""
        return np.minimum(np.asarray(force_n) * self.metres_per_newton, self.clip_m)

    def describe(self) -> str:
        """The legend's text of this scale, e.g. ``10 cm = 20 N``."""
        if self.metres_per_newton <= 0:
            return "no force to scale by: arrows hidden"
        text = f"10 cm = {_newtons(self.newton_per_unit)}"
        if self.from_flagged:
            text += " (from flagged samples: none is regular)"
        return text


def _newtons(value: float) -> str:
    return f"{value:.6g} N"


@dataclass(frozen=True)
class HiddenArrows:
    """What the page does not draw, counted in arrow frames (one arrow at one sample), and why.

    no_force: singular kind -> frames whose force is not finite there (no arrow can be drawn);
    too_short: kind of arrow -> frames shorter than MIN_ARROW_M (force below the scale's
    ``min_newton``); flagged: singular kind -> samples flagged near a singularity whose arrows are
    drawn (large, clipped at ``clip_m``). ``forces``: whether force arrows are in the scene at all.
    """

    n_samples: int
    n_arrows: int
    no_force: dict[str, int]
    too_short: dict[str, int]
    flagged: dict[str, int]
    min_newton: dict[str, float]
    clip_m: float
    forces: bool = True

    @property
    def total(self) -> int:
        """Arrow frames hidden (of ``n_arrows * n_samples``)."""
        return sum(self.no_force.values()) + sum(self.too_short.values())

    def lines(self) -> list[str]:
        """The report, one sentence a line (the terminal and the legend say the same)."""
        if not self.forces:
            return ["Force arrows: off (no forces computed or drawn)."]
        if self.n_arrows == 0:
            return ["Force arrows: none (the trajectory carries no forces)."]
        frames = self.n_arrows * self.n_samples
        head = f"Force arrows hidden: {self.total} of {frames} ({self.n_arrows} arrows x {self.n_samples} samples)"
        out = [head + ("." if self.total == 0 else ":")]
        for kind, n in self.no_force.items():
            if n:
                out.append(
                    f"  {n} where no force exists or is determined ({kind or 'unflagged'}: "
                    f"{NO_FORCE_REASONS.get(kind, NO_FORCE_REASONS[''])})."
                )
        for kind, n in self.too_short.items():
            if n:
                out.append(
                    f"  {n} shorter than {MIN_ARROW_M * 1e3:g} mm ({_LABELS[kind][1]} below "
                    f"{self.min_newton[kind]:.3g} N)."
                )
        for kind, n in self.flagged.items():
            if n:
                out.append(
                    f"Drawn but flagged: {n} of {self.n_samples} samples near a {kind} singularity "
                    f"(forces grow without bound there; arrows clipped at {self.clip_m * 100:g} cm)."
                )
        return out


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


_LABELS = {
    DRIVING: ("driving forces Fd1-Fd3 on the sliders, along z_O", "Fd1-Fd3"),
    MIDDLE: ("force F4 of the middle leg on the platform, at Q", "F4"),
}


def round_up_125(x: float) -> float:
    """The smallest number of the form {1, 2, 5} x 10^k that is >= x (x > 0 and finite) [same unit]."""
    if not (math.isfinite(x) and x > 0):
        raise InputError(f"cannot round {x!r}: need a positive finite number")
    k = math.floor(math.log10(x))
    for e in (k - 1, k, k + 1):
        for m in ROUND_STEPS:
            v = float(f"{m:g}e{e}")  # the exact decimal: 5e-2, not 5 * 10.0**-2
            if v >= x * (1 - 1e-12):
                return v
    raise AssertionError("unreachable: 1e(k+1) > x")


def arrow_scales(traj: ViewTrajectory, options: SceneOptions) -> dict[str, ArrowScale]:
    """One round scale per kind of force, from the magnitudes at regular (non-singular) samples.

    10 cm of arrow is the smallest 1, 2 or 5 x 10^k N such that the ``reference_percentile`` force is
    at most ``arrow_length_m`` long. If no regular sample has a force of a kind, its flagged samples
    set the scale (``from_flagged``).
    """
    out = {}
    regular = traj.singular == ""
    for kind in (DRIVING, MIDDLE):
        mags = [np.linalg.norm(s.vector, axis=1) for s in traj.forces if s.kind == kind]
        if not mags:
            continue
        m = np.concatenate([v[regular] for v in mags])
        m = m[np.isfinite(m)]
        from_flagged = not np.any(m > 0)
        if from_flagged:
            m = np.concatenate(mags)
            m = m[np.isfinite(m)]
        ref = float(np.percentile(m, options.reference_percentile)) if m.size else 0.0
        if ref > 0:
            mpn = ARROW_UNIT_M / round_up_125(ref * ARROW_UNIT_M / options.arrow_length_m)
            clip_n = options.arrow_clip_m / mpn
        else:
            mpn, clip_n = 0.0, math.inf
        out[kind] = ArrowScale(
            kind, _LABELS[kind][0], KIND_COLOURS[kind], mpn, clip_n, options.arrow_clip_m, from_flagged and ref > 0
        )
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


def _css(rgb: tuple[float, ...]) -> str:
    return f"#{_hex(rgb):06x}"


def _time_decimals(t: np.ndarray) -> int:
    """Decimals of the on-screen time: one more than the sample spacing needs (2 to 6)."""
    steps = np.diff(t)
    steps = steps[steps > 0]
    if not steps.size:
        return 3
    return int(np.clip(math.ceil(-math.log10(float(steps.min())) - 1e-9) + 1, 2, 6))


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
    entries = []
    for kind, sc in scales.items():
        text = f"{PALETTE[kind].meaning}: {sc.describe()}"
        if clipped.get(kind):
            text += f"; clipped at {sc.clip_m * 100:g} cm = {_newtons(sc.clip_newton)}"
        entries.append({"role": kind, "colour": _css(PALETTE[kind].colour), "text": text})
    for role in (LOCKED, FREE, CUT, LINK, JOINT, FIXED):
        entries.append({"role": role, "colour": _css(PALETTE[role].colour), "text": PALETTE[role].meaning})
    notes = [
        *hidden.lines(),
        "Play, pause and scrub: Open Controls > Animations (top right). Click the title to fold this legend.",
    ]
    return {
        "title": options.title,
        "t": [float(x) for x in traj.t],
        "t0": float(traj.t[0]),
        "speed": float(options.speed),
        "decimals": _time_decimals(traj.t),
        "config": [int(c) for c in traj.config],
        "config_text": {"1": "configuration 1: slide locked", "2": "configuration 2: slide free"},
        "config_colour": {"1": _css(LOCKED_COLOUR), "2": _css(FREE_COLOUR)},
        "status": [int(x) for x in status],
        "status_text": list(status_text),
        "entries": entries,
        "notes": notes,
    }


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

    pts = poses[:, :, :3, 3].reshape(-1, 3)
    lo, hi = pts.min(axis=0) - 0.05, pts.max(axis=0) + 0.05
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    offset = -centre
    vis["/meshcat"].set_transform(_homogeneous(pos=offset))
    # meshcat's grid (in its world's z = 0 plane, mid-height here) and axes (red/green/blue, which
    # would give red a second meaning) are hidden; if shown from the controls they sit at {O}'s floor.
    vis["/Grid"].set_transform(_homogeneous(pos=offset + np.array([0.0, 0.0, -0.02])) @ _Y_TO_Z)
    vis["/Axes"].set_transform(_homogeneous(pos=offset))
    for node in ("/Grid", "/Axes"):
        vis[node].set_property("visible", False)
    vis["/Background"].set_property("top_color", list(BACKGROUND[0]))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND[1]))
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

    # Force arrows: the drawn length (NaN where there is no force) and visibility of every frame.
    draw = options.forces and bool(traj.forces)
    scales = arrow_scales(traj, options) if draw else {}
    arrow_nodes: dict[str, str] = {}
    lengths: dict[str, np.ndarray] = {}
    for s in traj.forces if draw else ():
        arrow_nodes[s.key] = f"{FORCES}/{s.key}"
        _arrow_objects(vis, arrow_nodes[s.key], KIND_COLOURS[s.kind])
        lengths[s.key] = np.asarray(scales[s.kind].length_m(np.linalg.norm(s.vector, axis=1)), dtype=float)
    hidden, status, status_text, clipped = _count_hidden(traj, options, scales, lengths, draw)

    # Cut-joint markers.
    marker_nodes = tuple(f"{MARKERS}/{c.name}" for c in mech.chain.constraints)
    for p in marker_nodes:
        vis[p].set_object(mg.Sphere(0.02), mg.MeshLambertMaterial(color=_hex(MARKER_COLOUR), opacity=0.55))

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
            frame[SLIDE_LOCK].set_transform(_homogeneous(T[:3, :3], T[:3, 3] + half * T[:3, 2]))
        frame[SLIDE_LOCK].set_property("visible", "boolean", cfg == 1)
        for j, p in enumerate(marker_nodes):
            frame[p].set_transform(_homogeneous(pos=cuts[k, j]))
        for s in traj.forces if draw else ():
            f = s.vector[k]
            shaft, head_z, head, visible = arrow_geometry(float(lengths[s.key][k]))
            node = frame[arrow_nodes[s.key]]
            rot = _rotation_z_to(f / np.linalg.norm(f)) if visible else np.eye(3)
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
        scales=scales,
        hidden=hidden,
        colours=colours,
        overlay=overlay,
        offset=offset,
        camera_position=cam,
        duration_s=traj.duration_s / options.speed,
        animation=anim,
    )


def _count_hidden(
    traj: ViewTrajectory,
    options: SceneOptions,
    scales: dict[str, ArrowScale],
    lengths: dict[str, np.ndarray],
    draw: bool,
) -> tuple[HiddenArrows, np.ndarray, list[str], dict[str, bool]]:
    """The hidden-arrows count, each sample's status code and texts, and which kinds were clipped,
    from the drawn lengths [m] of every arrow (NaN: no force) exactly as :func:`arrow_geometry` decides."""
    n = len(traj.t)
    no_force: dict[str, int] = {}
    too_short: dict[str, int] = {}
    flagged: dict[str, int] = {}
    clipped = dict.fromkeys(scales, False)
    status, status_text = np.zeros(n, dtype=int), [""]
    if draw:
        kinds = {s.key: s.kind for s in traj.forces}
        none = np.zeros(n, dtype=bool)
        shown = np.zeros(n, dtype=bool)
        for key, length in lengths.items():
            finite = np.isfinite(length)
            visible = finite & (length >= MIN_ARROW_M)
            none |= ~finite
            shown |= visible
            for kind in np.unique(traj.singular[~finite]):
                no_force[str(kind)] = no_force.get(str(kind), 0) + int(np.sum(~finite & (traj.singular == kind)))
            short = int(np.sum(finite & ~visible))
            if short:
                too_short[kinds[key]] = too_short.get(kinds[key], 0) + short
            mags = np.linalg.norm(next(s.vector for s in traj.forces if s.key == key), axis=1)
            clipped[kinds[key]] |= bool(np.any(mags[np.isfinite(mags)] > scales[kinds[key]].clip_newton))
        for kind in FLAGGED_KINDS:
            at = (traj.singular == kind) & shown
            if at.any():
                flagged[kind] = int(at.sum())
                status_text.append(
                    f"Forces flagged here: near a {kind} singularity (they grow without bound; arrows clipped)."
                )
                status[at] = len(status_text) - 1
        for kind in np.unique(traj.singular[none]):
            at = none & (traj.singular == kind)
            reason = NO_FORCE_REASONS.get(str(kind), NO_FORCE_REASONS[""])
            status_text.append(f"No force arrow here: {reason}.")
            status[at] = len(status_text) - 1
    hidden = HiddenArrows(
        n_samples=n,
        n_arrows=len(lengths),
        no_force=no_force,
        too_short=too_short,
        flagged=flagged,
        min_newton={kind: sc.min_newton for kind, sc in scales.items()},
        clip_m=options.arrow_clip_m,
        forces=options.forces,
    )
    return hidden, status, status_text, clipped
