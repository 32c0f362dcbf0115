"""The planar five-bar generated from parameters (two actuated cranks), checked independently.

Independent checks: Lagrange's equations written in numpy (``fivebar_reference.py``), Pinocchio's
forward constrained dynamics driven by the computed torques, and the power balance. A motion driven
by one leg that aligns the two distal links (a parallel singularity of the actuated cranks) is located
against the closed-form instant and classified.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import fivebar_reference as ref
from closedchain_reference import forward_round_trip, motion, periodic_law, power_balance_errors
from pus3sp.closedchain.forces import trajectory_inverse_dynamics
from pus3sp.closedchain.singular import SingularKind
from pus3sp.library import FiveBarParams, build_fivebar

P = FiveBarParams()
H = 1e-3
T = np.arange(0.0, 1.0 + H / 2, H)
CRANKS = ("crank1", "crank2")


def _lagrange(p: FiveBarParams) -> ref.FiveBar:
    links = (p.crank1, p.distal1, p.crank2, p.distal2)
    return ref.FiveBar(
        p.ground,
        p.crank1.length,
        p.crank2.length,
        p.distal1.length,
        p.distal2.length,
        tuple(k.mass for k in links),
        tuple(k.r for k in links),
        tuple(k.I for k in links),
    )


@pytest.fixture(scope="module")
def oscillation():
    chain = build_fivebar(P)
    law = periodic_law(CRANKS, [0.35, -0.3], omega=2 * math.pi)
    return chain, trajectory_inverse_dynamics(chain, motion(CRANKS, T, law))


def test_crank_torques_equal_lagranges_equations(oscillation, measured):
    """Both formulations are exact: round-off only (~1e-13 N m, cond ~4); the library's bound is 1e-8."""
    _, f = oscillation
    t1, _, t2, _ = P.assembly()
    th = np.array([t1, t2]) + f.states.x[:, [0, 2]]
    idx = f.states.chain.v_indices(CRANKS)
    tau = ref.torques(_lagrange(P), th, f.states.v[:, idx], f.states.a[:, idx], P.branch, (0.0, -P.g))
    assert f.is_valid() and not f.singularities
    assert np.max(np.abs(tau)) > 1.0
    measured("fivebar_Nm", np.max(np.abs(f.u - tau)))
    assert np.max(np.abs(f.u - tau)) <= 1e-8


def test_forward_dynamics_with_the_torques_reproduces_the_motion(oscillation):
    """As for the four-bar: proximal constraintDynamics (the out-of-plane row is redundant) driven by
    both crank torques gives back the accelerations and the in-plane pin force to round-off."""
    _, f = oscillation
    da, dl = forward_round_trip(f, range(0, len(T), 50))
    assert da <= 1e-9 and dl <= 1e-9


def test_crank_powers_equal_the_rate_of_mechanical_energy(oscillation):
    """sum u q' = d(T + V)/dt; the mismatch is the difference formula's truncation (it shrinks ~16-fold
    from a 2 ms to a 1 ms step)."""
    _, f = oscillation
    fine, coarse = power_balance_errors(f, H)
    assert fine <= 1e-5 and fine <= coarse / 10


def test_only_the_out_of_plane_pin_force_is_undetermined(oscillation):
    _, f = oscillation
    assert f.undetermined == ("P.fy",)
    assert np.all(np.isfinite(f.u))


WIDE = FiveBarParams(ground=0.3, crank_angles=(math.radians(140.0), math.radians(40.0)))


def test_aligned_distal_links_are_a_located_parallel_singularity():
    """Crank 1 held, distal link 1 turned at -0.4 rad/s (the independent joints: crank1, distal1; leg 2
    follows). The distal links align (B1, P, B2 collinear: the cranks cannot hold a force along them)
    when |B1 + (l3 + l4) e(phi3) - A2| = l2, whose closed-form root fixes t_s; the instant found between
    samples agrees to 1e-9 s and is parallel."""
    chain = build_fivebar(WIDE)
    t1, phi3_0, _, _ = WIDE.assembly()
    B1 = WIDE.crank1.length * np.array([math.cos(t1), math.sin(t1)])
    d = np.array([WIDE.ground, 0.0]) - B1
    L = WIDE.distal1.length + WIDE.distal2.length
    c = (L**2 + d @ d - WIDE.crank2.length**2) / (2 * L * np.linalg.norm(d))
    phi_star = math.atan2(d[1], d[0]) + math.acos(c)  # the root reached first turning clockwise
    omega = -0.4
    t_s = (phi_star - phi3_0) / omega
    t = np.arange(0.0, 0.7 + H / 2, H)

    def law(tt):
        tt = np.asarray(tt, dtype=float)[:, None]
        z = 0 * tt
        return np.hstack([z, omega * tt]), np.hstack([z, omega + z]), np.hstack([z, z])

    f = trajectory_inverse_dynamics(chain, motion(["crank1", "distal1"], t, law))
    (s,) = f.singularities
    assert s.kind is SingularKind.PARALLEL
    assert abs(s.t_s - t_s) <= 1e-9
    k = int(np.argmin(np.abs(t - t_s)))
    assert f.singular[k] == "parallel"
    assert np.max(np.abs(f.u[k])) > 20 * np.median(np.abs(f.u))
