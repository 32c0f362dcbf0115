"""Long case-study runs: chunks of samples computed by the batched engine, in one process or on Dask.

A run of N samples is cut into chunks of ``chunk`` samples. Each chunk is computed with ``margin``
extra samples on either side, widened until neither edge of the computed window lies in a
high-conditioning region (cond > Tolerances.band_cond), so that singular instants near its edges and the
flagged bands around them are seen exactly as in one piece; only the chunk's own samples are kept. Chunks are yielded in
order, and at most twice as many as there are workers are in flight (:meth:`pus3sp.studies.cluster.Engine.imap`),
so memory stays bounded whatever N is. The result does not depend on the number of workers: each chunk
is computed by the same deterministic function, :func:`chunk_task`, in this process or in a Dask worker.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from pus3sp.dynamics.batched import inverse_dynamics
from pus3sp.dynamics.results import ForceTrajectory
from pus3sp.errors import InputError
from pus3sp.model.mechanism import Mechanism, build_mechanism
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import MechanismParams, RunConfig
from pus3sp.studies.case_study import CaseStudyResult
from pus3sp.studies.cluster import Engine, connect
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances

DEFAULT_CHUNK = 20_000
DEFAULT_MARGIN = 64
#: The widest margin a chunk's window grows to [samples]: the window stays within 2 MAX_MARGIN + chunk
#: samples (bounded memory). A high-conditioning region longer than that is flagged within the window only.
MAX_MARGIN = 20_000


@dataclass(frozen=True)
class ChunkSpec:
    """Samples [start, stop) of a run of ``n`` samples, computed with ``margin`` samples around them."""

    start: int
    stop: int
    n: int
    margin: int


def chunk_specs(n: int, chunk: int = DEFAULT_CHUNK, margin: int | None = None) -> Iterator[ChunkSpec]:
    """The chunks of a run of n samples, one at a time (never a list of all of them: n may be huge)."""
    if chunk < 1:
        raise InputError(f"chunk = {chunk} must be >= 1")
    margin = DEFAULT_MARGIN if margin is None else margin
    return (ChunkSpec(k, min(k + chunk, n), n, margin) for k in range(0, n, chunk))


def n_samples(config: RunConfig) -> int:
    """Number of samples of the case study of ``config``."""
    return CaseStudyLaw(config.case_study, config.mechanism).n_samples


def compute_chunk(
    config: RunConfig,
    spec: ChunkSpec,
    mech: Mechanism | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
    backend: str | None = None,
) -> CaseStudyResult:
    """The case study's samples [spec.start, spec.stop) by the batched engine (``backend``: see
    :func:`pus3sp.dynamics.batched.inverse_dynamics`)."""
    mech = mech or build_mechanism(config.mechanism)
    cs = config.case_study
    law = CaseStudyLaw(cs, mech.params)
    margin = max(1, spec.margin)
    while True:
        lo, hi = max(0, spec.start - margin), min(spec.n, spec.stop + margin)
        motion = law.sample(law.sample_slice(lo, hi))
        ft = inverse_dynamics(mech, law, motion.t, tol=tol, backend=backend)
        open_lo = lo > 0 and ft.cond[0] > tol.band_cond
        open_hi = hi < spec.n and ft.cond[-1] > tol.band_cond
        if not (open_lo or open_hi) or margin >= MAX_MARGIN:
            break
        margin = min(4 * margin, MAX_MARGIN)  # a band may continue beyond the window: look further, within bounds
    keep = slice(spec.start - lo, spec.stop - lo)
    # the chunk owns the instants from halfway between its first sample and the one before it to halfway
    # between its last sample and the next (the samples need not be evenly spaced: t_switch, t_end)
    t = motion.t
    t0 = 0.5 * (t[spec.start - lo - 1] + t[spec.start - lo]) if spec.start > 0 else -np.inf
    t1 = 0.5 * (t[spec.stop - lo - 1] + t[spec.stop - lo]) if spec.stop < spec.n else np.inf
    mine = tuple(s for s in ft.singularities if t0 <= s.t_s < t1)
    return CaseStudyResult(config, mech, motion.at(keep), ft.select(keep, mine))


@functools.lru_cache(maxsize=8)
def cached_mechanism(params: MechanismParams) -> Mechanism:
    """The mechanism of ``params``, built once per process (a worker computes many chunks of one run)."""
    return build_mechanism(params)


def chunk_task(
    config: RunConfig, spec: ChunkSpec, backend: str | None = None
) -> tuple[PlatformMotion, ForceTrajectory]:
    """One chunk as a task: its motion and forces (plain arrays; the Pinocchio model stays in the worker)."""
    result = compute_chunk(config, spec, cached_mechanism(config.mechanism), backend=backend)
    return result.motion, result.forces


def iter_case_study(
    config: RunConfig,
    *,
    chunk: int = DEFAULT_CHUNK,
    jobs: int = 1,
    margin: int | None = None,
    engine: Engine | None = None,
    backend: str | None = None,
) -> Iterator[CaseStudyResult]:
    """Yield the case study chunk by chunk, in order (``backend``: the batched engine's, ``"numba"`` or
    ``"numpy"``, None: numba where installed; :func:`pus3sp.dynamics.batched.backend_for` chooses by length).

    The chunks run on ``engine`` if given, else on :func:`pus3sp.studies.cluster.connect` ``(jobs)``: this
    process when ``jobs`` is 1, a local Dask cluster of ``jobs`` worker processes otherwise (closed when
    the iteration ends). The chunks are bit-identical whatever the engine.
    """
    if jobs < 1:
        raise InputError(f"jobs = {jobs} must be >= 1")
    specs = chunk_specs(n_samples(config), chunk, margin)
    mech = build_mechanism(config.mechanism)
    own = engine is None
    runner = connect(jobs) if engine is None else engine
    try:
        for motion, forces in runner.imap(chunk_task, ((config, spec, backend) for spec in specs)):
            yield CaseStudyResult(config, mech, motion, forces)
    finally:
        if own:
            runner.close()


def concatenate(chunks: list[CaseStudyResult]) -> CaseStudyResult:
    """One result from consecutive chunks (for runs that fit in memory)."""
    first = chunks[0]
    forces = ForceTrajectory.concatenate([c.forces for c in chunks])
    mos = [c.motion for c in chunks]
    motion = PlatformMotion(
        *(
            np.concatenate([getattr(m, name) for m in mos])
            for name in ("t", "phi", "dphi", "ddphi", "d", "dd", "ddd", "config")
        )
    )
    return CaseStudyResult(first.config, first.mechanism, motion, forces)
