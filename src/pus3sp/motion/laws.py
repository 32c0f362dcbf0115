"""Motion laws: a platform motion as a function of time, evaluated at any t and sampled.

A :class:`MotionLaw` is what every engine takes: ``law(t)`` gives the :class:`PlatformMotion` at the
times t (N,) [s], ``law.sample()`` its samples on its default grid, and ``law.t_span`` the times it
is defined on. Because the samples and the function come from the same object, they cannot
disagree: the engines evaluate the law between samples to take continuous limits at removable
singularities and to locate singular instants.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from pus3sp.errors import MotionError
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import CaseStudy, MechanismParams


def case_study_motion(
    cs: CaseStudy, mech: MechanismParams, t: np.ndarray | None = None, force_config: int | None = None
) -> PlatformMotion:
    """The paper's motion law (section 3), sampled at ``t`` (default 0 to t_end every dt).

    Configuration 2 holds for t >= t_switch, with d = d0 - depth sin^2(pi (t - t_switch));
    d'' jumps from 0 to -2 pi^2 depth at the switch (docs/model.md section 6, erratum 8). ``force_config``
    applies one configuration's law at every t (e.g. 1 to take the left limit at the switch).
    """
    if t is None:
        t = grid(0.0, cs.t_end, cs.dt, must_include=(cs.t_switch,))
    t = np.asarray(t, dtype=float)
    pi = np.pi
    amp = np.array([cs.A1, cs.A2, cs.A3])
    freq = np.array([pi, 2 * pi, 2 * pi])
    ph = np.outer(t, freq)
    phi = amp * np.sin(ph)
    dphi = amp * freq * np.cos(ph)
    ddphi = -amp * freq**2 * np.sin(ph)
    config = np.where(t >= cs.t_switch, 2, 1) if force_config is None else np.full(t.shape, int(force_config))
    x = pi * (t - cs.t_switch)
    on = config == 2
    # d = d0 - depth sin^2 x = d0 - depth (1 - cos 2x)/2
    d = np.where(on, mech.d0 - cs.depth * np.sin(x) ** 2, mech.d0)
    dd = np.where(on, -cs.depth * pi * np.sin(2 * x), 0.0)
    ddd = np.where(on, -2.0 * cs.depth * pi**2 * np.cos(2 * x), 0.0)
    return PlatformMotion(t, phi, dphi, ddphi, d, dd, ddd, config)


def grid(t0: float, t1: float, dt: float, *, must_include: tuple[float, ...] = ()) -> np.ndarray:
    """Sample times t0, t0 + dt, ..., t1 without float noise (each rounded to 12 decimals), shape (N,) [s].

    Raises:
        MotionError: dt does not divide t1 - t0, or a time in ``must_include`` (e.g. a switch) is not
            a sample: the grid would skip it.
    """
    if not (math.isfinite(dt) and dt > 0):
        raise MotionError(f"sample spacing dt = {float(dt)!r} s must be a positive finite number")
    n = round((t1 - t0) / dt)
    for name, t in (("the end time", t1), *(("a switch time", x) for x in must_include)):
        k = (t - t0) / dt
        if abs(k - round(k)) > 1e-9 * max(1.0, abs(k)):
            raise MotionError(
                f"dt = {float(dt)!r} s does not divide {float(t - t0)!r} s: the samples would miss {name} "
                f"t = {float(t)!r} s "
                f"(choose dt = {(t - t0) / max(1, math.ceil(k)):.6g} s or another divisor)"
            )
    return grid_points(t0, dt, 0, n + 1)


def grid_points(t0: float, dt: float, k0: int, k1: int) -> np.ndarray:
    """The samples k0 <= k < k1 of the grid t0 + k dt, each rounded to 12 decimals, shape (k1 - k0,) [s]."""
    return np.round(t0 + np.arange(k0, k1) * dt, 12)


class MotionLaw(ABC):
    """A platform motion defined on ``t_span``: evaluate it at any times, or sample it.

    Subclasses implement :meth:`__call__` (t (N,) -> :class:`PlatformMotion`), :attr:`t_span` and
    :meth:`sample_times`; :meth:`with_config` gives one configuration's law at every t (the left
    or right limit at a switch).
    """

    @property
    @abstractmethod
    def t_span(self) -> tuple[float, float]:
        """(first, last) time at which the law is defined [s]."""

    @abstractmethod
    def __call__(self, t: np.ndarray) -> PlatformMotion:
        """The motion at the times t, shape (N,) [s]."""

    @abstractmethod
    def sample_times(self) -> np.ndarray:
        """The law's default sample times, shape (N,) [s]."""

    @abstractmethod
    def with_config(self, config: int) -> MotionLaw:
        """This law with configuration ``config`` (1 or 2) at every time."""

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Times at which the configuration changes [s] (none by default)."""
        return ()

    def config_at(self, t: np.ndarray) -> np.ndarray:
        """The configuration (1 or 2) at the times t, shape (N,): ``self(t).config``, or cheaper where a
        law knows it without evaluating the motion."""
        return self(np.asarray(t, dtype=float)).config

    def sample(self, t: np.ndarray | None = None) -> PlatformMotion:
        """The motion at ``t`` (default: :meth:`sample_times`)."""
        return self(self.sample_times() if t is None else np.asarray(t, dtype=float))


@dataclass(frozen=True)
class CaseStudyLaw(MotionLaw):
    """The paper's case-study motion (section 3) as a law: see :func:`case_study_motion`.

    Attributes:
        case_study: amplitudes, switch time, end time, depth and sample spacing.
        mechanism: the parameters (the law needs the locked slide length d0).
        force_config: None (configuration 2 from t_switch on), or 1 or 2 at every time.
    """

    case_study: CaseStudy
    mechanism: MechanismParams
    force_config: int | None = None

    @property
    def t_span(self) -> tuple[float, float]:
        return 0.0, float(self.case_study.t_end)

    @property
    def switch_times(self) -> tuple[float, ...]:
        return () if self.force_config is not None else (float(self.case_study.t_switch),)

    def __call__(self, t: np.ndarray) -> PlatformMotion:
        return case_study_motion(self.case_study, self.mechanism, np.asarray(t, dtype=float), self.force_config)

    def config_at(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if self.force_config is not None:
            return np.full(t.shape, int(self.force_config))
        return np.where(t >= self.case_study.t_switch, 2, 1)

    def sample_times(self) -> np.ndarray:
        cs = self.case_study
        return grid(0.0, cs.t_end, cs.dt, must_include=(cs.t_switch,))

    @property
    def n_samples(self) -> int:
        """Number of default samples (0 to t_end every dt)."""
        return round(self.case_study.t_end / self.case_study.dt) + 1

    def sample_slice(self, k0: int, k1: int) -> np.ndarray:
        """The default sample times with indices k0 <= k < k1, exactly as :meth:`sample_times` has them."""
        return grid_points(0.0, self.case_study.dt, max(0, k0), min(k1, self.n_samples))

    def with_config(self, config: int) -> CaseStudyLaw:
        return replace(self, force_config=int(config))

    def with_dt(self, dt: float) -> CaseStudyLaw:
        """The same law sampled every ``dt`` [s]."""
        return replace(self, case_study=replace(self.case_study, dt=float(dt)))


@dataclass(frozen=True)
class FunctionLaw(MotionLaw):
    """A motion law from your own function ``fn(t) -> PlatformMotion`` (t: times (N,) [s]).

    Attributes:
        fn: the motion at any times in ``span``.
        span: (first, last) time [s]; the default samples run from one to the other every ``dt``.
        dt: default sample spacing [s] (it must divide the span and reach every switch time).
        switches: times at which ``fn`` changes configuration [s].
        force_config: None (fn's own configuration), or 1 or 2 at every time.
    """

    fn: Callable[[np.ndarray], PlatformMotion]
    span: tuple[float, float]
    dt: float
    switches: tuple[float, ...] = ()
    force_config: int | None = None

    @property
    def t_span(self) -> tuple[float, float]:
        return float(self.span[0]), float(self.span[1])

    @property
    def switch_times(self) -> tuple[float, ...]:
        return () if self.force_config is not None else tuple(self.switches)

    def __call__(self, t: np.ndarray) -> PlatformMotion:
        m = self.fn(np.asarray(t, dtype=float))
        if self.force_config is None:
            return m
        return replace(m, config=np.full(m.t.shape, int(self.force_config)))

    def sample_times(self) -> np.ndarray:
        return grid(self.span[0], self.span[1], self.dt, must_include=tuple(self.switches))

    def with_config(self, config: int) -> FunctionLaw:
        return replace(self, force_config=int(config))
