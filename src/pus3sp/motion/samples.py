"""Platform motion: Z-Y-Z Euler angles and the slide length, their derivatives, and the paper's law.

All functions are vectorised over samples: angles ``phi`` have shape (N, 3) [rad], rates (N, 3)
[rad/s, rad/s^2]; outputs are in {O} axes. R = Rz(phi1) Ry(phi2) Rz(phi3) maps {Q} to {O};
its columns are u, v, w. The platform centre is Q = S + d w.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pus3sp.params import CaseStudy, MechanismParams
from pus3sp.vectors import cross


class MotionError(ValueError):
    """A prescribed motion is malformed (shapes, non-finite values, non-physical slide length)."""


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
        if not np.all(np.isin(self.config, (1, 2))):
            raise MotionError(f"config must be 1 or 2, got values {sorted(set(np.unique(self.config)))}")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def at(self, k: int | slice | np.ndarray) -> PlatformMotion:
        """The samples ``k`` as a motion of their own."""
        sl = np.atleast_1d(np.arange(len(self))[k])
        return PlatformMotion(self.t[sl], self.phi[sl], self.dphi[sl], self.ddphi[sl], self.d[sl],
                              self.dd[sl], self.ddd[sl], self.config[sl])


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
            raise MotionError(f"configuration 1 (slide locked) needs {name} = {target!r} but sample {k} "
                              f"(t = {float(motion.t[k])!r} s) has {name} = {float(values[k])!r}")


def case_study_motion(cs: CaseStudy, mech: MechanismParams, t: np.ndarray | None = None,
                      force_config: int | None = None) -> PlatformMotion:
    """The paper's motion law (section 3), sampled at ``t`` (default 0 to t_end every dt).

    Configuration 2 holds for t >= t_switch, with d = d0 - depth sin^2(pi (t - t_switch));
    d'' jumps from 0 to -2 pi^2 depth at the switch (docs/model.md section 6, erratum 8). ``force_config``
    applies one configuration's law at every t (e.g. 1 to take the left limit at the switch).
    """
    if t is None:
        n = round(cs.t_end / cs.dt)
        t = np.arange(n + 1) * cs.dt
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


def rotation_zyz(phi: np.ndarray) -> np.ndarray:
    """R = Rz(phi1) Ry(phi2) Rz(phi3), shape (N, 3, 3) (paper eq. (1), entries k1..k9)."""
    c1, c2, c3 = np.cos(phi).T
    s1, s2, s3 = np.sin(phi).T
    R = np.empty((phi.shape[0], 3, 3))
    R[:, 0, 0] = c1 * c2 * c3 - s1 * s3
    R[:, 0, 1] = -c1 * c2 * s3 - s1 * c3
    R[:, 0, 2] = c1 * s2
    R[:, 1, 0] = s1 * c2 * c3 + c1 * s3
    R[:, 1, 1] = -s1 * c2 * s3 + c1 * c3
    R[:, 1, 2] = s1 * s2
    R[:, 2, 0] = -s2 * c3
    R[:, 2, 1] = s2 * s3
    R[:, 2, 2] = c2
    return R


def euler_rate_matrix(phi: np.ndarray) -> np.ndarray:
    """E(phi) with omega = E dphi in {O} (paper eq. (10), matrix form), shape (N, 3, 3)."""
    c1, c2 = np.cos(phi[:, 0]), np.cos(phi[:, 1])
    s1, s2 = np.sin(phi[:, 0]), np.sin(phi[:, 1])
    E = np.zeros((phi.shape[0], 3, 3))
    E[:, 0, 1], E[:, 0, 2] = -s1, c1 * s2
    E[:, 1, 1], E[:, 1, 2] = c1, s1 * s2
    E[:, 2, 0], E[:, 2, 2] = 1.0, c2
    return E


def angular_velocity(phi: np.ndarray, dphi: np.ndarray) -> np.ndarray:
    """Platform angular velocity omega in {O}, shape (N, 3) [rad/s] (eq. (10), corrected x row)."""
    return np.einsum("nij,nj->ni", euler_rate_matrix(phi), dphi)


def angular_acceleration(phi: np.ndarray, dphi: np.ndarray, ddphi: np.ndarray) -> np.ndarray:
    """Platform angular acceleration in {O}, shape (N, 3) [rad/s^2] (eq. (11), corrected x row).

    d/dt (E dphi) = E ddphi + dE/dt dphi.
    """
    c1, c2 = np.cos(phi[:, 0]), np.cos(phi[:, 1])
    s1, s2 = np.sin(phi[:, 0]), np.sin(phi[:, 1])
    d1, d2 = dphi[:, 0], dphi[:, 1]
    dE = np.zeros((phi.shape[0], 3, 3))
    dE[:, 0, 1] = -c1 * d1
    dE[:, 0, 2] = -s1 * s2 * d1 + c1 * c2 * d2
    dE[:, 1, 1] = -s1 * d1
    dE[:, 1, 2] = c1 * s2 * d1 + s1 * c2 * d2
    dE[:, 2, 2] = -s2 * d2
    return np.einsum("nij,nj->ni", euler_rate_matrix(phi), ddphi) + np.einsum("nij,nj->ni", dE, dphi)


@dataclass(frozen=True)
class PlatformKinematics:
    """Pose, twist and acceleration of the platform at N samples, all in {O}.

    R (N, 3, 3); omega, alpha (N, 3) [rad/s, rad/s^2]; Q, dQ, ddQ (N, 3) [m, m/s, m/s^2]:
    position, velocity and classical acceleration of the platform centre Q.
    """

    R: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    Q: np.ndarray
    dQ: np.ndarray
    ddQ: np.ndarray


def platform_kinematics(motion: PlatformMotion, mech: MechanismParams) -> PlatformKinematics:
    """R, omega, alpha and Q, Q', Q'' from the Euler angles and d (eqs. (1), (10)-(14), corrected).

    Q = S + d w; Q' = d' w + d omega x w; Q'' = d'' w + 2 d' omega x w + d (alpha x w + omega x (omega x w)).
    """
    R = rotation_zyz(motion.phi)
    w = R[:, :, 2]
    om = angular_velocity(motion.phi, motion.dphi)
    al = angular_acceleration(motion.phi, motion.dphi, motion.ddphi)
    d, dd, ddd = motion.d[:, None], motion.dd[:, None], motion.ddd[:, None]
    om_w = cross(om, w)
    Q = np.array([0.0, 0.0, mech.l0]) + d * w
    dQ = dd * w + d * om_w
    ddQ = ddd * w + 2.0 * dd * om_w + d * (cross(al, w) + cross(om, om_w))
    return PlatformKinematics(R, om, al, Q, dQ, ddQ)
