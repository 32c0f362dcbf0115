"""What the inverse dynamics of the 3PUS-S(P) returns, whichever engine computed it.

Frames and signs (docs/model.md section 1): Fd_i is the force of actuator i on slider i along +z_O;
the rod force f_i > 0 is compression (rod i pushes the platform with f_i e_i at A_i); F4 = (Fu, Fv,
Fw) is the force of the middle leg on the platform, in {Q}; M4 its moment about Q, in {Q};
F_ext < 0 presses the platform towards S. SI units.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from pus3sp.closedchain.singular import NO_FORCE_KINDS, SingularKind
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances


@dataclass(frozen=True)
class SingularInstant:
    """A rank loss of the force system.

    Attributes:
        t_s: its time [s] (located to :attr:`Tolerances.instant_s`, or the sample time).
        kind: what it is.
        config: the configuration (1 or 2) in which it occurs.
        inconsistency: |M^T b| / |b| of the system there (M: the left null space of the
            platform's 6 x 6 wrench matrix, b: the wrench the motion demands); 0 for a consistent
            (removable) rank loss, NaN when not evaluated.
    """

    t_s: float
    kind: SingularKind
    config: int
    inconsistency: float


class ClosureMeasure(str, Enum):
    """What a trajectory's closure residual measures (the engines check the loops differently)."""

    CUT_GAP = "cut_gap"  # reference engine: max |p_rod_tip - p_platform| over the cut joints, |J v|, |J a + gamma|
    ROD_LENGTH = "rod_length"  # batched engine: max | |A_i - U_i| - l1 | and its first two time derivatives


@dataclass(frozen=True)
class ForceTrajectory:
    """Inverse-dynamics results at N samples (see the module docstring for frames and signs).

    Attributes:
        t: (N,) [s]; config: (N,) 1 or 2; p: (N, 3) slider heights [m].
        Fd: (N, 3) [N]; rod_force: (N, 3) [N, compression > 0]; rod_lateral: (N, 3) [N] (the force
            component normal to the rod, zero for massless rods).
        F4_Q: (N, 3) = (Fu, Fv, Fw) [N] in {Q}; M4_Q: (N, 3) [N m] about Q in {Q}.
        F_spring: (N,) [N] (in configuration 1 the preload held inside the locked slide);
        F_ext: (N,) [N].
        cond: (N,) 1-norm condition number of the platform's wrench matrix (:mod:`pus3sp.dynamics.wrench`).
        dynamics_residual: (N,) max |A x - b| of the solved force system [N] (inf where no force exists).
        closure_residual: (N, 3) closure residuals at position, velocity and acceleration level
            [m, m/s, m/s^2], measured as ``closure_measure`` says.
        closure_measure: what the closure residual measures.
        singular: (N,) the :class:`SingularKind` value of each sample ('' regular).
        singularities: the instants found, refined in time, sorted.
        engine: ``"reference"`` or ``"batched"``.
        null_direction: (N, 6) for ``indeterminate`` samples, the unit direction (f1, f2, f3, Fu,
            Fv, F_w-line) [N] along which the platform's forces are not determined; NaN elsewhere.
        dp, ddp: (N, 3) slider velocities [m/s] and accelerations [m/s^2] along +z_O, as the engine
            computed them (None: not carried; :func:`pus3sp.studies.sizing.slider_rates` computes them).
    """

    t: np.ndarray
    config: np.ndarray
    p: np.ndarray
    Fd: np.ndarray
    rod_force: np.ndarray
    rod_lateral: np.ndarray
    F4_Q: np.ndarray
    M4_Q: np.ndarray
    F_spring: np.ndarray
    F_ext: np.ndarray
    cond: np.ndarray
    dynamics_residual: np.ndarray
    closure_residual: np.ndarray
    closure_measure: ClosureMeasure
    singular: np.ndarray
    singularities: tuple[SingularInstant, ...]
    engine: str
    null_direction: np.ndarray | None = None
    dp: np.ndarray | None = None
    ddp: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def determined(self) -> np.ndarray:
        """(N,) True where the sample carries forces (NaN only where none exists or none is determined:
        the exact instant of a parallel singularity, an indeterminate sample)."""
        return np.all(np.isfinite(self.Fd), axis=1)

    def well_conditioned(self, tol: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
        """(N,) True where the sample carries forces whose values do not depend on how close a sample falls
        to a singularity: cond < ``tol.well_conditioned_cond``, or the nearest singular instant is a removable
        one (the forces are continuous through it, whatever cond says there)."""
        ok = self.determined & (self.cond < tol.well_conditioned_cond)
        if not self.singularities:
            return ok
        times = np.array([s.t_s for s in self.singularities])
        order = np.argsort(times)
        times = times[order]
        removable = np.array([self.singularities[k].kind is SingularKind.REMOVABLE for k in order])
        k = np.clip(np.searchsorted(times, self.t), 1, max(times.size - 1, 1))
        if times.size == 1:
            nearest = np.zeros(self.t.shape, dtype=int)
        else:
            nearest = np.where(np.abs(self.t - times[k - 1]) <= np.abs(times[k] - self.t), k - 1, k)
        near_removable = removable[nearest] & np.isin(self.singular, ("", "removable"))
        return ok | (self.determined & near_removable)

    def is_valid(self, tol: Tolerances = DEFAULT_TOLERANCES) -> bool:
        """True when every sample without a force is flagged with a kind that says why, and every sample
        with forces has them finite, a dynamics residual within ``tol.force`` (relative to its largest
        force, at least 1 N) and closure residuals within ``tol.loop``."""
        det = self.determined
        if np.any(~det & ~np.isin(self.singular, [k.value for k in NO_FORCE_KINDS])):
            return False
        forces = np.concatenate([self.Fd, self.rod_force, self.F4_Q, self.F_ext[:, None]], axis=1)[det]
        if not np.all(np.isfinite(forces)):
            return False
        scale = np.maximum(1.0, np.max(np.abs(forces), axis=1)) if forces.size else np.ones(0)
        return bool(
            np.all(self.dynamics_residual[det] <= tol.force * scale) and np.all(self.closure_residual[det] <= tol.loop)
        )

    def select(
        self, keep: slice | np.ndarray, singularities: tuple[SingularInstant, ...] | None = None
    ) -> ForceTrajectory:
        """The samples ``keep`` (and the given instants, default all) as a trajectory of their own."""
        fields = {name: getattr(self, name) for name in self.__dataclass_fields__}
        for name in (
            "t",
            "config",
            "p",
            "Fd",
            "rod_force",
            "rod_lateral",
            "F4_Q",
            "M4_Q",
            "F_spring",
            "F_ext",
            "cond",
            "dynamics_residual",
            "closure_residual",
            "singular",
        ):
            fields[name] = fields[name][keep]
        for name in ("null_direction", "dp", "ddp"):
            if fields[name] is not None:
                fields[name] = fields[name][keep]
        fields["singularities"] = self.singularities if singularities is None else singularities
        return ForceTrajectory(**fields)

    @staticmethod
    def concatenate(parts: list[ForceTrajectory]) -> ForceTrajectory:
        """Consecutive pieces of one run as one trajectory (same engine and closure measure)."""
        first = parts[0]
        fields = {name: getattr(first, name) for name in first.__dataclass_fields__}
        for name in (
            "t",
            "config",
            "p",
            "Fd",
            "rod_force",
            "rod_lateral",
            "F4_Q",
            "M4_Q",
            "F_spring",
            "F_ext",
            "cond",
            "dynamics_residual",
            "closure_residual",
            "singular",
        ):
            fields[name] = np.concatenate([getattr(p, name) for p in parts])
        if any(p.null_direction is not None for p in parts):  # NaN: not indeterminate
            fields["null_direction"] = np.concatenate(
                [np.full((len(p), 6), np.nan) if p.null_direction is None else p.null_direction for p in parts]
            )
        for name in ("dp", "ddp"):
            every = all(getattr(p, name) is not None for p in parts)
            fields[name] = np.concatenate([getattr(p, name) for p in parts]) if every else None
        fields["singularities"] = tuple(s for p in parts for s in p.singularities)
        return ForceTrajectory(**fields)
