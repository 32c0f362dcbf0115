"""Parameters of the 3PUS-S(P) mechanism and of the paper's case study.

Everything is SI (m, kg, kg m^2, N, N/m, s). Defaults are the paper's prototype
(Chang, Liu, Jin 2014, section 3); values the paper does not give are marked.
Frames: {O} base frame (z_O up), {Q} platform frame (u, v, w); see docs/model.md.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pus3sp.errors import ParameterError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib


#: Largest accepted magnitude of each parameter, with its unit (beyond, the force computation overflows).
LIMITS: dict[str, tuple[float, str]] = {
    "a": (100.0, "m"),
    "b": (100.0, "m"),
    "l1": (100.0, "m"),
    "l0": (100.0, "m"),
    "d0": (100.0, "m"),
    "m": (1e6, "kg"),
    "m_d": (1e6, "kg"),
    "m_rod": (1e6, "kg"),
    "g": (1e3, "m/s^2"),
    "K": (1e10, "N/m"),
    "F_pre": (1e15, "N"),
    "F_max": (1e15, "N"),
    "beta": (math.pi, "rad"),
}
INERTIA_LIMIT = 1e6  # kg m^2


def _default_inertia() -> tuple[tuple[float, float, float], ...]:
    return ((0.01, 0.0, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, 0.02))


@dataclass(frozen=True)
class MechanismParams:
    """Geometry, inertia and spring data of the mechanism.

    Attributes:
        a: circumradius of the moving platform (Q to A_i) [m].
        b: circumradius of the base (O to B_i) [m].
        l1: length of the rods U_i A_i [m].
        l0: height of the fixed centre S of the middle spherical joint above O [m].
        d0: locked length S to Q of the middle slide (configuration 1) [m].
        m: platform mass, centre of mass at Q [kg].
        inertia: platform inertia about its centre of mass, in {Q} [kg m^2], 3x3 nested tuple.
        m_d: mass of each actuated slider [kg].
        m_rod: mass of each rod, uniform thin rod [kg] (paper: 0, two-force members).
        g: gravitational acceleration, acting along -z_O [m/s^2] (paper: not given).
        K: stiffness of the middle-leg spring [N/m].
        F_pre: spring preload at d = d0 [N]; the slide unlocks when the required locking force exceeds it.
        F_max: end-stop force [N] (paper: not given; 120 N keeps the case study off the stop).
        beta: twist of the platform's attachment triangle against the base's, about w [rad]: A_i sits at
            azimuth sigma_i + beta in {Q} (paper: 0, radial legs at the home pose).

    Every value is checked: finite, of the right sign, and within :data:`LIMITS` (larger values would
    overflow the force computation); the rods must reach the home pose.
    """

    a: float = 0.2
    b: float = 0.25
    l1: float = 0.28
    l0: float = 0.55
    d0: float = 0.15
    m: float = 2.0
    inertia: tuple[tuple[float, float, float], ...] = field(default_factory=_default_inertia)
    m_d: float = 0.5
    m_rod: float = 0.0
    g: float = 9.81
    K: float = 600.0
    F_pre: float = 40.0
    F_max: float = 120.0
    beta: float = 0.0

    def __post_init__(self) -> None:
        inertia = _as_matrix3("inertia", self.inertia)
        object.__setattr__(self, "inertia", tuple(tuple(float(x) for x in row) for row in inertia))
        for name in ("a", "b", "l1", "l0", "d0", "m", "m_d", "K"):
            _require_positive(name, getattr(self, name))
        for name in ("m_rod", "g", "F_pre"):
            _require_nonnegative(name, getattr(self, name))
        _require_finite("F_max", self.F_max)
        _require_finite("beta", self.beta)
        for name, (limit, unit) in LIMITS.items():
            value = getattr(self, name)
            if abs(value) > limit:
                raise ParameterError(
                    f"{name} = {value!r} {unit} is out of range: |{name}| must be at most "
                    f"{limit:g} {unit} (larger values overflow the force computation)"
                )
        if np.max(np.abs(inertia)) > INERTIA_LIMIT:
            raise ParameterError(
                f"inertia = {inertia.tolist()} is out of range: entries must be at most {INERTIA_LIMIT:g} kg m^2"
            )
        if self.F_max <= self.F_pre:
            raise ParameterError(
                f"F_max = {self.F_max!r} N must exceed the preload F_pre = {self.F_pre!r} N "
                "(the end stop lies beyond the unlock force)"
            )
        if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-15):
            raise ParameterError(f"inertia = {inertia.tolist()} is not symmetric")
        eig = np.linalg.eigvalsh(inertia)
        if eig.min() <= 0.0:
            raise ParameterError(f"inertia = {inertia.tolist()} is not positive definite (eigenvalues {eig.tolist()})")
        if eig.max() > eig.sum() - eig.max() + 1e-12 * eig.max():
            raise ParameterError(
                f"inertia = {inertia.tolist()} violates the triangle inequality of principal moments "
                f"{eig.tolist()}: no rigid body has it"
            )
        reach = self.l1 - self.home_horizontal_distance
        if reach <= 1e-9 * self.l1:
            raise ParameterError(
                f"l1 = {self.l1:.6g} m cannot reach the home pose: the rods must be longer than the horizontal "
                f"distance {self.home_horizontal_distance:.6g} m from B_i to A_i (|a - b| with beta = 0)"
                + (f", short by {-reach:.6g} m" if reach < 0 else "; equal lengths leave the rods horizontal")
            )

    @property
    def inertia_matrix(self) -> np.ndarray:
        """Platform inertia about Q in {Q}, shape (3, 3) [kg m^2]."""
        return np.array(self.inertia, dtype=float)

    @property
    def home_horizontal_distance(self) -> float:
        """Horizontal distance from B_i to A_i at the home pose R = I [m]: |a e^(i beta) - b|."""
        return math.hypot(self.a * math.cos(self.beta) - self.b, self.a * math.sin(self.beta))

    @property
    def home_rod_height(self) -> float:
        """Vertical extent of a rod at the home pose R = I, d = d0 [m]."""
        return math.sqrt(
            self.l1**2 - (self.a * math.cos(self.beta) - self.b) ** 2 - (self.a * math.sin(self.beta)) ** 2
        )

    @property
    def p_home(self) -> float:
        """Slider height p_i at the home pose (all three equal) [m]."""
        return self.l0 + self.d0 - self.home_rod_height


@dataclass(frozen=True)
class CaseStudy:
    """The paper's prescribed platform motion (section 3).

    phi1 = A1 sin(pi t), phi2 = A2 sin(2 pi t), phi3 = A3 sin(2 pi t) (Z-Y-Z Euler angles, rad);
    configuration 1 (d = d0) for t < t_switch, configuration 2 with
    d = d0 - depth sin^2(pi (t - t_switch)) for t >= t_switch.
    """

    A1: float = math.pi / 6
    A2: float = math.pi / 6
    A3: float = math.pi / 8
    t_switch: float = 2.0
    t_end: float = 4.0
    depth: float = 0.12
    dt: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("A1", "A2", "A3", "t_switch", "t_end", "depth"):
            _require_finite(name, getattr(self, name))
        _require_positive("dt", self.dt)
        if self.t_switch < self.dt:
            raise ParameterError(
                f"t_switch = {self.t_switch} s must be at least one sample (dt = {self.dt} s) "
                "after t = 0: the case study runs configuration 1, then configuration 2"
            )
        if not self.t_end > self.t_switch:
            raise ParameterError(f"t_end = {self.t_end} s must be after t_switch = {self.t_switch} s")
        if self.dt > self.t_end:
            raise ParameterError(f"dt = {self.dt} s is longer than the whole run t_end = {self.t_end} s")


@dataclass(frozen=True)
class RunConfig:
    """A complete run configuration: the mechanism and the case study."""

    mechanism: MechanismParams = field(default_factory=MechanismParams)
    case_study: CaseStudy = field(default_factory=CaseStudy)


_SECTIONS: dict[str, type] = {"mechanism": MechanismParams, "case_study": CaseStudy}


def config_from_dict(data: dict[str, Any], source: str = "<dict>") -> RunConfig:
    """Build a RunConfig from nested mappings ``{"mechanism": {...}, "case_study": {...}}``.

    Raises:
        ParameterError: naming the unknown section or key (and the valid ones), a wrong type, or a
            non-physical value.
    """
    unknown = sorted(set(data) - set(_SECTIONS))
    if unknown:
        raise ParameterError(f"{source}: unknown section(s) {unknown}; valid sections are {sorted(_SECTIONS)}")
    parts = {}
    for section, cls in _SECTIONS.items():
        values = data.get(section, {})
        if not isinstance(values, dict):
            raise ParameterError(f"{source}: [{section}] must be a table, got {type(values).__name__}")
        parts[section] = _build(cls, values, f"{source} [{section}]")
    return RunConfig(**parts)


def load_config(path: str | Path) -> RunConfig:
    """Read a TOML configuration file; missing keys keep the paper's defaults."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(
            f"config file {str(path)!r} is not UTF-8 text (byte {exc.start}): a TOML file is expected"
        ) from None
    except OSError as exc:
        raise ParameterError(f"cannot read config file {str(path)!r}: {exc.strerror or exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML: {exc}") from exc
    from pus3sp.closedchain.numbers import not_a_number, toml_underscored_numbers

    for line, number in toml_underscored_numbers(text)[:1]:
        raise ParameterError(f"{path}, line {line}: {not_a_number(number)}")
    return config_from_dict(data, source=str(path))


def _build(cls: type, values: dict[str, Any], where: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ParameterError(f"{where}: unknown key(s) {unknown}; valid keys are {sorted(fields)}")
    kwargs = {}
    for key, value in values.items():
        if key == "inertia":
            kwargs[key] = value
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{where}: {key} = {value!r} has type {type(value).__name__}; a number is expected")
        kwargs[key] = float(value)
    try:
        return cls(**kwargs)
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None


def _as_matrix3(name: str, value: Any) -> np.ndarray:
    if any(isinstance(x, bool) for x in np.asarray(value, dtype=object).reshape(-1)):
        raise ParameterError(f"{name} = {value!r} holds a boolean: a 3x3 matrix of numbers is expected")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a 3x3 matrix of numbers") from None
    if arr.shape != (3, 3):
        raise ParameterError(f"{name} must be 3x3, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} = {arr.tolist()} has non-finite entries")
    return arr


def _require_finite(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{name} = {value!r} must be a finite number")


def _require_positive(name: str, value: float) -> None:
    _require_finite(name, value)
    if value <= 0.0:
        raise ParameterError(f"{name} = {value!r} must be > 0")


def _require_nonnegative(name: str, value: float) -> None:
    _require_finite(name, value)
    if value < 0.0:
        raise ParameterError(f"{name} = {value!r} must be >= 0")
