"""What every pus3sp viewer page shares: force arrows on round scales, the hidden-arrow report, the overlay.

Both the 3PUS-S(P) scene (:mod:`pus3sp.viewer.scene`) and any closed chain's
(:mod:`pus3sp.viewer.generic`) draw their forces with these pieces:

* a force (or moment) is a :class:`ForceSeries`: its point of application and its vector at every
  sample, in one frame (the page's world) [m, N or N m]; NaN where the sample has no force;
* every *kind* of arrow (:class:`ArrowKind`: colour, meaning, unit) has one round scale
  (:func:`arrow_scales`): 10 cm of arrow is 1, 2 or 5 x 10^k of the kind's unit
  (:func:`round_up_125`), chosen from the ``reference_percentile`` of its magnitudes at regular samples;
* an arrow is a shaft scaled per frame and a fixed-size cone (:func:`arrow_objects`,
  :func:`arrow_geometry`, :func:`key_arrow`); a moment's arrow has a second cone (the double-headed
  moment vector, right-hand rule);
* every arrow frame the page does not draw is counted with its reason (:class:`HiddenArrows`,
  :func:`count_hidden`) and each sample gets a status text for the overlay's status line;
* :func:`frame_scene` centres the scene, hides meshcat's grid and axes (their red, green and blue would
  give the palette's colours a second meaning) and points the camera;
* :func:`overlay_payload` is the HTML overlay's data (:mod:`pus3sp.viewer.overlay`): title, time
  display, status line, legend and notes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

from pus3sp.errors import InputError

HEAD_LENGTH_M = 0.03
HEAD_RADIUS_M = 0.012
SHAFT_RADIUS_M = 0.005
MIN_ARROW_M = 1e-4  # shorter arrows are hidden (and counted)
ARROW_UNIT_M = 0.1  # the legend gives the force of 10 cm of arrow
ROUND_STEPS = (1.0, 2.0, 5.0)  # arrow scales: 10 cm = 1, 2 or 5 x 10^k N (or N m)
CAMERA_FOV_DEG = 75.0  # meshcat's default perspective camera
BACKGROUND = ((0.97, 0.97, 0.97), (0.78, 0.79, 0.82))  # top and bottom of the page's gradient
SECOND_HEAD_GAP = 0.6  # a moment arrow's second cone sits this many head lengths behind the first

#: Why a sample has no force to draw, by its singular kind.
NO_FORCE_REASONS = {
    "parallel": "parallel singularity: no finite force exists",
    "indeterminate": "singular over an interval: the motion does not determine the forces",
    "unresolved": "an unclassified sign change of det A between samples",
    "removable": "no force value at a removable singularity",
    "unbalanced": "the actuators cannot balance the motion here: no force satisfies the balance",
    "": "no force value",
}
#: Flagged kinds whose samples may still carry (large, near-singular) forces: the 3PUS-S(P) page's; a closed
#: chain's page adds "removable" (the engine gives the force's continuous limit there). What the status line
#: and the report say of each is below.
FLAGGED_KINDS = ("parallel", "unresolved", "indeterminate")
_GROWING = "forces grow without bound there"
FLAGGED_NOTES = {
    "parallel": _GROWING,
    "unresolved": _GROWING,
    "indeterminate": _GROWING,
    "removable": "the force drawn is its continuous limit",
}
FLAGGED_STATUS = {
    "parallel": "they grow without bound; arrows clipped",
    "unresolved": "they grow without bound; arrows clipped",
    "indeterminate": "they grow without bound; arrows clipped",
    "removable": "the force drawn is its continuous limit",
}
PLAY_NOTE = "Play, pause and scrub: Open Controls > Animations (top right). Click the title to fold this legend."


def rgb(code: int) -> tuple[float, float, float]:
    """0xRRGGBB as RGB in [0, 1]: 8-bit exact, so the page's hex materials and float colour tracks agree."""
    return ((code >> 16) / 255, ((code >> 8) & 255) / 255, (code & 255) / 255)


def hex_colour(colour: tuple[float, ...]) -> int:
    """RGB in [0, 1] as 0xRRGGBB."""
    r, g, b = (round(255 * c) for c in colour[:3])
    return (r << 16) | (g << 8) | b


def css(colour: tuple[float, ...]) -> str:
    """RGB in [0, 1] as a CSS ``#rrggbb``."""
    return f"#{hex_colour(colour):06x}"


@dataclass(frozen=True)
class ArrowKind:
    """One kind of arrow of a page: its colour (RGB in [0, 1]), its legend text, the label of its scale,
    a short label (the hidden-arrow report), its unit ("N" or "N m") and whether it is a moment
    (drawn with two heads, along the moment vector: right-hand rule)."""

    colour: tuple[float, float, float]
    meaning: str
    label: str
    short: str
    unit: str = "N"
    moment: bool = False


@dataclass(frozen=True)
class ForceSeries:
    """One force drawn as an arrow: applied at ``origin`` (N, 3) [m], ``vector`` (N, 3) [N, or N m for a
    moment kind], both in the page's world frame; NaN where the sample has no force."""

    key: str
    label: str
    kind: str
    origin: np.ndarray
    vector: np.ndarray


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


def _amount(value: float, unit: str) -> str:
    return f"{value:.6g} {unit}"


@dataclass(frozen=True)
class ArrowScale:
    """Scale of one kind of arrow: metres of arrow per newton (per N m for a moment; 0: no force to scale
    by), and the force at the clip length. ``from_flagged``: no regular sample had a force of this kind,
    so the scale was set from the flagged ones."""

    kind: str
    label: str
    colour: tuple[float, float, float]
    metres_per_newton: float
    clip_newton: float
    clip_m: float
    from_flagged: bool = False
    unit: str = "N"

    @property
    def newton_per_unit(self) -> float:
        """Force [N or N m] of ARROW_UNIT_M (10 cm) of arrow: 1, 2 or 5 x 10^k (inf when unscaled)."""
        return ARROW_UNIT_M / self.metres_per_newton if self.metres_per_newton > 0 else math.inf

    @property
    def min_newton(self) -> float:
        """Smallest force [N or N m] drawn (shorter arrows than MIN_ARROW_M are hidden)."""
        return MIN_ARROW_M / self.metres_per_newton if self.metres_per_newton > 0 else math.inf

    def length_m(self, force_n: np.ndarray | float) -> np.ndarray:
        """Drawn arrow length [m] of force magnitudes [N or N m] (NaN stays NaN)."""
        return np.minimum(np.asarray(force_n) * self.metres_per_newton, self.clip_m)

    def describe(self) -> str:
        """The legend's text of this scale, e.g. ``10 cm = 20 N``."""
        if self.metres_per_newton <= 0:
            return "no force to scale by: arrows hidden"
        text = f"10 cm = {_amount(self.newton_per_unit, self.unit)}"
        if self.from_flagged:
            text += " (from flagged samples: none is regular)"
        return text


@dataclass(frozen=True)
class HiddenArrows:
    """What the page does not draw, counted in arrow frames (one arrow at one sample), and why.

    no_force: singular kind -> frames whose force is not finite there (no arrow can be drawn);
    too_short: kind of arrow -> frames shorter than MIN_ARROW_M (force below the scale's
    ``min_newton``); flagged: singular kind -> samples flagged near a singularity whose arrows are
    drawn (large, clipped at ``clip_m``). ``forces``: whether force arrows are in the scene at all.
    labels, units: kind of arrow -> its short label and unit (default the kind's name, N).
    """

    n_samples: int
    n_arrows: int
    no_force: dict[str, int]
    too_short: dict[str, int]
    flagged: dict[str, int]
    min_newton: dict[str, float]
    clip_m: float
    forces: bool = True
    labels: dict[str, str] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)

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
                    f"  {n} shorter than {MIN_ARROW_M * 1e3:g} mm ({self.labels.get(kind, kind)} below "
                    f"{self.min_newton[kind]:.3g} {self.units.get(kind, 'N')})."
                )
        for kind, n in self.flagged.items():
            if n:
                out.append(
                    f"Drawn but flagged: {n} of {self.n_samples} samples near a {kind} singularity "
                    f"({FLAGGED_NOTES.get(kind, _GROWING)}; arrows clipped at {self.clip_m * 100:g} cm)."
                )
        return out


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


def arrow_scales(
    singular: np.ndarray, forces: Sequence[ForceSeries], kinds: Mapping[str, ArrowKind], options: SceneOptions
) -> dict[str, ArrowScale]:
    """One round scale per kind of force (in the order of ``kinds``), from the magnitudes at regular
    (``singular == ''``) samples.

    10 cm of arrow is the smallest 1, 2 or 5 x 10^k N (N m) such that the ``reference_percentile`` force is
    at most ``arrow_length_m`` long. If no regular sample has a force of a kind, its flagged samples
    set the scale (``from_flagged``).
    """
    out = {}
    regular = singular == ""
    for kind, spec in kinds.items():
        mags = [np.linalg.norm(s.vector, axis=1) for s in forces if s.kind == kind]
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
            kind, spec.label, spec.colour, mpn, clip_n, options.arrow_clip_m, from_flagged and ref > 0, spec.unit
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


def rotation_z_to(u: np.ndarray) -> np.ndarray:
    """A rotation taking +z to the unit vector u."""
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), u).toRotationMatrix()


def homogeneous(rot: np.ndarray | None = None, pos: np.ndarray | None = None) -> np.ndarray:
    """The 4x4 transform of a rotation (default identity) and a translation (default zero)."""
    T = np.eye(4)
    if rot is not None:
        T[:3, :3] = rot
    if pos is not None:
        T[:3, 3] = pos
    return T


class OffsetMesh(mg.Mesh):
    """A mesh whose geometry carries an extra intrinsic transform (meshcat cylinders lie along y)."""

    def __init__(self, geometry: mg.Geometry, material: mg.Material, matrix: np.ndarray) -> None:
        super().__init__(geometry, material)
        self.matrix = matrix

    def lower(self) -> dict:
        data = super().lower()
        data["object"]["matrix"] = list(self.matrix.T.flatten())
        return data


Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])  # Rx(+90 deg): y -> z


def arrow_objects(vis: meshcat.Visualizer, path: str, colour: tuple[float, float, float], moment: bool = False) -> None:
    """Unit shaft along +z from 0 to 1 (scaled per frame) and a fixed-size cone head (``head``); a moment's
    arrow has a second cone (``head2``) behind the first."""
    mat = mg.MeshLambertMaterial(color=hex_colour(colour))
    shaft = Y_TO_Z @ homogeneous(pos=np.array([0.0, 0.5, 0.0]))
    vis[f"{path}/shaft"].set_object(OffsetMesh(mg.Cylinder(1.0, SHAFT_RADIUS_M), mat, shaft))
    head = Y_TO_Z @ homogeneous(pos=np.array([0.0, 0.5 * HEAD_LENGTH_M, 0.0]))
    for part in ("head", "head2") if moment else ("head",):
        cone = mg.Cylinder(HEAD_LENGTH_M, radiusTop=0.0, radiusBottom=HEAD_RADIUS_M)
        vis[f"{path}/{part}"].set_object(OffsetMesh(cone, mat, head))


def key_arrow(frame: Any, vector: np.ndarray, origin: np.ndarray, length_m: float, moment: bool = False) -> bool:
    """Key one arrow (``frame``: its node in an animation frame) drawn ``length_m`` long from ``origin``
    along ``vector`` (3,); hidden where :func:`arrow_geometry` hides it. Returns whether it is visible."""
    shaft, head_z, head, visible = arrow_geometry(float(length_m))
    rot = rotation_z_to(vector / np.linalg.norm(vector)) if visible else np.eye(3)
    frame.set_transform(homogeneous(rot, origin if visible else np.zeros(3)))
    frame.set_property("visible", "boolean", visible)
    frame["shaft"].set_property("scale", "vector3", [1.0, 1.0, shaft])
    frame["head"].set_property("position", "vector3", [0.0, 0.0, head_z])
    frame["head"].set_property("scale", "vector3", [head, head, head])
    if moment:
        behind = max(head_z - SECOND_HEAD_GAP * HEAD_LENGTH_M * head, 0.0)
        frame["head2"].set_property("position", "vector3", [0.0, 0.0, behind])
        frame["head2"].set_property("scale", "vector3", [head, head, head])
    return visible


def count_hidden(
    singular: np.ndarray,
    forces: Sequence[ForceSeries],
    kinds: Mapping[str, ArrowKind],
    options: SceneOptions,
    scales: dict[str, ArrowScale],
    lengths: dict[str, np.ndarray],
    draw: bool,
    flagged_kinds: Sequence[str] = FLAGGED_KINDS,
) -> tuple[HiddenArrows, np.ndarray, list[str], dict[str, bool]]:
    """The hidden-arrows count, each sample's status code and texts, and which kinds were clipped,
    from the drawn lengths [m] of every arrow (NaN: no force) exactly as :func:`arrow_geometry` decides.
    Samples of ``flagged_kinds`` whose arrows are drawn are counted as drawn but flagged."""
    n = len(singular)
    no_force: dict[str, int] = {}
    too_short: dict[str, int] = {}
    flagged: dict[str, int] = {}
    clipped = dict.fromkeys(scales, False)
    status, status_text = np.zeros(n, dtype=int), [""]
    if draw:
        kind_of = {s.key: s.kind for s in forces}
        none = np.zeros(n, dtype=bool)
        shown = np.zeros(n, dtype=bool)
        for key, length in lengths.items():
            finite = np.isfinite(length)
            visible = finite & (length >= MIN_ARROW_M)
            none |= ~finite
            shown |= visible
            for kind in np.unique(singular[~finite]):
                no_force[str(kind)] = no_force.get(str(kind), 0) + int(np.sum(~finite & (singular == kind)))
            short = int(np.sum(finite & ~visible))
            if short:
                too_short[kind_of[key]] = too_short.get(kind_of[key], 0) + short
            mags = np.linalg.norm(next(s.vector for s in forces if s.key == key), axis=1)
            clipped[kind_of[key]] |= bool(np.any(mags[np.isfinite(mags)] > scales[kind_of[key]].clip_newton))
        for kind in flagged_kinds:
            at = (singular == kind) & shown
            if at.any():
                flagged[kind] = int(at.sum())
                status_text.append(f"Forces flagged here: near a {kind} singularity ({FLAGGED_STATUS[kind]}).")
                status[at] = len(status_text) - 1
        for kind in np.unique(singular[none]):
            at = none & (singular == kind)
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
        labels={kind: spec.short for kind, spec in kinds.items()},
        units={kind: spec.unit for kind, spec in kinds.items()},
    )
    return hidden, status, status_text, clipped


def arrow_legend(
    scales: dict[str, ArrowScale], clipped: dict[str, bool], kinds: Mapping[str, ArrowKind]
) -> list[dict[str, str]]:
    """The legend's entries of the arrows drawn, ``{"role", "colour", "text"}``: meaning and scale."""
    entries = []
    for kind, sc in scales.items():
        text = f"{kinds[kind].meaning}: {sc.describe()}"
        if clipped.get(kind):
            text += f"; clipped at {sc.clip_m * 100:g} cm = {_amount(sc.clip_newton, sc.unit)}"
        entries.append({"role": kind, "colour": css(kinds[kind].colour), "text": text})
    return entries


def time_decimals(t: np.ndarray) -> int:
    """Decimals of the on-screen time: one more than the sample spacing needs (2 to 6)."""
    steps = np.diff(t)
    steps = steps[steps > 0]
    if not steps.size:
        return 3
    return int(np.clip(math.ceil(-math.log10(float(steps.min())) - 1e-9) + 1, 2, 6))


def overlay_payload(
    title: str,
    t: np.ndarray,
    speed: float,
    entries: list[dict[str, str]],
    notes: list[str],
    status: np.ndarray,
    status_text: list[str],
    config: np.ndarray | None = None,
    config_text: dict[str, str] | None = None,
    config_colour: dict[str, str] | None = None,
) -> dict:
    """The HTML overlay's data (:mod:`pus3sp.viewer.overlay`), msgpack-able.

    Keys: title; t (N,) sample times [s], t0 [s], speed, decimals (of the time display); config (N,)
    a configuration number per sample (empty: the page has no configuration line) with config_text /
    config_colour (its text, CSS colour); status (N,) index into status_text (what is special about a
    sample's forces, '' for nothing); entries: the legend, ``{"role", "colour", "text"}``; notes: the
    hidden-arrows report and how to play the animation (``PLAY_NOTE`` is appended).
    """
    return {
        "title": title,
        "t": [float(x) for x in t],
        "t0": float(t[0]),
        "speed": float(speed),
        "decimals": time_decimals(t),
        "config": [] if config is None else [int(c) for c in config],
        "config_text": dict(config_text or {}),
        "config_colour": dict(config_colour or {}),
        "status": [int(x) for x in status],
        "status_text": list(status_text),
        "entries": entries,
        "notes": [*notes, PLAY_NOTE],
    }


def frame_scene(
    vis: meshcat.Visualizer, points: np.ndarray, view_dir: np.ndarray, floor_z: float = 0.0
) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre the scene on the box around ``points`` (M, 3) [m, world] (plus 5 cm), hide meshcat's grid and
    axes, set the background and put the camera along ``view_dir`` (world) at a distance that fits the
    box in its field of view. Returns (offset, camera position, radius): the ``/meshcat`` node is
    translated by ``offset``, so positions below it are world positions; the camera is in meshcat's frame
    (z up); radius [m] is half the box's diagonal.

    The grid (in meshcat's z = 0 plane, mid-height here) and axes (red, green, blue, which would give the
    palette's colours a second meaning) are hidden; if shown from the controls they sit at the world's
    ``floor_z`` and origin."""
    lo, hi = points.min(axis=0) - 0.05, points.max(axis=0) + 0.05
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    offset = -centre
    vis["/meshcat"].set_transform(homogeneous(pos=offset))
    vis["/Grid"].set_transform(homogeneous(pos=offset + np.array([0.0, 0.0, floor_z])) @ Y_TO_Z)
    vis["/Axes"].set_transform(homogeneous(pos=offset))
    for node in ("/Grid", "/Axes"):
        vis[node].set_property("visible", False)
    vis["/Background"].set_property("top_color", list(BACKGROUND[0]))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND[1]))
    u = np.asarray(view_dir, dtype=float) / np.linalg.norm(view_dir)
    cam = 1.05 * radius / np.sin(np.radians(0.5 * CAMERA_FOV_DEG)) * u
    vis["/Cameras/default/rotated/<object>"].set_property("position", [cam[0], cam[2], -cam[1]])
    return offset, cam, radius
