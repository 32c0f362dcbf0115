"""The generic path's shortcuts (issue 24, item 1) give what the long way gives: the joint wrenches' cut part
C lambda without building C, the cut drift's per-side sums without a matrix product, the redundant row
directions of the closure reused while they stay null directions, and the cut kinematics in cache-sized blocks."""

from __future__ import annotations

import numpy as np
import pytest

from pus3sp.closedchain.closure import ClosureSolver
from pus3sp.closedchain.cuts import side_sums
from pus3sp.closedchain.layout import coordinate_indices
from pus3sp.closedchain.motion import JointMotion
from pus3sp.closedchain.states import complete_states
from pus3sp.closedchain.systems import cut_force_map, cut_wrenches
from pus3sp.closedchain.workspace import chain_layout
from pus3sp.library import build_delta, build_fourbar
from pus3sp.tolerances import DEFAULT_TOLERANCES

CHAINS = [(build_fourbar, ["crank"], 0.3), (build_delta, ["px", "py", "pz"], 0.02)]


def _states(build, joints, amp, n=40):
    chain = build()
    k = len(joints)

    def law(t):
        t = np.asarray(t)[:, None]
        return (
            amp * np.sin(2 * t) * np.ones(k),
            2 * amp * np.cos(2 * t) * np.ones(k),
            -4 * amp * np.sin(2 * t) * np.ones(k),
        )

    wj = tuple(range(1, chain.model.njoints))
    return (
        chain,
        wj,
        complete_states(chain, JointMotion.from_function(joints, np.linspace(0, 1, n), law), placements=wj),
    )


@pytest.mark.parametrize(("build", "joints", "amp"), CHAINS)
def test_the_cut_wrenches_on_each_subtree_are_the_cut_map_times_the_cut_forces(build, joints, amp):
    """cut_wrenches(lam) = C_j lam for every tree joint and three arbitrary lam columns: the same sums in another
    order, so equal to round-off of the largest term (|p| <= the mechanism's size, |lam| <= 1: 1e-13 of it)."""
    chain, wj, states = _states(build, joints, amp)
    lam = np.random.default_rng(0).uniform(-1.0, 1.0, (len(states), states.J.shape[1], 3))
    got = cut_wrenches(states, wj, lam)
    scale = chain_layout(chain).scale
    for j in wj:
        assert np.abs(got[j] - cut_force_map(states, j) @ lam).max() <= 1e-13 * scale * lam.shape[1]


@pytest.mark.parametrize("build", [build_fourbar, build_delta])
def test_the_per_side_sums_are_the_side_incidence_matrix_applied(build):
    """side_sums(W) = seg^T W (seg the 0/1 pair-to-side incidence): sums of the same terms, to 1e-15 of |W|."""
    L = chain_layout(build())
    W = np.random.default_rng(1).uniform(-1.0, 1.0, (12, L.pair_side.size, 7))
    expected = np.einsum("ps,cpm->csm", L.seg, W)
    assert np.abs(side_sums(L, W) - expected).max() <= 1e-15 * L.pair_side.size


@pytest.mark.parametrize(("build", "joints", "amp"), CHAINS)
def test_the_meetable_residuals_of_one_configuration_after_another_are_those_of_a_fresh_solver(build, joints, amp):
    """One solver fed the configurations of a motion one at a time (reusing its redundant directions while they
    stay null directions of J) and a fresh solver per configuration (an SVD each) leave the same meetable
    residuals of a residual within the round-off band, to 1e-15 of the mechanism's size."""
    chain, _, states = _states(build, joints, amp)
    L = chain_layout(chain)
    ind = coordinate_indices(chain, joints)
    kept = ClosureSolver(chain, L, ind, DEFAULT_TOLERANCES)
    rng = np.random.default_rng(2)
    for n in range(len(states)):
        phi = rng.uniform(-1.0, 1.0, L.nc) * DEFAULT_TOLERANCES.redundancy * L.scale
        fresh = ClosureSolver(chain, L, ind, DEFAULT_TOLERANCES).meetable(phi, states.J[n])
        assert np.abs(kept.meetable(phi, states.J[n]) - fresh).max() <= 1e-15 * L.scale
    # then all samples at once (the polish), from the last configuration's directions
    phi = rng.uniform(-1.0, 1.0, (len(states), L.nc)) * DEFAULT_TOLERANCES.redundancy * L.scale
    fresh = ClosureSolver(chain, L, ind, DEFAULT_TOLERANCES).meetable(phi, states.J)
    assert np.abs(kept.meetable(phi, states.J) - fresh).max() <= 1e-15 * L.scale


def test_the_cut_kinematics_and_drift_in_cache_blocks_are_those_of_all_samples_at_once():
    """On the Delta at 600 samples (three blocks of 256, 256 and 88): the blocks' cut points, residuals, loop
    Jacobian and drift are those of one block of all samples, bit for bit (the same arithmetic per sample)."""
    from pus3sp.closedchain.cuts import block_drift, block_kinematics, cache_block, cut_drift, cut_kinematics
    from pus3sp.closedchain.workspace import position_pass, velocity_pass

    chain, _, states = _states(build_delta, ["px", "py", "pz"], 0.02, n=600)
    L = chain_layout(chain)
    assert cache_block(L) == 256
    Jw, P = position_pass(chain, L, states.q)
    blocks, whole = cut_kinematics(L, Jw, P), block_kinematics(L, Jw, P)
    for name in ("p", "phi", "J"):
        np.testing.assert_array_equal(getattr(blocks, name), getattr(whole, name), err_msg=name)
    dJw = velocity_pass(chain, states.q, states.v, ())[0]
    np.testing.assert_array_equal(cut_drift(L, whole, dJw, states.v), block_drift(L, whole, dJw, states.v))


def test_the_joint_wrench_components_an_undetermined_cut_force_reaches_are_those_each_samples_svd_gives():
    """The planar four-bar's out-of-plane cut force is not determined: the joint-wrench components it moves are
    NaN. Against each sample's own SVD null direction n of [S_U^T J^T] (numpy, sample by sample) and the cut map
    C_j: a component is reached where |(C_j n)_i| exceeds 1e-9 of the mechanism's size and sqrt(1e-3) of the
    largest of its part (force or moment), the engine's rule (solve.ALONG_AXIS)."""
    from pus3sp.closedchain import trajectory_inverse_dynamics
    from pus3sp.closedchain.solve import ALONG_AXIS

    chain = build_fourbar()
    k = 1

    def law(t):
        t = np.asarray(t)[:, None]
        return 0.3 * np.sin(2 * t) * np.ones(k), 0.6 * np.cos(2 * t) * np.ones(k), -1.2 * np.sin(2 * t) * np.ones(k)

    f = trajectory_inverse_dynamics(chain, JointMotion.from_function(["crank"], np.linspace(0, 1, 60), law))
    st = f.states
    U = chain.v_indices(f.unknown)
    floor = 1e-9 * (1.0 + chain_layout(chain).scale)
    checked = 0
    for j in range(1, chain.model.njoints):
        name = str(chain.model.names[j])
        C = cut_force_map(st, j)
        for n in range(len(st)):
            A = np.hstack([np.eye(chain.model.nv)[:, U], st.J[n].T])
            null = np.linalg.svd(A)[2][-1, U.size :]  # one null direction (rank nv = 3 of 4 columns)
            moved = np.abs(C[n] @ null)
            for part in (slice(0, 3), slice(3, 6)):
                reached = (moved[part] > floor) & (moved[part] > np.sqrt(ALONG_AXIS) * moved[part].max())
                np.testing.assert_array_equal(np.isnan(f.joint_wrench[name][n, part]), reached)
                checked += int(reached.sum())
    assert checked > 0  # some components are reached (the check is not vacuous)
