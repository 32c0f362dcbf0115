"""The batched engine's two backends (the numba-compiled pass and the pure-numpy fallback) give the
same bits, and its closed-form arithmetic gives the numbers of the generic formulation it replaced."""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp.dynamics import _kernel, batched
from pus3sp.dynamics.kinematics import leg_kinematics, platform_kinematics
from pus3sp.dynamics.wrench import wrench_condition, wrench_matrix
from pus3sp.model.geometry import platform_points
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.params import CaseStudy
from pus3sp.tolerances import DEFAULT_TOLERANCES

needs_numba = pytest.mark.skipif(not _kernel.AVAILABLE, reason="numba is not installed (the numpy path runs)")

LAWS = {
    "case study": CaseStudy(),
    "fine grid": CaseStudy(dt=2e-4, t_end=2.4),
    "held at the singular home pose": CaseStudy(A1=0.0, A2=0.0, A3=0.0, dt=0.01),
}


EPS = np.finfo(float).eps


def _same(a, b) -> None:
    """The two backends agree to the round-off their conditioning allows: both run the same operations, but a
    compiler may fuse or reorder them on another processor, and each sample's solve amplifies a last-bit
    difference by at most its condition number (the ``cond`` of the result, 1-norm): per sample
    |x - y| <= 1e3 eps cond max(1, |x|). NaN, infinities and flags must be the same."""
    cond = getattr(a, "cond", None)
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray):
            assert x.shape == y.shape, name
            if x.dtype.kind != "f":
                assert np.array_equal(x, y), name
                continue
            ok = np.isfinite(x)
            assert np.array_equal(ok, np.isfinite(y)) and np.array_equal(x[~ok], y[~ok], equal_nan=True), name
            scale = np.maximum(1.0, np.abs(np.where(ok, x, 0.0)))
            if cond is not None and x.ndim >= 1 and x.shape[0] == np.shape(cond)[0]:
                c = np.where(np.isfinite(cond), np.maximum(cond, 1.0), 1e9).reshape(-1, *([1] * (x.ndim - 1)))
            else:
                c = np.ones(1)
            bound = 1e3 * EPS * c * scale
            assert np.all(np.abs(np.where(ok, x - y, 0.0)) <= bound), name
        elif name == "singularities":
            assert len(x) == len(y)
            for s, r in zip(x, y):
                assert (s.kind, s.config) == (r.kind, r.config)
                assert abs(s.t_s - r.t_s) <= DEFAULT_TOLERANCES.instant_s * 10
                assert (np.isnan(s.inconsistency) and np.isnan(r.inconsistency)) or abs(
                    s.inconsistency - r.inconsistency
                ) <= 1e-6
        else:
            assert x == y, name


@needs_numba
@pytest.mark.parametrize("name", list(LAWS))
def test_the_compiled_pass_gives_the_numbers_of_the_numpy_path(mech, name):
    """Every operation of the compiled pass is the numpy path's, in the same order: the arrays agree to
    round-off (bit for bit on this machine, to the bound of :func:`_same` on any)."""
    law = CaseStudyLaw(LAWS[name], mech.params)
    motion = law.sample()
    compiled = batched._evaluate(mech, motion, motion.config, kernel=True)
    numpy = batched._evaluate(mech, motion, motion.config, kernel=False)
    _same(compiled, numpy)


@needs_numba
@pytest.mark.parametrize("name", list(LAWS))
def test_the_whole_result_does_not_depend_on_the_backend(mech, monkeypatch, name):
    law = CaseStudyLaw(LAWS[name], mech.params)
    compiled = batched.inverse_dynamics(mech, law)
    monkeypatch.setattr(batched, "_use_kernel", lambda: False)
    _same(compiled, batched.inverse_dynamics(mech, law))


def test_the_compile_time_is_reported_after_the_first_call(mech, case_study):
    batched.inverse_dynamics(mech, case_study.law)
    assert (_kernel.compile_seconds() is not None) == _kernel.AVAILABLE


def _previous_solution(mech, motion):
    """The previous formulation of the 6 x 6 system, written generically: W assembled with np.cross,
    the load with einsum, solved by LU (np.linalg.solve)."""
    p = mech.params
    pk = platform_kinematics(motion, p)
    legs = leg_kinematics(mech, pk, motion.t)
    R, Q = np.array(pk.R), np.array(pk.Q)
    n = len(motion)
    A = Q[:, None, :] + np.einsum("nij,kj->nki", R, platform_points(p))
    e = np.array(legs.e)
    W = np.zeros((n, 6, 6))
    W[:, :3, :3] = np.transpose(e, (0, 2, 1))
    W[:, 3:, :3] = np.transpose(np.cross(A - Q[:, None, :], e), (0, 2, 1)) / p.a
    sq = np.array([0.0, 0.0, p.l0]) - Q
    for k in range(2):
        W[:, :3, 3 + k] = R[:, :, k]
        W[:, 3:, 3 + k] = np.cross(sq, R[:, :, k]) / p.a
    W[:, :3, 5] = R[:, :, 2]
    I_O = R @ p.inertia_matrix @ np.transpose(R, (0, 2, 1))
    om, al = np.array(pk.omega), np.array(pk.alpha)
    b = np.empty((n, 6))
    b[:, :3] = p.m * (np.array(pk.ddQ) + np.array([0.0, 0.0, p.g]))
    cfg2 = motion.config == 2
    b[cfg2, :3] -= mech.slide_law.spring_force(motion.d[cfg2])[:, None] * R[cfg2, :, 2]
    b[:, 3:] = (np.einsum("nij,nj->ni", I_O, al) + np.cross(om, np.einsum("nij,nj->ni", I_O, om))) / p.a
    return np.linalg.solve(W, b[..., None])[..., 0]


def test_the_closed_form_solve_gives_the_numbers_of_the_generic_formulation(mech, case_study):
    """x from the closed form against LU on the generic matrix, over the regular samples of the case
    study: both are backward stable, so they differ by rounding amplified by the conditioning,
    |dx| <= c u cond |x| (u = 1.1e-16, c a small constant). On the well-conditioned samples
    (cond < 300) that is <= 1e-12 relative; beyond it the bound grows with cond (measured: 1e-15 cond)."""
    motion = case_study.motion
    new = batched._evaluate(mech, motion, motion.config, kernel=False)
    x = _previous_solution(mech, motion)
    regular = new.cond < DEFAULT_TOLERANCES.singular_cond
    scale = np.maximum(1.0, np.max(np.abs(x), axis=1))
    err = np.max(np.abs(new.x - x), axis=1) / scale
    well = new.cond < DEFAULT_TOLERANCES.well_conditioned_cond
    assert well.sum() > 3000
    assert np.max(err[well]) <= 1e-12
    assert np.all(err[regular] <= 1e-14 * new.cond[regular])


def test_the_closed_form_condition_number_is_the_1_norm_one(mech, case_study):
    """cond = ||W||_1 ||W^-1||_1 from the closed-form inverse equals the value from np.linalg.inv to
    the inverse's rounding (relative 1e-15 cond at most; 1e-12 on the well-conditioned samples)."""
    motion = case_study.motion
    pk = platform_kinematics(motion, mech.params)
    W = wrench_matrix(mech.params, pk, leg_kinematics(mech, pk, motion.t))
    closed = wrench_condition(W)
    ok = closed < DEFAULT_TOLERANCES.singular_cond
    generic = wrench_condition(W[ok], np.linalg.inv(W[ok]))
    rel = np.abs(closed[ok] / generic - 1.0)
    assert np.max(rel[closed[ok] < 300]) <= 1e-12
    assert np.all(rel <= 1e-15 * closed[ok])


def test_batched_stencils_are_those_of_derivative_stencil(mech, case_study):
    from pus3sp.dynamics.singularities import derivative_stencil

    law = case_study.law
    t = np.array([0.0, 1e-5, 3e-5, 0.5, 1.0, 2.0 - 1e-5, 2.0, 2.0 + 2e-5, 3.0, 4.0 - 1e-5, 4.0])
    config = law(t).config
    times, weights = batched._stencils(law, t, config, DEFAULT_TOLERANCES)
    for j in range(t.size):
        ref_t, ref_w = derivative_stencil(law, float(t[j]), int(config[j]), DEFAULT_TOLERANCES)
        assert np.array_equal(times[j], ref_t) and np.array_equal(weights[j], ref_w), t[j]


def test_the_backend_is_chosen_by_the_runs_length():
    assert batched.backend_for(batched.KERNEL_MIN_SAMPLES - 1)[0] == "numpy"
    expected = "numba" if _kernel.AVAILABLE else "numpy"
    assert batched.backend_for(batched.KERNEL_MIN_SAMPLES)[0] == expected


def test_the_numpy_backend_never_runs_the_compiled_pass(mech, monkeypatch):
    """backend="numpy" holds for every evaluation of a run: the samples, the stencils of the removable
    instants and the location of the parallel ones (a fine grid has all three)."""
    law = CaseStudyLaw(LAWS["case study"], mech.params)
    default = batched.inverse_dynamics(mech, law)

    def compiled(*args, **kwargs):
        raise AssertionError("the compiled pass ran")

    monkeypatch.setattr(batched, "_evaluate_kernel", compiled)
    result = batched.inverse_dynamics(mech, law, backend="numpy")
    assert {s.kind for s in result.singularities} >= {"removable", "parallel"}
    _same(result, default)


def test_an_unknown_backend_is_refused(mech):
    from pus3sp.errors import InputError

    law = CaseStudyLaw(LAWS["case study"], mech.params)
    with pytest.raises(InputError, match="backend = 'gpu'"):
        batched.inverse_dynamics(mech, law, backend="gpu")
