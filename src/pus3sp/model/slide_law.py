"""The middle slide's force-triggered joint law (the paper's equivalent constraint-gradient model, Fig. 2).

Sign convention (docs/model.md section 1): Fw is the force of the middle leg on the platform along +w
(w points from S to Q; Fw > 0 pushes the platform away from S). The slide coordinate is
q_s = d - d0 (d: length S to Q). Its generalized force is exactly Fw.

The slide is a preloaded spring that sits against a stop at d = d0. Its travel ends at a second
stop at d = d_end_stop < d0:

* ``locked`` (d = d0, d' = 0). The joint carries whatever Fw the motion requires; the spring
  provides F_pre and the outer stop adds a force that can only pull the platform towards S. So the
  lock holds while the required force stays at or below the preload, **Fw_req <= F_pre**. Any
  pull, Fw_req < 0, is fine too. The platform presses on the slide with the compressive load
  Fw_req; the slide **unlocks** when that load exceeds F_pre.
* ``spring`` (d_end_stop < d < d0): the joint is free and Fw = F_spring(d) = F_pre + K (d0 - d).
* ``end_stop`` (d = d_end_stop, d' = 0): the inner stop adds a push away from S, so
  Fw_req >= F_max = F_spring(d_end_stop). The slide is released back into ``spring`` when
  Fw_req < F_max.
* relock: the slide comes back to d0 moving outwards (d' > 0) and hits the outer stop. It stays
  locked iff the required locking force at d0 is <= F_pre.

Static characteristic (force-deflection of Fig. 2), x = d0 - d: x = 0 for Fw <= F_pre,
x = (Fw - F_pre)/K for F_pre < Fw < F_max, and x = x_max = (F_max - F_pre)/K beyond.
The energy stored beyond the preloaded state is E(x) = F_pre x + K x^2 / 2 [J].
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from pus3sp.params import MechanismParams

FORCE_TOL_N = 1e-6
LENGTH_TOL_M = 1e-9
RATE_TOL = 1e-9


class Regime(str, Enum):
    """State of the middle slide."""

    LOCKED = "locked"
    SPRING = "spring"
    END_STOP = "end_stop"

    @property
    def blocked(self) -> bool:
        """True when the slide cannot move (v_s = 0): locked at d0 or against the end stop."""
        return self is not Regime.SPRING

    @property
    def config(self) -> int:
        """The paper's configuration number: 1 = slide locked at d0, 2 = slide released."""
        return 1 if self is Regime.LOCKED else 2


@dataclass(frozen=True)
class SlideLaw:
    """Parameters of the joint law [m, N/m, N] (taken from :class:`MechanismParams`)."""

    d0: float
    K: float
    F_pre: float
    F_max: float

    @classmethod
    def from_params(cls, p: MechanismParams) -> SlideLaw:
        return cls(d0=p.d0, K=p.K, F_pre=p.F_pre, F_max=p.F_max)

    @property
    def d_end_stop(self) -> float:
        """Slide length at the end stop, where F_spring = F_max [m]."""
        return self.d0 - (self.F_max - self.F_pre) / self.K

    def spring_force(self, d: np.ndarray | float) -> np.ndarray | float:
        """F_spring = F_pre + K (d0 - d) on the platform along +w [N]."""
        return self.F_pre + self.K * (self.d0 - d)

    def spring_energy(self, d: np.ndarray | float) -> np.ndarray | float:
        """Energy stored beyond the preloaded state, F_pre x + K x^2 / 2 with x = d0 - d [J]."""
        x = self.d0 - np.asarray(d, dtype=float)
        out = self.F_pre * x + 0.5 * self.K * x * x
        return float(out) if np.ndim(out) == 0 else out

    def static_length(self, Fw: np.ndarray | float) -> np.ndarray | float:
        """The static force-deflection characteristic (Fig. 2): d as a function of the load Fw [m]."""
        x = np.clip((np.asarray(Fw, dtype=float) - self.F_pre) / self.K, 0.0, self.d0 - self.d_end_stop)
        out = self.d0 - x
        return float(out) if np.ndim(out) == 0 else out

    def lock_holds(self, Fw_required: float, tol: float = FORCE_TOL_N) -> bool:
        """Locked at d0: the lock holds while the required locking force Fw_req <= F_pre."""
        return bool(Fw_required <= self.F_pre + tol)

    def end_stop_holds(self, Fw_required: float, tol: float = FORCE_TOL_N) -> bool:
        """At the end stop: the stop holds while the required force Fw_req >= F_max."""
        return bool(Fw_required >= self.F_max - tol)

    def relocks(self, Fw_required_at_d0: float, tol: float = FORCE_TOL_N) -> bool:
        """Back at d0 after a plastic impact: the slide stays locked iff the locking force is <= F_pre."""
        return self.lock_holds(Fw_required_at_d0, tol)

    def regime_after_blocking(self, at_d0: bool, Fw_required: float) -> Regime:
        """Regime after the slide has been stopped (v_s = 0) at d0 or at the end stop."""
        if at_d0:
            return Regime.LOCKED if self.relocks(Fw_required) else Regime.SPRING
        return Regime.END_STOP if self.end_stop_holds(Fw_required) else Regime.SPRING

    def lock_margin(self, regime: Regime, Fw: float) -> float:
        """Distance to the next force-triggered switch [N] (> 0 while the regime holds).

        locked: F_pre - Fw; end_stop: Fw - F_max; spring: nan (that regime ends by position).
        """
        if regime is Regime.LOCKED:
            return self.F_pre - Fw
        if regime is Regime.END_STOP:
            return Fw - self.F_max
        return float("nan")


@dataclass(frozen=True)
class LawClassification:
    """Regime and consistency with the joint law of each inverse-dynamics sample.

    Attributes:
        t: sample times [s], shape (N,).
        regime: "locked", "spring" or "end_stop", shape (N,).
        consistent: True when the prescribed motion and the forces obey the law there, shape (N,).
        determined: False where Fw is not finite (a parallel singularity): not checked.
        margin_N: signed distance to violating the law [N], >= 0 when consistent (locked:
            F_pre - Fw; end stop: Fw - F_max; spring: -|Fw - F_spring|; at d0 leaving the lock:
            +inf), shape (N,).
        reason: a short explanation per sample, shape (N,).
    """

    t: np.ndarray
    regime: np.ndarray
    consistent: np.ndarray
    determined: np.ndarray
    margin_N: np.ndarray
    reason: np.ndarray

    @property
    def all_consistent(self) -> bool:
        return bool(np.all(self.consistent[self.determined]))

    def first_violation(self) -> float | None:
        """Time of the first determined sample that violates the law, or None."""
        bad = np.nonzero(self.determined & ~self.consistent)[0]
        return float(self.t[bad[0]]) if bad.size else None


def classify_samples(
    law: SlideLaw,
    t: np.ndarray,
    d: np.ndarray,
    dd: np.ndarray,
    ddd: np.ndarray,
    Fw: np.ndarray,
    *,
    force_tol: float = FORCE_TOL_N,
    length_tol: float = LENGTH_TOL_M,
    rate_tol: float = RATE_TOL,
) -> LawClassification:
    """Check a prescribed slide motion d(t) and the middle-leg force Fw(t) against the law.

    Rules, per sample:

    * d > d0 or d < d_end_stop (beyond a tolerance): inconsistent (the slide would pass a stop).
    * d = d0 and d' = 0: if d'' = 0 the slide is ``locked`` and the prescribed motion is consistent
      iff Fw <= F_pre. If d'' < 0 it is leaving the lock (``spring``): consistent iff
      Fw = F_pre, because with the same actuator forces the locking force would then have to
      exceed F_pre, which is the unlock condition. d'' > 0 is inconsistent (pulling through the stop).
    * d = d_end_stop and d' = 0: ``end_stop``, consistent iff Fw >= F_max (or leaving with
      Fw = F_max, d'' > 0).
    * otherwise ``spring``: consistent iff Fw = F_spring(d).

    Args: arrays of shape (N,): t [s], d, dd, ddd [m, m/s, m/s^2], Fw [N].
    """
    t, d, dd, ddd, Fw = (np.asarray(x, dtype=float) for x in (t, d, dd, ddd, Fw))
    determined = np.isfinite(Fw)
    d_end = law.d_end_stop
    still = np.abs(dd) <= rate_tol
    at_d0 = (np.abs(d - law.d0) <= length_tol) & still
    at_stop = (np.abs(d - d_end) <= length_tol) & still
    # the rules in order: the first that applies decides
    beyond = d > law.d0 + length_tol
    through = ~beyond & (d < d_end - length_tol)
    free = ~beyond & ~through
    pulls = free & at_d0 & (ddd > rate_tol)
    locked = free & at_d0 & ~pulls & (ddd >= -rate_tol)
    leaving = free & at_d0 & ~pulls & ~locked
    stop = free & ~at_d0 & at_stop
    spring = free & ~at_d0 & ~at_stop
    with np.errstate(invalid="ignore"):
        lock_margin = law.F_pre - Fw
        lock_ok = lock_margin >= -force_tol
        leave_err = np.abs(Fw - law.F_pre)
        leave_ok = leave_err <= force_tol
        stop_margin = Fw - law.F_max
        stop_ok = (stop_margin >= -force_tol) & ((ddd >= -rate_tol) | (stop_margin > force_tol))
        spring_err = np.abs(Fw - law.spring_force(d))
        spring_ok = spring_err <= force_tol
    case = through.astype(np.intp)  # the rules are exclusive: each sample's rule number (beyond: 0)
    for k, rule in enumerate((pulls, locked, leaving, stop, spring), start=2):
        case += k * rule
    ok = (locked & lock_ok) | (leaving & leave_ok) | (stop & stop_ok) | (spring & spring_ok)
    consistent = ok & determined
    margin = np.full(t.shape, -np.inf)
    np.copyto(margin, lock_margin, where=locked)
    np.copyto(margin, np.where(leave_ok, np.inf, -leave_err), where=leaving)
    np.copyto(margin, stop_margin, where=stop)
    np.copyto(margin, -spring_err, where=spring)
    regime = _CASE_REGIME[case]
    reason = _CASE_REASON[case] + (~ok & (case >= 3))
    reason[~determined] = 11
    return LawClassification(t, _texts(_REGIMES, regime), consistent, determined, margin, _texts(_REASONS, reason))


_LOCKED, _SPRING, _END_STOP = 0, 1, 2
_CASE_REGIME = np.array([_SPRING, _END_STOP, _LOCKED, _LOCKED, _SPRING, _END_STOP, _SPRING])
_CASE_REASON = np.array([0, 1, 2, 3, 5, 7, 9])  # the reason of each rule when it holds (+1: when violated)
_REGIMES = np.array([Regime.LOCKED.value, Regime.SPRING.value, Regime.END_STOP.value])
_REASONS = np.array(
    [
        "d > d0: beyond the preload stop",
        "d < d_end_stop: through the end stop",
        "d'' > 0 at d0: pulls through the stop",
        "locked: Fw <= F_pre",
        "locked but Fw > F_pre: the slide would unlock",
        "leaving d0: locking force would exceed F_pre (unlock)",
        "leaving d0 but Fw != F_pre",
        "end stop: Fw >= F_max",
        "at the end stop but Fw < F_max",
        "spring: Fw = F_spring(d)",
        "spring but Fw != F_spring(d)",
        "undetermined: no finite force (parallel singularity)",
    ]
)


def _texts(names: np.ndarray, codes: np.ndarray) -> np.ndarray:
    """names[codes] as a string array as wide as its longest entry."""
    present = np.bincount(codes, minlength=names.size) > 0
    width = max((len(names[c]) for c in np.flatnonzero(present)), default=1)
    return names.astype(f"<U{width}")[codes]


def classify_inverse_dynamics(law: SlideLaw, ft, motion) -> LawClassification:
    """:func:`classify_samples` on an inverse-dynamics result.

    Args:
        ft: a :class:`pus3sp.dynamics.reference.ForceTrajectory` (Fw = ``ft.F4_Q[:, 2]``).
        motion: the :class:`pus3sp.motion.samples.PlatformMotion` it was computed from.
    """
    return classify_samples(law, motion.t, motion.d, motion.dd, motion.ddd, ft.F4_Q[:, 2])
