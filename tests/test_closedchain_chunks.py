"""The closed-chain engine in chunks of samples (issue 24, item 2): the chunked run is the one-shot run.

The slider-crank of tests/test_closedchain_dead_centre.py is driven into top dead centre at t = 0.5 s (sample
200 of 401): a branch point of the closure, a parallel instant located between samples. Windows of 205 and
215 samples put a window's end 4 and 14 samples after it, so that the dead centre falls in the samples a
window holds but does not yield (found again by the next one) or just before a boundary; windows of 56 (the
fewest) cut the motion nine times.
"""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp.closedchain import load_closed_chain, trajectory_inverse_dynamics
from pus3sp.closedchain.chunks import MIN_CHUNK, chunk_size, inverse_dynamics_in_chunks
from pus3sp.closedchain.forces import bytes_per_sample
from pus3sp.closedchain.motion import JointMotion
from pus3sp.errors import InputError
from pus3sp.library import build_fourbar
from test_closedchain_dead_centre import L_C, SLIDER_CRANK, slider_law

EPS = float(np.finfo(float).eps)


@pytest.fixture(scope="module")
def chain():
    return load_closed_chain(SLIDER_CRANK)


@pytest.fixture(scope="module")
def motion():
    return JointMotion.from_function(["slider_joint"], np.linspace(0.0, 1.0, 401), slider_law)


@pytest.fixture(scope="module")
def one_shot(chain, motion):
    return trajectory_inverse_dynamics(chain, motion)


@pytest.fixture(scope="module", params=[MIN_CHUNK, 205, 215])
def chunks(request, chain, motion):
    return list(inverse_dynamics_in_chunks(chain, motion, chunk_samples=request.param))


def _joined(chunks, name):
    return np.concatenate([getattr(c, name) for c in chunks])


def test_the_chunks_yield_every_sample_once_in_time_order(chunks, motion):
    assert len(chunks) > 1
    assert np.array_equal(_joined(chunks, "t"), motion.t)


def test_every_sample_is_flagged_as_in_one_run(chunks, one_shot):
    assert np.array_equal(_joined(chunks, "singular"), one_shot.singular)


def test_the_dead_centre_is_located_once_as_in_one_run(chunks, one_shot):
    """Both runs locate the instant within 1e-6 s of the dead centre (tests/test_closedchain_dead_centre.py),
    hence within 2e-6 s of each other; it is reported by one chunk only, with its kind."""
    found = [s for c in chunks for s in c.singularities]
    (expected,) = one_shot.singularities
    assert len(found) == 1 and found[0].kind == expected.kind
    assert abs(found[0].t_s - expected.t_s) <= 2e-6


def test_the_branch_point_is_reported_once_with_the_same_branches(chunks, one_shot):
    """The branch taken and the other one at the first sample after the fold: the closure's precision (1e-9
    rad) apart at most, as each is within that of the textbook."""
    found = [b for c in chunks for b in c.branch_points]
    (expected,) = one_shot.branch_points
    assert len(found) == 1 and found[0].t_sample_s == expected.t_sample_s
    assert found[0].joints == expected.joints
    for j, value in expected.taken.items():
        assert abs(found[0].taken[j] - value) <= 2e-9
    assert found[0].other is not None and expected.other is not None
    for j, value in expected.other.items():
        assert abs(found[0].other[j] - value) <= 2e-9


def test_the_chunks_keep_the_branch_the_one_run_takes(chunks, one_shot):
    """After the dead centre the crank goes on to the mirror assembly mode in both runs: the joint values agree
    to the closure's precision (1e-9 rad each, from the textbook), the sample on the fold (a double root,
    known to ~sqrt(eps) only) excepted."""
    off = np.abs(np.concatenate([c.states.q for c in chunks]) - one_shot.states.q)
    off[200] = 0.0
    assert off.max() <= 2e-9


def test_the_forces_equal_the_one_run_to_a_bound_from_the_conditioning(chunks, one_shot):
    """Each run's force is within 10 cond^3 (res / L + eps) |u|_max of the exact one at every unflagged sample
    (the bound tests/test_closedchain_dead_centre.py derives and checks against the textbook; res the
    sample's closure residual), so the two are within twice that of each other (measured: at most 0.04 of
    it, next to the dead centre)."""
    u = _joined(chunks, "u")[:, 0]
    regular = one_shot.singular == ""
    res = np.maximum(
        np.concatenate([c.states.closure_residual for c in chunks]).max(axis=1),
        one_shot.states.closure_residual.max(axis=1),
    )
    peak = float(np.max(np.abs(one_shot.u[regular])))
    bound = 2.0 * 10.0 * one_shot.cond**3 * (res / L_C + EPS) * peak
    assert np.all(np.abs(u[regular] - one_shot.u[regular, 0]) <= bound[regular])
    assert np.all(np.isnan(u[~regular]))


def test_a_regular_motion_in_chunks_equals_one_run_to_a_bound_from_the_conditioning():
    """The four-bar far from any singularity (cond below 3): the same bound as at the dead centre, 2 x 10 cond^3
    (res / L + eps) times the largest force (L: the mechanism's size), on the actuator's and the cut forces
    (measured: 0.04 of it)."""
    from pus3sp.closedchain.workspace import chain_layout

    chain = build_fourbar()

    def law(t):
        t = np.asarray(t)[:, None]
        return 0.3 * np.sin(2 * t), 0.6 * np.cos(2 * t), -1.2 * np.sin(2 * t)

    motion = JointMotion.from_function(["crank"], np.linspace(0.0, 3.0, 600), law)
    one = trajectory_inverse_dynamics(chain, motion)
    parts = list(inverse_dynamics_in_chunks(chain, motion, chunk_samples=100))
    assert len(parts) >= 6
    res = np.maximum(
        np.concatenate([c.states.closure_residual for c in parts]).max(axis=1), one.states.closure_residual.max(axis=1)
    )
    scale = max(float(np.max(np.abs(one.u))), float(np.nanmax(np.abs(one.lam))))
    bound = 20.0 * one.cond**3 * (res / chain_layout(chain).scale + EPS) * scale
    assert np.all(np.abs(_joined(parts, "u") - one.u)[:, 0] <= bound)
    lam = _joined(parts, "lam")
    assert np.array_equal(np.isnan(lam), np.isnan(one.lam))
    assert np.all(np.nanmax(np.abs(lam - one.lam), axis=1) <= bound)


def test_a_motion_out_of_time_order_is_yielded_in_time_order(chain, motion, one_shot):
    """The samples reversed: the chunks come in time order, flagged as the ordered run's."""
    back = motion.take(np.arange(len(motion))[::-1])
    parts = list(inverse_dynamics_in_chunks(chain, back, chunk_samples=MIN_CHUNK))
    assert np.array_equal(_joined(parts, "t"), motion.t)
    assert np.array_equal(_joined(parts, "singular"), one_shot.singular)


def test_a_window_below_the_fewest_samples_is_refused(chain, motion):
    with pytest.raises(InputError, match=f"at least {MIN_CHUNK} samples"):
        next(inverse_dynamics_in_chunks(chain, motion, chunk_samples=MIN_CHUNK - 1))


def test_the_window_is_what_the_memory_budget_affords(chain):
    per = bytes_per_sample(chain, 1)
    assert chunk_size(chain, 1, budget_bytes=1000.5 * per) == 1000


def test_a_machine_that_cannot_hold_the_fewest_samples_is_refused_naming_the_memory(chain, monkeypatch):
    import pus3sp.resources

    monkeypatch.setattr(pus3sp.resources, "available_memory_bytes", lambda: 1000)
    with pytest.raises(InputError, match="would need about"):
        chunk_size(chain, 1)


def test_a_chunk_boundary_lies_next_to_the_dead_centre(chunks):
    """The windows chosen put a boundary (a chunk's last sample) within 16 samples of the dead centre (sample
    200), never on it or within CUT_MARGIN of it."""
    from pus3sp.closedchain.chunks import CUT_MARGIN

    ends = np.cumsum([len(c) for c in chunks])[:-1] - 1
    gap = np.abs(ends - 200)
    assert gap.min() <= 16 and gap.min() > CUT_MARGIN


def test_a_window_with_every_sample_flagged_has_no_quiet_sample_to_end_at(one_shot):
    from dataclasses import replace

    from pus3sp.closedchain.chunks import quiet_cut

    flagged = replace(one_shot, singular=np.full(len(one_shot), "indeterminate", dtype=object).astype(str))
    assert quiet_cut(flagged, 0) is None


def test_a_window_ends_beyond_a_singular_samples_stencil_reach(one_shot):
    """With the samples spaced 1e-5 s, finer than a one-sided derivative stencil's reach (40 fd steps = 4e-4 s:
    40 samples), a window of 236 samples of the dead-centre run does not end within 40 samples before the
    flagged sample 200 (the next window, starting HALO before its end, would take another stencil there than
    one run) nor after it (no room left for the reach in this window): it ends before sample 160."""
    from dataclasses import replace

    from pus3sp.closedchain.chunks import quiet_cut

    dense = replace(
        one_shot,
        states=replace(one_shot.states, t=1e-5 * np.arange(len(one_shot))),
        singularities=(),
        branch_points=(),
    )
    c = quiet_cut(dense.take(np.arange(0, 236), None), 0)
    assert c is not None and c + 40 < 200


def test_a_window_without_a_quiet_sample_is_doubled(chain, motion, one_shot, monkeypatch):
    """Where the first window offers no sample to end at, the run takes one twice as long from the same start:
    the samples still come once each, flagged as in one run."""
    import pus3sp.closedchain.chunks as chunks

    calls: list[int] = []
    real = chunks.quiet_cut

    def first_refused(forces, lowest, tol=chunks.DEFAULT_TOLERANCES):
        calls.append(len(forces))
        return None if len(calls) == 1 else real(forces, lowest, tol)

    monkeypatch.setattr(chunks, "quiet_cut", first_refused)
    parts = list(chunks.inverse_dynamics_in_chunks(chain, motion, chunk_samples=100))
    assert calls[:2] == [100, 200]
    assert np.array_equal(_joined(parts, "t"), motion.t)
    assert np.array_equal(_joined(parts, "singular"), one_shot.singular)
