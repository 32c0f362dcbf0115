"""Singular instants of a force trajectory: what they are, how samples around them are flagged.

Shared by both engines (:mod:`pus3sp.dynamics.reference`, :mod:`pus3sp.dynamics.batched`), so they find
and flag the same things. Kinds: ``removable`` (consistent rank loss: the forces have a finite limit),
``parallel`` (inconsistent: the forces are unbounded), ``unresolved`` (a sign change of det A between
two samples, with no motion function to locate and classify it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pus3sp.closedchain.singular import CONSISTENCY_TOL, PARALLEL, REMOVABLE

UNRESOLVED = "unresolved"
COND_BAND = 3e3  # wrench-matrix 1-norm cond above which a sample next to a parallel singularity is flagged


@dataclass(frozen=True)
class SingularInstant:
    """A rank loss of the force system: time [s], kind, configuration, inconsistency |M^T b|/|b|."""

    t_s: float
    kind: str
    config: int
    inconsistency: float


def kind_of(inconsistency: float) -> str:
    """``removable`` when the demanded wrench lies in the range of the singular system, else ``parallel``."""
    return REMOVABLE if inconsistency < CONSISTENCY_TOL else PARALLEL


def sign_change_brackets(det_sign: np.ndarray, singular: np.ndarray, config: np.ndarray) -> list[int]:
    """Samples k with a sign change of det between k and k + 1, both regular and in one configuration."""
    return [int(k) for k in np.flatnonzero(det_sign[:-1] * det_sign[1:] < 0)
            if not singular[k] and not singular[k + 1] and config[k] == config[k + 1]]


def dedupe_instants(instants: list[SingularInstant], t: np.ndarray) -> list[SingularInstant]:
    """Sorted instants, one per kind within half a sample spacing."""
    dt = float(np.min(np.diff(t))) if t.size > 1 else 1.0
    kept: list[SingularInstant] = []
    for s in sorted(instants, key=lambda s: (s.t_s, s.kind)):
        if kept and abs(s.t_s - kept[-1].t_s) < 0.5 * dt and s.kind == kept[-1].kind:
            continue
        kept.append(s)
    return kept


def flag_parallel_bands(instants: list[SingularInstant], t: np.ndarray, cond: np.ndarray,
                        singular: np.ndarray, threshold: float = COND_BAND) -> None:
    """Label, in place, the contiguous samples with cond > threshold around each parallel (or unresolved)
    instant with that instant's kind."""
    for s in instants:
        if s.kind not in (PARALLEL, UNRESOLVED):
            continue
        k = int(np.argmin(np.abs(t - s.t_s)))
        for step in (-1, 1):
            j = k if step == 1 else k - 1
            while 0 <= j < cond.size and cond[j] > threshold:
                if not singular[j]:
                    singular[j] = s.kind
                j += step


def band_of(instant: SingularInstant, t: np.ndarray, singular: np.ndarray) -> tuple[float, float] | None:
    """First and last time [s] of the flagged samples contiguous to a parallel instant, or None."""
    k = int(np.argmin(np.abs(t - instant.t_s)))
    flagged = singular == instant.kind
    if not (flagged[k] or (k > 0 and flagged[k - 1])):
        return None
    k = k if flagged[k] else k - 1
    lo = hi = k
    while lo > 0 and flagged[lo - 1]:
        lo -= 1
    while hi + 1 < t.size and flagged[hi + 1]:
        hi += 1
    return float(t[lo]), float(t[hi])
