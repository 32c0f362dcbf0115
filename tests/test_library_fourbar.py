"""The planar four-bar generated from parameters, checked against formulations that share nothing with it.

Independent checks: the textbook crank torque (``fourbar_reference.py``: Norton's closed-form
kinematics and the energy method), Pinocchio's forward constrained dynamics driven by the computed
torque, and the balance of the actuator's power with the rate of mechanical energy. A motion through
a parallel singularity (coupler and rocker aligned, the crank at its dead point) is located and
classified, and one that passes it at rest with no load is a removable singularity with a finite
limit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import fourbar_reference as ref
from closedchain_reference import actuator_power, forward_round_trip, motion, periodic_law, power_balance_errors
from pus3sp.closedchain.forces import trajectory_inverse_dynamics
from pus3sp.closedchain.singular import SingularKind
from pus3sp.library import FourBarParams, Link, build_fourbar

P = FourBarParams()
H = 1e-3  # sample spacing [s]
T = np.arange(0.0, 1.0 + H / 2, H)


def _textbook(p: FourBarParams) -> tuple[ref.FourBar, int]:
    fb = ref.FourBar(
        p.crank.length,
        p.coupler.length,
        p.rocker.length,
        p.ground,
        (p.crank.mass, p.coupler.mass, p.rocker.mass),
        (p.crank.r, p.coupler.r, p.rocker.r),
        (p.crank.I, p.coupler.I, p.rocker.I),
    )
    t2, _t3, t4 = p.assembly()
    # Norton's two closed-form roots are the two assemblies: take the one of the generated linkage.
    for sigma in (1, -1):
        _r3, r4 = ref.positions(fb, np.array([t2]), sigma)
        if abs(math.remainder(float(r4[0]) - t4, 2 * math.pi)) < 1e-9:
            return fb, sigma
    raise AssertionError("no textbook root matches the assembly")


@pytest.fixture(scope="module")
def full_turn():
    """The crank turning a full revolution in 1 s with a superposed oscillation (crank-rocker: no
    singularity)."""
    chain = build_fourbar(P)
    law = periodic_law(["crank"], [0.6], drift=[2 * math.pi])
    return chain, trajectory_inverse_dynamics(chain, motion(["crank"], T, law))


def test_crank_torque_equals_the_textbook_formula(full_turn, measured):
    """Textbook energy method vs. the generic closed-chain solve on every sample: both are exact, so
    they may differ by round-off only (~1e-14 N m here, condition numbers ~4); 1e-8 N m is the bound
    the library promises."""
    _, f = full_turn
    fb, sigma = _textbook(P)
    t2 = P.crank_angle + f.states.x[:, 0]
    T2 = ref.crank_torque(fb, t2, f.states.v[:, 0], f.states.a[:, 0], sigma, (0.0, -P.g))
    assert f.is_valid() and not f.singularities
    assert np.max(np.abs(T2)) > 1.0  # a real load
    measured("fourbar_Nm", np.max(np.abs(f.u[:, 0] - T2)))
    assert np.max(np.abs(f.u[:, 0] - T2)) <= 1e-8


def test_forward_dynamics_with_the_torque_reproduces_the_motion_and_the_pin_force(full_turn):
    """pin.constraintDynamics (proximal, mu = 1e-10: the out-of-plane row is redundant) driven by the
    crank torque alone gives back the accelerations and the determined components of the pin force at
    C. The proximal iterations converge to round-off; a wrong torque of 1e-8 N m would move the
    accelerations by ~1e-7 rad/s^2 (inertia ~0.1 kg m^2): 1e-9 tells."""
    _, f = full_turn
    da, dl = forward_round_trip(f, range(0, len(T), 50))
    assert da <= 1e-9 and dl <= 1e-9


def test_crank_power_equals_the_rate_of_mechanical_energy(full_turn):
    """u q' = d(T + V)/dt (the pin at C does no work, nothing dissipates). dE/dt by five-point differences
    of steps 1 and 2 ms: the mismatch is their truncation error (~1e-6 W against a power of 16 W) and
    shrinks ~16-fold with the step (h^4); a missing or wrong term would leave a mismatch that does not."""
    _, f = full_turn
    assert np.max(np.abs(actuator_power(f))) > 1.0
    fine, coarse = power_balance_errors(f, H)
    assert fine <= 1e-5 and fine <= coarse / 10


def test_redundant_pin_gives_a_unique_torque_and_names_the_undetermined_component(full_turn):
    """A planar loop cut by a spherical joint: the out-of-plane pin force (y) is in the null space of the
    force system at every sample, so it is reported undetermined (NaN) while the torque and the
    in-plane force components are unique (the null space has no component on them)."""
    _chain, f = full_turn
    assert f.undetermined == ("C.fy",)
    assert np.all(np.isnan(f.lam[:, 1])) and np.all(np.isfinite(f.lam[:, [0, 2]]))
    A = np.hstack([np.eye(3)[:, [0]], f.states.J[300].T])  # [S^T J^T] at one sample
    null = np.linalg.svd(A)[2][-1]
    assert abs(null[0]) < 1e-12 and np.allclose(np.abs(null), [0, 0, 1, 0], atol=1e-12)


def test_loop_wrench_on_link2_is_minus_lambda(full_turn):
    _, f = full_turn
    w = f.loop_wrench("C", on="link2")
    np.testing.assert_array_equal(w[:, [0, 2]], -f.lam[:, [0, 2]])


# --- singularities -------------------------------------------------------------------------------

NON_GRASHOF = FourBarParams(
    ground=0.6,
    crank=Link(0.45, 0.5),
    coupler=Link(0.4, 0.6),
    rocker=Link(0.3, 0.4),
    crank_angle=math.radians(80.0),
    branch=1,
)


def _dead_point_rocker_angle(p: FourBarParams) -> float:
    """The rocker's planar angle where coupler and rocker are aligned (B on the ray D -> C beyond C):
    |D + (b + c) e(theta4)| = a, i.e. cos(theta4) = (a^2 - d^2 - (b + c)^2) / (2 d (b + c))."""
    a, b, c, d = p.crank.length, p.coupler.length, p.rocker.length, p.ground
    return math.acos((a**2 - d**2 - (b + c) ** 2) / (2 * d * (b + c)))


def test_parallel_singularity_on_a_rocker_driven_motion_is_located_and_classified():
    """Rocker driven at 0.5 rad/s through the crank's dead point: the crank (the actuator) cannot hold
    the load there; the instant is located between samples to the closed-form time (1e-9 s: the
    root is refined to 1e-12 s, the states converge to 1e-13 rad), classified parallel, and the samples
    around it are flagged while the torque grows like 1 / |t - t_s|."""
    chain = build_fourbar(NON_GRASHOF)
    omega = 0.5
    t4_0 = NON_GRASHOF.assembly()[2]
    t_s = (_dead_point_rocker_angle(NON_GRASHOF) - t4_0) / omega
    t = np.arange(0.0, 0.8 + H / 2, H)

    def law(tt):
        tt = np.asarray(tt, dtype=float)[:, None]
        return omega * tt, omega + 0 * tt, 0 * tt

    f = trajectory_inverse_dynamics(chain, motion(["rocker"], t, law), unknown=["crank"])
    (s,) = f.singularities
    assert s.kind is SingularKind.PARALLEL
    assert abs(s.t_s - t_s) <= 1e-9
    k = int(np.searchsorted(t, t_s))
    assert f.singular[k - 1] == f.singular[k] == "parallel"
    assert s.band_s is not None and s.band_s[0] <= t_s <= s.band_s[1]
    u = np.abs(f.u[:, 0])
    assert u[k] > 30 * np.median(u)  # unbounded at the instant
    far = np.abs(t - t_s) > 0.05
    assert np.all(f.singular[far] == "")


def _rocker_law(q_s: float, t_s: float, omega: float, alpha: float):
    def law(tt):
        tt = np.asarray(tt, dtype=float)[:, None]
        s = tt - t_s
        return q_s + omega * s + 0.5 * alpha * s**2, omega + alpha * s, alpha + 0 * s

    return law


def test_removable_singularity_with_a_consistent_load_gives_the_continuous_limit():
    """The rocker passes the dead point at 0.5 rad/s with the one acceleration alpha* that makes the
    demanded generalized forces lie in the range of the singular force system there (set up from the
    system's left null vector at t_s: the null-space component is affine in alpha). The crossing is of
    first order, so the torque has a finite limit: the sample at t_s is ``removable`` and carries the
    limit of the regular neighbours (a cubic through the samples 1-4 ms away on either side,
    extrapolated to t_s: its own error is ~h^4 times the fourth derivative, ~1e-7 relative here; 1e-6
    relative tells the limit from the minimum-norm point of the singular system, off by O(1))."""
    from pus3sp.closedchain.states import complete_states
    from pus3sp.closedchain.systems import force_systems

    chain = build_fourbar(NON_GRASHOF)
    q_s = _dead_point_rocker_angle(NON_GRASHOF) - NON_GRASHOF.assembly()[2]
    t_s, omega = 0.4, 0.5
    crank = chain.v_indices(["crank"])

    def null_component(alpha: float) -> float:
        st = complete_states(chain, motion(["rocker"], np.array([t_s]), _rocker_law(q_s, t_s, omega, alpha)))
        sy = force_systems(st, crank)
        m = np.linalg.svd(sy.A(0))[0][:, -1]
        return float(m @ sy.b[0])

    f0, f1 = null_component(0.0), null_component(1.0)
    alpha = -f0 / (f1 - f0)
    t = t_s + np.arange(-50, 51) * H
    law = _rocker_law(q_s, t_s, omega, alpha)
    f = trajectory_inverse_dynamics(chain, motion(["rocker"], t, law), unknown=["crank"])
    n = 50
    assert f.singular[n] == "removable" and np.all(np.delete(f.singular, n) == "")
    # theta4 = theta4* again at s = -2 omega / alpha, with the velocity reversed: the demanded forces
    # (quadratic in the velocity) are the same, so that crossing, between samples, is removable too.
    earlier, at_ts = f.singularities
    assert at_ts.kind is SingularKind.REMOVABLE and at_ts.t_s == t[n]
    assert earlier.kind is SingularKind.REMOVABLE and abs(earlier.t_s - (t_s - 2 * omega / alpha)) <= 1e-9
    u = f.u[:, 0]
    assert np.isfinite(u[n])
    for side in (-1, 1):
        near = n + side * np.arange(1, 5)
        coeffs = np.polyfit(np.abs(t[near] - t_s), u[near], 3)
        assert abs(coeffs[-1] - u[n]) <= 1e-6 * max(1.0, abs(u[n]))


def test_dead_point_passed_at_rest_is_not_a_first_order_crossing():
    """Passing the dead point at rest (theta4 = theta4* + k (t - t_s)^3, no gravity) the force system is
    consistent at t_s but the torque grows like 1 / (t - t_s)^2 on both sides: no finite limit exists
    and no number is given; the instant is flagged ``indeterminate`` (the neighbours a finite
    difference needs are singular too)."""
    p = FourBarParams(**{**NON_GRASHOF.__dict__, "g": 0.0})
    chain = build_fourbar(p)
    q_s = _dead_point_rocker_angle(p) - p.assembly()[2]
    t_s, kk = 0.4, 3000.0

    def law(tt):
        tt = np.asarray(tt, dtype=float)[:, None]
        s = tt - t_s
        return q_s + kk * s**3, 3 * kk * s**2, 6 * kk * s

    t = t_s + np.arange(-50, 51) * H
    f = trajectory_inverse_dynamics(chain, motion(["rocker"], t, law), unknown=["crank"])
    n = 50
    assert f.singular[n] == "indeterminate" and np.isnan(f.u[n, 0])
    assert [s.kind for s in f.singularities] == [SingularKind.INDETERMINATE]
    u = np.abs(f.u[:, 0])
    assert 3.5 < u[n - 1] / u[n - 2] < 4.5 and 3.5 < u[n + 1] / u[n + 2] < 4.5  # ~ 1 / s^2


def test_a_chain_is_freed_once_its_user_drops_it():
    """The per-chain caches (layout, pin.Data) hold the chain weakly: completing states and solving
    forces leaves nothing that keeps a dropped chain (its model and data) alive."""
    import gc
    import weakref

    chain = build_fourbar(P)
    trajectory_inverse_dynamics(chain, motion(["crank"], T[:50], periodic_law(["crank"], [0.6], drift=[1.0])))
    alive = weakref.ref(chain)
    del chain
    gc.collect()
    assert alive() is None
