"""Loads driving a forward simulation: actuator forces and the external force on the platform.

Signs (docs/model.md section 1): Fd_i [N] is the force of actuator i on slider i along +z_O.
F_ext [N] is an external force F_ext w applied at Q; F_ext < 0 presses the platform towards S.
An optional extra force F_O [N], in {O} axes, acts at a platform point r_Q given in {Q} (metres
from Q), for loads that do not pass through Q.

A :class:`LoadProfile` holds sampled loads. It is piecewise smooth: a time that appears twice in
the samples is a breakpoint, the first row being the left limit and the second the right limit
(for example the case study's switch at t = 2 s, where F_ext and Fd jump). Between breakpoints
it interpolates with 4-point Lagrange polynomials that use only the nodes of their own segment
(error O(h^4), exact at the nodes). At a breakpoint it is right-continuous.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pus3sp.errors import InputError


@dataclass(frozen=True)
class LoadProfile:
    """Sampled loads: t (N,) [s], Fd (N, 3) [N], F_ext (N,) [N]; repeated times mark breakpoints."""

    t: np.ndarray
    Fd: np.ndarray
    F_ext: np.ndarray
    _segments: tuple[tuple[int, int], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        Fd = np.asarray(self.Fd, dtype=float)
        Fe = np.asarray(self.F_ext, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise InputError(f"load profile: t must be a 1-D array of at least 2 times, got shape {t.shape}")
        if Fd.shape != (t.size, 3):
            raise InputError(f"load profile: Fd must have shape ({t.size}, 3), got {Fd.shape}")
        if Fe.shape != (t.size,):
            raise InputError(f"load profile: F_ext must have shape ({t.size},), got {Fe.shape}")
        for name, arr in (
            ("t_s", t[:, None]),
            ("Fd1_N", Fd[:, :1]),
            ("Fd2_N", Fd[:, 1:2]),
            ("Fd3_N", Fd[:, 2:]),
            ("F_ext_N", Fe[:, None]),
        ):
            bad = np.nonzero(~np.isfinite(arr[:, 0]))[0]
            if bad.size:
                k = int(bad[0])
                raise InputError(
                    f"load profile: {name} = {float(arr[k, 0])!r} is not finite at sample {k} "
                    f"(t = {float(t[k])!r} s); {bad.size} non-finite value(s) in that column"
                )
        dt = np.diff(t)
        if np.any(dt < 0):
            k = int(np.argmax(dt < 0))
            raise InputError(
                f"load profile: times decrease at sample {k + 1} ({float(t[k])!r} s -> {float(t[k + 1])!r} s)"
            )
        rep = np.nonzero(dt == 0)[0]
        if np.any(np.diff(rep) == 1):
            k = int(rep[np.argmax(np.diff(rep) == 1)])
            raise InputError(f"load profile: time {float(t[k])!r} s appears more than twice")
        starts = np.concatenate([[0], rep + 1])
        ends = np.concatenate([rep + 1, [t.size]])
        if np.any(ends - starts < 2):
            raise InputError("load profile: every segment between breakpoints needs at least 2 samples")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "Fd", Fd)
        object.__setattr__(self, "F_ext", Fe)
        object.__setattr__(self, "_segments", tuple(zip(starts.tolist(), ends.tolist())))

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the loads may jump [s]."""
        return tuple(float(self.t[s]) for s, _ in self._segments[1:])

    @property
    def span(self) -> tuple[float, float]:
        return float(self.t[0]), float(self.t[-1])

    def evaluate(self, t: float) -> tuple[np.ndarray, float]:
        """(Fd (3,), F_ext) at time t [s]. Raises InputError outside the sampled span."""
        t0, t1 = self.span
        if not (t0 - 1e-12 <= t <= t1 + 1e-12):
            raise InputError(
                f"load profile: t = {float(t)!r} s is outside the sampled span [{float(t0)!r}, {float(t1)!r}] s"
            )
        seg = 0
        for k, (s, _) in enumerate(self._segments):
            if t >= self.t[s]:
                seg = k
        s, e = self._segments[seg]
        ts = self.t[s:e]
        i = int(np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 2))
        lo = int(np.clip(i - 1, 0, max(ts.size - 4, 0)))
        idx = np.arange(lo, min(lo + 4, ts.size))
        nodes = ts[idx]
        w = np.ones(idx.size)
        for a in range(idx.size):
            for b in range(idx.size):
                if a != b:
                    w[a] *= (t - nodes[b]) / (nodes[a] - nodes[b])
        return w @ self.Fd[s:e][idx], float(w @ self.F_ext[s:e][idx])


ActuatorLaw = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
PlatformLoad = Callable[[float], tuple[float, np.ndarray]]


@dataclass(frozen=True)
class Drive:
    """What drives a simulation.

    Attributes:
        actuator: Fd(t, q, v) -> (3,) [N] (a replayed profile, or a servo law).
        platform_load: t -> (F_ext [N] along w at Q, F_O (3,) [N] in {O} at ``load_point_Q``).
        load_point_Q: where F_O acts, in {Q} [m] relative to Q.
        breakpoints: times where the loads may jump; integrators never step across them [s].
        name: a label for reports.
    """

    actuator: ActuatorLaw
    platform_load: PlatformLoad
    load_point_Q: tuple[float, float, float] = (0.0, 0.0, 0.0)
    breakpoints: tuple[float, ...] = ()
    name: str = "drive"

    @classmethod
    def from_profile(cls, profile: LoadProfile, name: str = "replay") -> Drive:
        """Replay a sampled profile: Fd(t) and F_ext(t) w at Q, open loop."""

        def actuator(t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
            return profile.evaluate(t)[0]

        def platform_load(t: float) -> tuple[float, np.ndarray]:
            return profile.evaluate(t)[1], np.zeros(3)

        return cls(actuator, platform_load, breakpoints=profile.breakpoints, name=name)
