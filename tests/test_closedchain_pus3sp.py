"""The 3PUS-S(P) through the generic closed-chain path, and with rods of mass against its massless engine.

* :func:`pus3sp.dynamics.reference.generic_inverse_dynamics` runs the case study through the generic
  trajectory API alone (independent joints: the middle leg; states by the generic continuation;
  generic singular classification). Its forces equal the reference engine's and it finds the same
  singular instants, located to the same times and of the same kinds.
* The rods' mass enters the forces linearly (RNEA is linear in the inertias, the force system's matrix
  is kinematic), so Fd(m_rod) = Fd(0) + m_rod C exactly: the reference engine with rods of 1e-2,
  1e-3 and 1e-4 kg, minus the massless batched engine, scales with m_rod and vanishes with it.
"""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp.dynamics import batched, reference
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.params import CaseStudy, MechanismParams

CS = CaseStudy()


@pytest.fixture(scope="module")
def case():
    mech = build_mechanism(MechanismParams())
    law = CaseStudyLaw(CS, mech.params)
    t = np.round(np.arange(0.0, 4.0 + 1e-9, 0.004), 12)
    return mech, law, t


def test_generic_path_reproduces_the_reference_engine_forces_and_instants(case):
    """Forces: both solve the same equations from states that differ by the Newton tolerance (1e-13 m):
    round-off ~1e-11 N on forces of ~1e3 N; 1e-8 N is the library's bound. Instants: both locate rank
    losses to 1e-12 s (the reference by bisection on det A, the generic path by regula falsi on
    det(J_P^T J_P)), so they agree to 1e-9 s; the kinds agree."""
    mech, law, t = case
    ref = reference.inverse_dynamics(mech, law, t)
    gen = reference.generic_inverse_dynamics(mech, law, t)
    both = (ref.singular == "") & (gen.singular == "")
    assert both.sum() > 0.9 * t.size
    assert np.max(np.abs(gen.u[both, :3] - ref.Fd[both])) <= 1e-8
    assert [s.kind.value for s in gen.singularities] == [str(s.kind) for s in ref.singularities]
    for g, r in zip(gen.singularities, ref.singularities):
        assert abs(g.t_s - r.t_s) <= 1e-9
    rem = ref.singular == "removable"
    np.testing.assert_allclose(gen.u[rem, :3], ref.Fd[rem], atol=1e-7)


def test_rods_of_mass_converge_linearly_to_the_massless_batched_engine(case):
    """D(m) = Fd_reference(m_rod = m) - Fd_batched (massless), on the well-conditioned regular samples:
    D(m) / m is the same vector for m = 1e-2, 1e-3 and 1e-4 kg (to 1e-6 N/kg: round-off 1e-12 N
    divided by 1e-4 kg, and forces ~1e3 N at cond <= 300), and it is not zero (the rods do weigh).
    So D -> 0 with m_rod: the reference with massive rods tends to the massless engine."""
    mech0, law, t = case
    fast = batched.inverse_dynamics(mech0, law, t)
    slopes = []
    for m in (1e-2, 1e-3, 1e-4):
        mech = build_mechanism(MechanismParams(m_rod=m))
        ref = reference.inverse_dynamics(mech, CaseStudyLaw(CS, mech.params), t)
        keep = (ref.singular == "") & (fast.singular == "") & (fast.cond < 300.0)
        slopes.append((ref.Fd[keep] - fast.Fd[keep]) / m)
    assert np.max(np.abs(slopes[0])) > 1.0  # N per kg of rod
    assert np.max(np.abs(slopes[1] - slopes[0])) <= 1e-6
    assert np.max(np.abs(slopes[2] - slopes[0])) <= 1e-6
