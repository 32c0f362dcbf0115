"""Singular instants of a force trajectory: what they are, how samples around them are flagged.

Shared by both engines (:mod:`pus3sp.dynamics.reference`, :mod:`pus3sp.dynamics.batched`), so they
find, classify and flag the same things with the same :class:`~pus3sp.tolerances.Tolerances`. The
kinds are those of :class:`~pus3sp.dynamics.results.SingularKind`.
"""

from __future__ import annotations

import numpy as np

from pus3sp.dynamics.results import SingularInstant, SingularKind
from pus3sp.errors import SingularityError
from pus3sp.motion.laws import MotionLaw
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances


def kind_of(inconsistency: float, tol: Tolerances = DEFAULT_TOLERANCES) -> SingularKind:
    """``removable`` when the demanded wrench lies in the range of the singular system, else ``parallel``."""
    return SingularKind.REMOVABLE if inconsistency < tol.consistency else SingularKind.PARALLEL


def sign_change_brackets(det_sign: np.ndarray, singular: np.ndarray, config: np.ndarray) -> list[int]:
    """Samples k with a sign change of det between k and k + 1, both regular and in one configuration."""
    return [
        int(k)
        for k in np.flatnonzero(det_sign[:-1] * det_sign[1:] < 0)
        if not singular[k] and not singular[k + 1] and config[k] == config[k + 1]
    ]


def dedupe_instants(instants: list[SingularInstant], t: np.ndarray) -> list[SingularInstant]:
    """Sorted instants, one per kind within half the sample spacing where they lie (the local spacing, so a
    sample inserted at a switch or at the end does not change what is merged elsewhere, and a chunk of a
    run merges what the whole run does)."""
    kept: list[SingularInstant] = []
    for s in sorted(instants, key=lambda s: (s.t_s, s.kind)):
        if kept and abs(s.t_s - kept[-1].t_s) < 0.5 * local_spacing(t, s.t_s) and s.kind == kept[-1].kind:
            continue
        kept.append(s)
    return kept


def local_spacing(t: np.ndarray, t_s: float) -> float:
    """The spacing [s] of the two samples of t (N,) around the time t_s (of the first or last two beyond
    the ends; 1 s for a single sample)."""
    if t.size < 2:
        return 1.0
    k = int(np.clip(np.searchsorted(t, t_s, side="right") - 1, 0, t.size - 2))
    return float(t[k + 1] - t[k])


def flag_parallel_bands(
    instants: list[SingularInstant],
    t: np.ndarray,
    cond: np.ndarray,
    singular: np.ndarray,
    threshold: float = DEFAULT_TOLERANCES.band_cond,
) -> None:
    """Label, in place, the contiguous samples with cond > threshold around each parallel (or unresolved)
    instant with that instant's kind."""
    for s in instants:
        if s.kind not in (SingularKind.PARALLEL, SingularKind.UNRESOLVED):
            continue
        k = int(np.argmin(np.abs(t - s.t_s)))
        for step in (-1, 1):
            j = k if step == 1 else k - 1
            while 0 <= j < cond.size and cond[j] > threshold:
                if not singular[j]:
                    singular[j] = s.kind.value
                j += step


def band_of(
    instant: SingularInstant, t: np.ndarray, singular: np.ndarray, config: np.ndarray | None = None
) -> tuple[float, float] | None:
    """First and last time [s] of the flagged samples contiguous to a parallel instant (or of the run of an
    indeterminate one), within the instant's configuration when ``config`` (N,) is given; None if none."""
    flagged = singular == SingularKind(instant.kind).value
    if config is not None:
        flagged &= config == instant.config
    if instant.kind is SingularKind.INDETERMINATE:  # a run starting at the instant
        k = int(np.argmin(np.abs(t - instant.t_s)))
        if not flagged[k]:
            return None
        hi = k
        while hi + 1 < t.size and flagged[hi + 1]:
            hi += 1
        return float(t[k]), float(t[hi])
    k = int(np.argmin(np.abs(t - instant.t_s)))
    if not (flagged[k] or (k > 0 and flagged[k - 1])):
        return None
    k = k if flagged[k] else k - 1
    lo = hi = k
    while lo > 0 and flagged[lo - 1]:
        lo -= 1
    while hi + 1 < t.size and flagged[hi + 1]:
        hi += 1
    return float(t[lo]), float(t[hi])


def derivative_stencil(
    law: MotionLaw, t: float, config: int, tol: Tolerances = DEFAULT_TOLERANCES
) -> tuple[np.ndarray, np.ndarray]:
    """Times and weights of a finite-difference d/dt at t that stays in one configuration and in the
    law's time span.

    Fourth-order central differences (step ``tol.fd_step_s``) where both sides qualify, else the
    fourth-order one-sided stencil towards the side in the same configuration (step 10 times larger:
    it amplifies round-off more, a larger step balances it). Returns (times (5,), weights (5,)).

    Raises:
        SingularityError: no side of t stays in configuration ``config`` within the law's span.
    """
    lo, hi = law.t_span
    h = tol.fd_step_s
    probe = law(np.array([t - 2 * h, t + 2 * h])).config if lo <= t - 2 * h and t + 2 * h <= hi else None
    if probe is not None and np.all(probe == config):
        return t + h * np.array([-2.0, -1.0, 0.0, 1.0, 2.0]), np.array([1.0, -8.0, 0.0, 8.0, -1.0]) / (12.0 * h)
    h = 10.0 * tol.fd_step_s
    for side in (1.0, -1.0):
        end = t + side * 4 * h
        if lo <= end <= hi and np.all(law(np.array([t + side * h, end])).config == config):
            return t + side * h * np.arange(5.0), side * np.array([-25.0, 48.0, -36.0, 16.0, -3.0]) / (12.0 * h)
    raise SingularityError(
        f"cannot take the limit at the singular sample t = {float(t)!r} s: no side of it stays in "
        f"configuration {int(config)} within the motion's span ({float(lo)!r}, {float(hi)!r}) s for a finite difference"
    )


def group_indeterminate(t: np.ndarray, config: np.ndarray, singular: np.ndarray) -> list[SingularInstant]:
    """One ``indeterminate`` instant per contiguous run of indeterminate samples (within one
    configuration), at the run's first sample; its band is the run (:func:`band_of`)."""
    flagged = singular == SingularKind.INDETERMINATE.value
    out = []
    for k in np.flatnonzero(flagged):
        if k == 0 or not flagged[k - 1] or config[k - 1] != config[k]:
            out.append(SingularInstant(float(t[k]), SingularKind.INDETERMINATE, int(config[k]), float("nan")))
    return out
