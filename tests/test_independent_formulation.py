"""The package's inverse dynamics against an independent Newton-Euler formulation (no Pinocchio).

The reference, ``newton_euler_reference.py``, writes the platform's Newton-Euler equations and the
sliders' vertical equations directly from DESIGN.md, so a shared mistake is unlikely: it shares
only the parameter containers with the package.
"""

from __future__ import annotations

import numpy as np
import pytest

from newton_euler_reference import (
    PRINTED_EQ17,
    case_study_sample,
    energy,
    extrapolated_limit,
    input_power,
    kinematics,
    platform_system,
    solve,
)
from pus3sp.dynamics import engines
from pus3sp.dynamics.reference import inverse_dynamics
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.params import CaseStudy, MechanismParams

FORCE_TOL_N = 1e-8  # the agreement requirement (N for forces, N m for the moment M4)
COND_MAX = 1e6  # beyond: a sample next to a parallel singularity, where rounding is amplified by cond
GRID_STEP_S = 0.007  # subsampled case-study grid, 0 .. 4 s
# (instant, side of the limit): R = I at t = 0..4 s; t = 2 s opens configuration 2 (limit from the right),
# t = 4 s ends the run (limit from the left).
REMOVABLE_INSTANTS_S = ((0.0, +1.0), (1.0, +1.0), (2.0, +1.0), (3.0, +1.0), (4.0, -1.0))


def _package_vector(ft, n: int) -> np.ndarray:
    """Same layout as newton_euler_reference.Forces.vector: Fd, f, F4_Q, M4_Q, F_ext."""
    return np.concatenate([ft.Fd[n], ft.rod_force[n], ft.F4_Q[n], ft.M4_Q[n], [ft.F_ext[n]]])


@pytest.fixture(scope="module")
def case():
    params, cs = MechanismParams(), CaseStudy()
    return params, cs, build_mechanism(params)


@pytest.fixture(scope="module")
def trajectory(case):
    params, cs, mech = case
    t = np.arange(0.0, cs.t_end + 1e-12, GRID_STEP_S)
    return inverse_dynamics(mech, CaseStudyLaw(cs, params), t)


@pytest.fixture(scope="module")
def singular_instants(case):
    params, cs, mech = case
    t = np.array([t_s for t_s, _ in REMOVABLE_INSTANTS_S])  # the case study's time range, 0 .. 4 s
    return inverse_dynamics(mech, CaseStudyLaw(cs, params), t)


def test_package_agrees_with_newton_euler_at_regular_samples(case, trajectory, measured):
    """Fd, rod forces, (Fu, Fv, Fw), M4 and F_ext equal the Newton-Euler solution to <= 1e-8 N.

    Both solve the same physics (massless rods, middle-leg force through S, spring in
    configuration 2); at regular samples with cond <= 1e6 rounding alone (~1e-16 * cond * |F|,
    |F| <= a few hundred N) stays below 1e-10 N, so 1e-8 N leaves room without hiding a
    modelling difference (the smallest physical terms, e.g. the rotary inertia, are ~1e-2 N).
    """
    params, cs, _ = case
    ft = trajectory
    regular = (ft.singular == "") & (ft.cond <= COND_MAX)
    assert regular.sum() > 500, "too few regular samples were compared"
    errors = []
    for n in np.nonzero(regular)[0]:
        ref = solve(params, case_study_sample(cs, params, float(ft.t[n])))
        errors.append(np.abs(ref.vector() - _package_vector(ft, n)))
        assert ft.F_spring[n] == pytest.approx(ref.F_spring, abs=FORCE_TOL_N)
    errors = np.array(errors)
    measured("newton_euler_N", np.max(errors))
    measured("newton_euler_samples", len(errors))
    assert np.max(errors) <= FORCE_TOL_N, (
        f"max |package - Newton-Euler| = {np.max(errors):.3e} N at t = "
        f"{ft.t[np.nonzero(regular)[0][np.argmax(np.max(errors, axis=1))]]} s"
    )


@pytest.mark.parametrize("beta", [np.pi / 3, -0.4])
def test_twisted_attachment_points_agree_with_newton_euler(beta):
    """The attachment twist beta (A_i at azimuth sigma_i + beta in {Q}) in the reference engine, the batched
    engine and the independent formulation: the same <= 1e-8 N over the case study's regular samples
    (longer rods, l1 = 0.5 m, so that the twisted legs reach; the bound is derived above)."""
    params, cs = MechanismParams(beta=beta, l1=0.5), CaseStudy()
    mech = build_mechanism(params)
    t = np.arange(0.0, cs.t_end + 1e-12, 4 * GRID_STEP_S)
    for engine in ("reference", "fast"):
        ft = engines.inverse_dynamics(mech, CaseStudyLaw(cs, params), t, engine=engine)
        regular = (ft.singular == "") & (ft.cond <= COND_MAX)
        assert regular.sum() > 100 and set(ft.config[regular]) == {1, 2}
        worst = max(
            np.max(
                np.abs(solve(params, case_study_sample(cs, params, float(ft.t[n]))).vector() - _package_vector(ft, n))
            )
            for n in np.nonzero(regular)[0]
        )
        assert worst <= FORCE_TOL_N, (engine, worst)


def test_both_configurations_are_compared(trajectory):
    """The comparison above covers the locked slide (config 1) and the spring-loaded slide (config 2)."""
    regular = (trajectory.singular == "") & (trajectory.cond <= COND_MAX)
    assert set(trajectory.config[regular]) == {1, 2}
    assert np.max(np.abs(trajectory.F_ext[regular & (trajectory.config == 2)])) > 1.0


@pytest.mark.parametrize(("t_s", "side"), REMOVABLE_INSTANTS_S)
def test_removable_singular_instant_gives_the_regular_side_limit(case, singular_instants, t_s, side, measured):
    """At R = I the force system is rank-deficient; the package must give the limit of the forces.

    Reference: the Newton-Euler solution at t_s + side k h (k = 1..8, h = 1 ms, on the side that
    stays in the sample's configuration and the run: t = 2 s belongs to configuration 2, its
    limit is from the right; t = 4 s from the left),
    polynomially extrapolated to h -> 0. The extrapolation's own error estimate (difference from
    the 7-point value) is ~1e-12 N, rounding ~1e-16 * cond(1/h ~ 1e3) * |F|; the package takes the
    limit with 1e-5 s finite differences (~1e-10 N), so 1e-8 N is a safe bound. The minimum-norm
    least-squares point of the same singular system is 2-9 N away: the test tells them apart.
    """
    params, cs, _ = case
    ft = singular_instants
    n = REMOVABLE_INSTANTS_S.index((t_s, side))
    assert ft.singular[n] == "removable"
    pkg = _package_vector(ft, n)

    def fn(tt: float) -> np.ndarray:
        return solve(params, case_study_sample(cs, params, tt)).vector()

    limit, estimate = extrapolated_limit(fn, t_s, side, 1e-3, 8)
    assert estimate < 1e-10
    err = np.max(np.abs(pkg - limit))
    measured("removable_limit_N", err)
    assert err <= FORCE_TOL_N, f"|package - limit| = {err:.3e} N"

    s = case_study_sample(cs, params, t_s)
    A, b = platform_system(params, s, kinematics(params, s))
    x_min_norm, *_ = np.linalg.lstsq(A, b, rcond=1e-10)
    assert np.max(np.abs(x_min_norm[:3] - limit[3:6])) > 0.1, "min-norm point coincides with the limit"


def test_printed_eq17_breaks_the_power_balance(case, measured):
    """Without the middle leg's moment (S - Q) x F4 (paper's eq. (17) as printed), power does not balance.

    Power balance: sum Fd_i p_i' + (F_spring + F_ext) d' = dE/dt (rods massless; the middle leg's
    force passes through the fixed point S and does work only through the slide). dE/dt by central
    differences, h = 1e-5 s, of the analytic energy: truncation h^2/6 |E'''| ~ 1e-10/6 * 3e3 W/s^2
    ~ 5e-8 W, rounding ~ eps |E| / h ~ 5e-10 W; tolerance 1e-6 W. The correct formulation stays
    within it, the printed one misses by watts.
    """
    params, cs, _ = case
    h = 1e-5
    t = np.arange(0.0035, cs.t_end - 0.001, GRID_STEP_S)
    t = t[np.abs(t - cs.t_switch) > 2 * h]  # E'' jumps at the switch
    res_ok, res_printed = [], []
    for tt in t:
        s = case_study_sample(cs, params, tt)
        right = solve(params, s)
        if right.cond > COND_MAX:
            continue
        dE = (
            energy(params, case_study_sample(cs, params, tt + h))
            - energy(params, case_study_sample(cs, params, tt - h))
        ) / (2 * h)
        res_ok.append(input_power(params, s, right) - dE)
        res_printed.append(input_power(params, s, solve(params, s, PRINTED_EQ17)) - dE)
    assert len(res_ok) > 500
    measured("printed_eq17_W", np.max(np.abs(res_printed)))
    assert np.max(np.abs(res_ok)) <= 1e-6
    assert np.max(np.abs(res_printed)) > 1.0


def test_gravity_parameter_is_honoured():
    """With g = 3.71 m/s^2 (a non-default value) the package must still agree with Newton-Euler to 1e-8 N.

    Gravity enters linearly (m g, m_d g); a model that keeps 9.81 differs by ~ (9.81 - 3.71) * masses ~ 10 N.
    """
    params, cs = MechanismParams(g=3.71), CaseStudy()
    mech = build_mechanism(params)
    t = np.array([0.3, 2.4])
    ft = inverse_dynamics(mech, CaseStudyLaw(cs, params), t)
    for n, tt in enumerate(t):
        ref = solve(params, case_study_sample(cs, params, float(tt)))
        assert np.max(np.abs(ref.vector() - _package_vector(ft, n))) <= FORCE_TOL_N
