"""One-step integrators for x' = f(t, x), and their step control.

* ``rk4``: the classical 4-stage Runge-Kutta method with a fixed step h = dt. Global error is
  O(h^4). The simulator shortens a step only to land exactly on a load breakpoint, on t1, or on
  a located event; ``err`` is always 0, so no step is rejected.
* ``adaptive``: Dormand-Prince 5(4), 7 stages, propagating the 5th-order solution. The embedded
  4th-order solution gives the error estimate
  err = RMS_i( (x5_i - x4_i) / (atol + rtol max(|x_i|, |x5_i|)) ).
  A step is accepted when err <= 1. The next step is
  h_new = h * clamp(0.9 err^(-1/5), 0.2, 5), capped at h_max = dt. After an event the step
  restarts at min(h, h_max / 10), so the integrator can resolve a new regime's transient
  (an impact, or a release). The event-locating steps reuse the same formula with a shortened h.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pus3sp.errors import InputError

Rhs = Callable[[float, np.ndarray], np.ndarray]
INTEGRATORS = ("rk4", "adaptive")

# Dormand-Prince 5(4) tableau (Dormand & Prince 1980).
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
_A = [
    [],
    [1 / 5],
    [3 / 40, 9 / 40],
    [44 / 45, -56 / 15, 32 / 9],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
    [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
]
_B5 = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0])
_B4 = np.array([5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40])


@dataclass(frozen=True)
class StepControl:
    """Integrator name, step dt [s] (fixed step, or the largest adaptive step) and tolerances."""

    method: str
    dt: float
    rtol: float = 1e-9
    atol: float = 1e-11

    def __post_init__(self) -> None:
        if self.method not in INTEGRATORS:
            raise InputError(f"integrator {self.method!r} is not one of {INTEGRATORS}")

    def next_step(self, h: float, err: float) -> float:
        if self.method == "rk4":
            return self.dt
        factor = 5.0 if err <= 0.0 else min(5.0, max(0.2, 0.9 * err**-0.2))
        return min(self.dt, h * factor)

    def after_event(self, h: float) -> float:
        return self.dt if self.method == "rk4" else min(h, 0.1 * self.dt)


def rk4_step(f: Rhs, t: float, x: np.ndarray, h: float) -> np.ndarray:
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
    k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def dopri5_step(f: Rhs, t: float, x: np.ndarray, h: float, rtol: float, atol: float) -> tuple[np.ndarray, float]:
    k: list[np.ndarray] = []
    for i in range(7):
        xi = x + h * sum(a * kj for a, kj in zip(_A[i], k)) if i else x
        k.append(f(t + _C[i] * h, xi))
    K = np.array(k)
    x5 = x + h * (_B5 @ K)
    x4 = x + h * (_B4 @ K)
    scale = atol + rtol * np.maximum(np.abs(x), np.abs(x5))
    err = float(np.sqrt(np.mean(((x5 - x4) / scale) ** 2)))
    return x5, err


def take_step(ctl: StepControl, f: Rhs, t: float, x: np.ndarray, h: float) -> tuple[np.ndarray, float]:
    """One step of size h from (t, x): (x_new, err); err = 0 for rk4, the scaled estimate otherwise."""
    if ctl.method == "rk4":
        return rk4_step(f, t, x, h), 0.0
    return dopri5_step(f, t, x, h, ctl.rtol, ctl.atol)
