"""Motion laws: a platform motion as a function of time, evaluated at any t and sampled.

A :class:`MotionLaw` is what every engine takes: ``law(t)`` gives the :class:`PlatformMotion` at the
times t (N,) [s], ``law.sample()`` its samples on its default grid, and ``law.t_span`` the times it
is defined on. Because the samples and the function come from the same object, they cannot
disagree: the engines evaluate the law between samples to take continuous limits at removable
singularities and to locate singular instants.
"""

from __future__ import annotations

import itertools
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
    """The paper's motion law (section 3), sampled at ``t`` (default: every dt from 0, plus t_switch and
    t_end exactly; :class:`SampleTimes`).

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


#: A grid point t0 + k dt closer than SNAP_RTOL max(|t - t0|, dt) (and at least SNAP_ATOL_S) to an instant
#: t that must be sampled (a switch, the end) is that instant: it takes the instant's exact value instead
#: of being kept next to it. 1e-9 is far above the float noise of k dt (about 1e-16 k dt) and far below any
#: sample spacing that makes sense; SNAP_ATOL_S is the grid's rounding (12 decimals).
SNAP_RTOL = 1e-9
SNAP_ATOL_S = 1e-12


@dataclass(frozen=True)
class SampleTimes:
    """The samples of [t0, t1] every dt that hit given instants exactly: the grid t0 + k dt (k >= 0, each
    rounded to 12 decimals, strictly before t1) plus every instant of ``must_include`` in (t0, t1) and t1
    itself, each with its exact value. A grid point within the snap tolerance (:data:`SNAP_RTOL`) of such
    an instant becomes the instant; an instant the grid misses is inserted between its two grid points.
    None is past t1. When dt divides t1 - t0 and every instant, these are exactly the grid points.

    Any slice is computed without the others (:meth:`times`), so a run of any length can be sampled in
    chunks; build one with :func:`sample_times_of`.

    Attributes:
        t0: first sample [s].
        dt: grid spacing [s].
        n_grid: grid points t0 + k dt with 0 <= k < n_grid (one may be replaced by an instant).
        snapped: (k, t) for each grid point k that is the instant t.
        added: (sample index, t) for each instant off the grid, in time order (t1 is the last sample).
    """

    t0: float
    dt: float
    n_grid: int
    snapped: tuple[tuple[int, float], ...]
    added: tuple[tuple[int, float], ...]

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.n_grid + len(self.added)

    @property
    def added_s(self) -> tuple[float, ...]:
        """The instants the grid t0 + k dt misses, inserted as samples [s] (empty when dt divides them)."""
        return tuple(t for _, t in self.added)

    def times(self, k0: int = 0, k1: int | None = None) -> np.ndarray:
        """The samples with indices k0 <= k < k1 (clipped to 0..n), shape (k1 - k0,) [s]."""
        k0, k1 = max(0, k0), self.n if k1 is None else min(k1, self.n)
        idx = np.arange(k0, max(k0, k1))
        extra = np.array([k for k, _ in self.added], dtype=np.int64)
        k = idx - np.searchsorted(extra, idx, side="right")  # the grid index of each sample off the extras
        out = np.round(self.t0 + k * self.dt, 12)
        for kg, t in self.snapped:
            out[k == kg] = t
        for ks, t in self.added:
            out[idx == ks] = t
        return out


def sample_times_of(t0: float, t1: float, dt: float, *, must_include: tuple[float, ...] = ()) -> SampleTimes:
    """The samples of [t0, t1] every ``dt`` [s] with ``must_include`` (e.g. switch times) and t1 sampled
    exactly: see :class:`SampleTimes`. Instants outside (t0, t1) need no sample and are ignored.

    Raises:
        MotionError: dt is not a positive finite number, or two instants are closer than the snap
            tolerance (they cannot be two samples).
    """
    if not (math.isfinite(dt) and dt > 0):
        raise MotionError(f"sample spacing dt = {float(dt)!r} s must be a positive finite number")
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise MotionError(
            f"the sampled span [{float(t0)!r}, {float(t1)!r}] s must be finite with its end after its start"
        )

    if not math.isfinite((t1 - t0) / dt):
        raise MotionError(
            f"sample spacing dt = {float(dt)!r} s is too small for the span [{float(t0)!r}, {float(t1)!r}] s"
        )

    def tol(t: float) -> float:
        return max(SNAP_RTOL * max(abs(t - t0), dt), SNAP_ATOL_S)

    def point(k: int) -> float:
        return float(np.round(t0 + k * dt, 12))

    def below(t: float) -> int:  # number of grid points before t
        g = max(0, math.floor((t - t0) / dt) + 1)
        while g > 0 and point(g - 1) >= t:
            g -= 1
        while point(g) < t:
            g += 1
        return g

    instants = sorted({float(x) for x in must_include if t0 < float(x) < t1} | {float(t1)})
    for a, b in itertools.pairwise(instants):
        if b - a <= tol(b):
            raise MotionError(f"the instants t = {a!r} and {b!r} s are too close to be two samples")
    k_end = round((t1 - t0) / dt)
    end_on_grid = abs(t0 + k_end * dt - t1) <= tol(t1)
    n_grid = k_end + 1 if end_on_grid else below(t1)
    snapped, off = [], []
    for t in instants:
        k = round((t - t0) / dt)
        if abs(t0 + k * dt - t) <= tol(t) and k < n_grid:
            snapped.append((k, t))
        else:
            off.append(t)
    added = tuple((below(t) + j, t) for j, t in enumerate(off))
    return SampleTimes(float(t0), float(dt), n_grid, tuple(snapped), added)


def grid(t0: float, t1: float, dt: float, *, must_include: tuple[float, ...] = ()) -> np.ndarray:
    """The sample times of :func:`sample_times_of`, all of them, shape (N,) [s]."""
    return sample_times_of(t0, t1, dt, must_include=must_include).times()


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

    @property
    def samples(self) -> SampleTimes:
        """The default samples: every dt from 0, plus t_switch and t_end exactly (:class:`SampleTimes`)."""
        cs = self.case_study
        return sample_times_of(0.0, cs.t_end, cs.dt, must_include=(cs.t_switch,))

    def sample_times(self) -> np.ndarray:
        return self.samples.times()

    @property
    def n_samples(self) -> int:
        """Number of default samples (the grid k dt before t_end, t_switch and t_end)."""
        return self.samples.n

    def sample_slice(self, k0: int, k1: int) -> np.ndarray:
        """The default sample times with indices k0 <= k < k1, exactly as :meth:`sample_times` has them."""
        return self.samples.times(k0, k1)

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
        dt: default sample spacing [s]: the samples are every dt from span[0], plus each switch time
            and span[1] exactly (:class:`SampleTimes`).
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
