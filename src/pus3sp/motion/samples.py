"""Sampled platform motion: Z-Y-Z Euler angles and the slide length with their derivatives.

Arrays have one row per sample: ``phi`` (N, 3) [rad], rates (N, 3) [rad/s, rad/s^2] (the angles of
:mod:`pus3sp.motion.euler`), the slide length d = |SQ| [m] and its derivatives, and the
configuration (1: slide locked at d0, 2: slide free). The platform centre is Q = S + d w.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pus3sp.errors import MotionError


@dataclass(frozen=True)
class PlatformMotion:
    """Prescribed platform motion at N samples.

    Attributes:
        t: sample times, shape (N,) [s].
        phi, dphi, ddphi: Z-Y-Z Euler angles and their first and second time derivatives, (N, 3).
        d, dd, ddd: slide length S to Q [m] and its derivatives [m/s, m/s^2], shape (N,).
        config: 1 (slide locked, d = d0) or 2 (slide free, spring-loaded), shape (N,) int.
    """

    t: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    ddphi: np.ndarray
    d: np.ndarray
    dd: np.ndarray
    ddd: np.ndarray
    config: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        if n < 1:
            raise MotionError(f"t must be a non-empty 1-D array, got shape {np.shape(self.t)}")
        for name in ("phi", "dphi", "ddphi"):
            if np.shape(getattr(self, name)) != (n, 3):
                raise MotionError(f"{name} must have shape ({n}, 3), got {np.shape(getattr(self, name))}")
        for name in ("d", "dd", "ddd", "config"):
            if np.shape(getattr(self, name)) != (n,):
                raise MotionError(f"{name} must have shape ({n},), got {np.shape(getattr(self, name))}")
        for name in ("t", "phi", "dphi", "ddphi", "d", "dd", "ddd"):
            arr = np.asarray(getattr(self, name), dtype=float)
            bad = ~np.isfinite(arr)
            if bad.any():
                k = int(np.argwhere(bad)[0][0])
                raise MotionError(
                    f"{name} has a non-finite value {arr.reshape(n, -1)[k].tolist()} at sample {k} "
                    f"(t = {float(self.t[k])!r} s)"
                )
        if np.any(self.d <= 0.0):
            k = int(np.argmax(self.d <= 0.0))
            raise MotionError(f"slide length d = {float(self.d[k])!r} m at t = {float(self.t[k])!r} s must be > 0")
        if not np.all((self.config == 1) | (self.config == 2)):
            raise MotionError(f"config must be 1 or 2, got values {sorted(set(np.unique(self.config)))}")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def at(self, k: int | slice | np.ndarray) -> PlatformMotion:
        """The samples ``k`` as a motion of their own."""
        sl = np.atleast_1d(np.arange(len(self))[k])
        return PlatformMotion(
            self.t[sl],
            self.phi[sl],
            self.dphi[sl],
            self.ddphi[sl],
            self.d[sl],
            self.dd[sl],
            self.ddd[sl],
            self.config[sl],
        )


def check_locked_slide(motion: PlatformMotion, d0: float, tol: float = 1e-12) -> None:
    """Configuration-1 samples must hold the slide at the locked length: d = d0, d' = d'' = 0.

    Raises:
        MotionError: naming the first offending sample, its time and value.
    """
    locked = motion.config == 1
    for name, values, target in (("d", motion.d, d0), ("dd", motion.dd, 0.0), ("ddd", motion.ddd, 0.0)):
        bad = locked & (np.abs(values - target) > tol * max(1.0, abs(target)))
        if bad.any():
            k = int(np.argmax(bad))
            raise MotionError(
                f"configuration 1 (slide locked) needs {name} = {target!r} but sample {k} "
                f"(t = {float(motion.t[k])!r} s) has {name} = {float(values[k])!r}"
            )
