"""The state completion's linear algebra runs block by block where the loop Jacobian of the dependent
joints is block diagonal (each leg of a parallel mechanism closing its own loop).

The blocks are found from the model's structure alone; the block route must give the dense route's
inverse, conditioning and Newton steps to round-off, and the whole state completion must not change.
"""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp import CaseStudy, CaseStudyLaw, MechanismParams, build_mechanism
from pus3sp.closedchain import workspace
from pus3sp.closedchain.layout import dependent_blocks
from pus3sp.closedchain.linalg import Blocks, complement, newton_steps, pseudo_inverse
from pus3sp.closedchain.states import complete_states
from pus3sp.closedchain.workspace import chain_layout
from pus3sp.dynamics.reference import middle_leg_law
from pus3sp.model.mechanism import PRISMATIC_JOINTS, SLIDE_JOINT

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def mech():
    return build_mechanism(MechanismParams())


def _dependent(chain, independent):
    idx = np.array([chain.v_index(j) for j in independent])
    return complement(chain.model.nv, idx)


def test_with_the_platform_joints_independent_each_leg_is_its_own_block(mech):
    chain = mech.chain
    layout = chain_layout(chain)
    blocks = dependent_blocks(
        layout, _dependent(chain, middle_leg_law(mech, CaseStudyLaw(CaseStudy(), mech.params)).joints)
    )
    assert blocks is not None
    ((rows, cols),) = blocks.groups  # one group: three 3 x 3 blocks
    np.testing.assert_array_equal(rows, [[0, 1, 2], [3, 4, 5], [6, 7, 8]])  # loop k's rows
    np.testing.assert_array_equal(cols, [[0, 1, 2], [3, 4, 5], [6, 7, 8]])  # leg k's P, U_a, U_b


def test_with_the_actuators_independent_the_shared_platform_joints_make_one_block(mech):
    chain = mech.chain
    layout = chain_layout(chain)
    assert dependent_blocks(layout, _dependent(chain, (*PRISMATIC_JOINTS, SLIDE_JOINT))) is None


def _permuted_block_diagonal(rng, sizes, n_samples):
    n = sum(sizes)
    rows, cols = rng.permutation(n), rng.permutation(n)
    B = np.zeros((n_samples, n, n))
    r_groups, c_groups, start = [], [], 0
    for s in sizes:
        r, c = np.sort(rows[start : start + s]), np.sort(cols[start : start + s])
        B[:, r[:, None], c[None, :]] = rng.standard_normal((n_samples, s, s))
        r_groups.append(r)
        c_groups.append(c)
        start += s
    blocks = Blocks(((np.array(r_groups), np.array(c_groups)),))
    return B, blocks


def test_the_block_inverse_and_conditioning_equal_the_dense_ones():
    B, blocks = _permuted_block_diagonal(np.random.default_rng(1), (3, 3, 3), 50)
    dense, by_block = pseudo_inverse(B), pseudo_inverse(B, blocks)
    # both are backward stable: the inverses agree to cond * eps relative
    tol = 10 * EPS * dense.cond.max()
    scale = np.abs(dense.pinv).max()
    assert np.abs(by_block.pinv - dense.pinv).max() <= tol * scale
    np.testing.assert_allclose(by_block.cond, dense.cond, rtol=tol)


def test_block_newton_steps_equal_the_dense_ones():
    rng = np.random.default_rng(2)
    B, blocks = _permuted_block_diagonal(rng, (3, 3, 3), 50)
    phi = rng.standard_normal((50, 9))
    dense, by_block = newton_steps(B, phi), newton_steps(B, phi, blocks)
    cond = pseudo_inverse(B).cond.max()
    assert np.abs(by_block - dense).max() <= 10 * EPS * cond * np.abs(dense).max()


def test_an_exactly_singular_block_makes_only_its_samples_singular():
    B, blocks = _permuted_block_diagonal(np.random.default_rng(3), (3, 3, 3), 4)
    rows, cols = blocks.groups[0]
    B[2][np.ix_(rows[1], cols[1])] = 0.0  # sample 2: its second block vanishes
    pd = pseudo_inverse(B, blocks)
    assert np.isinf(pd.cond[2])
    assert np.all(np.isfinite(pd.cond[[0, 1, 3]]))


def test_the_state_completion_through_blocks_matches_the_dense_one(mech, monkeypatch):
    law = CaseStudyLaw(CaseStudy(), mech.params)
    motion = middle_leg_law(mech, law, law.sample_times()[:201])
    by_block = complete_states(mech.chain, motion)
    monkeypatch.setattr(workspace.Workspace, "blocks", lambda self, dep: None)
    dense = complete_states(mech.chain, motion)
    # the same Newton iterates up to round-off (the positions agree to the closure's floor); the rates
    # solve J_dep x = rhs, whose two backward-stable solutions differ by at most cond(J_dep) eps |x|
    assert np.abs(by_block.q - dense.q).max() <= 1e-13
    bound = 10 * EPS * by_block.dependent_pinv.cond.max()
    assert np.abs(by_block.v - dense.v).max() <= bound * np.abs(dense.v).max()
    assert np.abs(by_block.a - dense.a).max() <= bound * np.abs(dense.a).max()
