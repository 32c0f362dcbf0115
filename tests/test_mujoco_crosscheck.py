"""MuJoCo as an independent simulator of the same closed chain (docs/mujoco.md).

The 3PUS-S(P) is exported (``pus3sp mjcf``, massless bodies regularised, see tests/mujoco_support.py)
and simulated by MuJoCo; our side computes with the same regularised model. Checked, in both
configurations (1: slide locked by a joint equality; 2: slide free with the spring as a joint spring
and F_ext applied on it):

* MuJoCo computes with our mass matrix, bias forces, spring and loop-closure Jacobian;
* its loop forces at our consistent states follow its documented soft-constraint law exactly,
  f = lambda - (A + R)^-1 R lambda, so they differ from ours at first order in its softness R;
* ``mj_inverse`` alone carries no loop force (the open tree's forces), while ``mj_inverse`` plus its
  constraint Jacobian and a least-squares solve gives our forces to round-off;
* our driving forces, applied open loop as motor controls, make MuJoCo reproduce the prescribed
  motion within the error bounds derived in tests/mujoco_support.py (integration, soft constraints),
  at MuJoCo's default settings and with tightened settings.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

mujoco = pytest.importorskip("mujoco", reason="MuJoCo (the `mujoco` package of the test extra) is not installed")

import mujoco_support as S  # noqa: E402  (needs mujoco)

EPS = np.finfo(float).eps
CONFIGS = (1, 2)


@pytest.fixture(scope="module")
def mech_r(mech):
    return S.regularised(mech)


@pytest.fixture(scope="module")
def sampled(mech_r):
    """Our consistent states and forces every 0.05 s over the well-conditioned windows, per configuration."""
    out = {}
    for config in CONFIGS:
        t = np.concatenate([np.arange(a, b + 1e-9, 0.05) for a, b in S.WINDOWS[config]])
        out[config] = S.states(mech_r, config, t)
    return out


@pytest.fixture(scope="module")
def runs(mech):
    """Forward runs, computed once: one well-conditioned window per configuration, two settings."""
    cache: dict = {}

    def get(config: int, settings: S.Settings) -> S.ForwardRun:
        key = (config, settings.name)
        if key not in cache:
            window = {1: (1.03, 1.25), 2: (3.03, 3.24)}[config]
            cache[key] = S.forward_run(mech, config, window, settings)
        return cache[key]

    return get


@pytest.mark.parametrize("config", CONFIGS)
def test_mujoco_computes_with_our_mass_matrix_bias_spring_and_loop_jacobian(mech, mech_r, sampled, config):
    """At our states: M (mj_fullM) = CRBA, qfrc_bias = nonLinearEffects, the connects' efc_J = our J
    (LOCAL_WORLD_ALIGNED), the lock row (configuration 1) selects the slide, the joint spring gives the
    slide law's F_spring (configuration 2); the loops are closed (efc_pos, J v at round-off).

    The two libraries sum the same terms in different orders: 1e-12 relative to each quantity's size
    leaves a few thousand ulps; a wrong inertia, axis or site shows at 1e-6 or more."""
    st = sampled[config]
    m = S.mujoco_model(mech, config)
    d = mujoco.MjData(m)
    model = mech_r.chain.model
    data = model.createData()
    for k in range(len(st.t)):
        S.set_state(m, d, mech, config, st.q[k], st.v[k], st.u[k])
        mujoco.mj_forward(m, d)
        Mp = pin.crba(model, data, st.q[k])
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert np.max(np.abs(S.mass_matrix(m, d) - Mp)) <= 1e-12 * np.max(np.abs(Mp))
        nle = pin.nonLinearEffects(model, data, st.q[k], st.v[k])
        assert np.max(np.abs(d.qfrc_bias - nle)) <= 1e-12 * max(1.0, np.max(np.abs(nle)))
        J = d.efc_J.reshape(d.nefc, m.nv)
        assert np.max(np.abs(J[:9] - st.J[k])) <= 1e-12
        assert np.max(np.abs(d.efc_pos[:9])) <= 1e-12 and np.max(np.abs(J[:9] @ st.v[k])) <= 1e-12
        if config == 1:
            assert d.nefc == 10 and np.array_equal(J[9], np.eye(m.nv)[mech.i_slide])
        else:
            assert d.nefc == 9
            assert d.qfrc_spring[mech.i_slide] == pytest.approx(st.tau_known[k][mech.i_slide], rel=1e-12)


@pytest.mark.parametrize("config", CONFIGS)
def test_mujoco_reference_acceleration_includes_the_velocity_product_term(mech, sampled, config):
    """At a consistent state (r = 0, J v = 0) MuJoCo's efc_aref of the connects is -gamma = -Jdot v (our
    drift of the cut points): MuJoCo 4 enforces J qacc + gamma = 0 up to its softness, so its loops
    do not drift at the acceleration level. Tolerance 1e-9 relative to max|gamma| (~1-10 m/s^2)."""
    st = sampled[config]
    m = S.mujoco_model(mech, config)
    d = mujoco.MjData(m)
    for k in range(len(st.t)):
        S.set_state(m, d, mech, config, st.q[k], st.v[k], st.u[k])
        mujoco.mj_forward(m, d)
        assert np.max(np.abs(d.efc_aref[:9] + st.gamma[k])) <= 1e-9 * max(1.0, np.max(np.abs(st.gamma[k])))


SOFTNESS = [None, 0.99, 0.999, 0.9999]


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("dimp", SOFTNESS, ids=["default", "d=0.99", "d=0.999", "d=0.9999"])
def test_loop_forces_at_our_states_follow_the_soft_constraint_law(mech, sampled, config, dimp):
    """MuJoCo's equality forces at our consistent states, with our driving forces, are exactly
    f = lambda - (A + R)^-1 R lambda (A = J M^-1 J^T, R = efc_R): with only equality constraints its
    cost is quadratic and one Newton step solves it, up to the rounding of that solve (a few ulps
    times cond(A + R) times |f|, bounded here by 10 eps cond |lambda|).

    Hence f - lambda is a function of the softness alone: -A^-1 R lambda at first order, with a
    remainder at most q/(1 - q) of it, q = ||A^-1 R||_2 (where q < 1/2)."""
    st = sampled[config]
    imp = None if dimp is None else (dimp, dimp, 0.001, 0.5, 2.0)
    settings = S.Settings("s", "Euler", 0.002, None, imp)
    fc = S.force_check(mech, config, st, settings)
    m = S.mujoco_model(mech, config, settings)
    d = mujoco.MjData(m)
    for k in range(len(st.t)):
        S.set_state(m, d, mech, config, st.q[k], st.v[k], st.u[k])
        mujoco.mj_forward(m, d)
        rows = fc.f_ours.shape[1]
        G = d.efc_J.reshape(d.nefc, m.nv)[:rows]
        A = G @ np.linalg.solve(S.mass_matrix(m, d), G.T)
        R = np.diag(d.efc_R[:rows])
        lam = fc.f_ours[k]
        assert np.max(np.abs(fc.f_mujoco[k] - fc.f_law[k])) <= 10 * EPS * np.linalg.cond(A + R) * np.max(np.abs(lam))
        q = fc.relative_softness[k]
        if q < 0.5:
            first = -np.linalg.solve(A, R @ lam)
            remainder = (fc.f_mujoco[k] - lam) - first
            assert np.linalg.norm(remainder) <= q / (1 - q) * np.linalg.norm(first) + 10 * EPS * np.linalg.cond(
                A + R
            ) * np.max(np.abs(lam))


def test_default_softness_puts_the_loop_forces_far_from_ours(mech, sampled):
    """At MuJoCo's default solimp (d = 0.9 at zero violation) the connect forces at our states are off
    by tens of percent of ours; at d = 0.9999, by 1e-4 of them (first order in (1 - d)/d)."""
    st = sampled[1]
    default = S.force_check(mech, 1, st)
    tight = S.force_check(mech, 1, st, S.Settings("s", "Euler", 0.002, None, (0.9999, 0.9999, 0.001, 0.5, 2.0)))
    scale = np.max(np.abs(default.f_ours[:, :9]))
    off_default = np.max(np.abs(default.f_mujoco[:, :9] - default.f_ours[:, :9]))
    off_tight = np.max(np.abs(tight.f_mujoco[:, :9] - tight.f_ours[:, :9]))
    assert off_default > 0.1 * scale
    assert off_tight < 1e-3 * scale and off_default / off_tight > 100


@pytest.mark.parametrize("config", CONFIGS)
def test_mj_inverse_alone_carries_no_loop_force_and_gives_the_open_trees_forces(mech, mech_r, sampled, config):
    """mj_inverse with our consistent acceleration: the constraint is not violated (J a + gamma = 0 =
    aref), so MuJoCo's soft law gives the connects no force (|f| <= |J a + gamma| / min R, at
    round-off) and qfrc_inverse is the open tree's M a + c - spring: its entries on the actuators are
    not the driving forces (off by several newtons), and its passive entries are not zero."""
    st = sampled[config]
    ic = S.inverse_check(mech, config, st)
    m = S.mujoco_model(mech, config)
    d = mujoco.MjData(m)
    S.set_state(m, d, mech, config, st.q[0], st.v[0], np.zeros(4))
    mujoco.mj_forward(m, d)
    r_min = float(np.min(d.efc_R[:9]))
    residual = max(
        np.max(np.abs(np.einsum("nij,nj->ni", st.J, st.a) + st.gamma)),
        100 * EPS * np.max(np.abs(st.J)) * np.max(np.abs(st.a)),
    )
    assert ic.loop_force <= residual / r_min
    assert ic.open_tree <= 1e-9 * max(1.0, np.max(np.abs(st.u)))
    assert np.max(ic.actuator_error) > 1.0


@pytest.mark.parametrize("config", CONFIGS)
def test_mj_inverse_with_its_constraint_jacobian_and_least_squares_gives_our_forces(mech, sampled, config):
    """The closed-chain balance [S^T J^T] (u, lambda) = tau_tree built from MuJoCo alone (tau_tree from
    mj_inverse, J = efc_J) gives our driving, slide and cut forces. Tolerance per sample
    100 eps cond([S^T J^T]) max(1, |x|): both sides solve the same system from data equal to a few ulps."""
    st = sampled[config]
    ic = S.inverse_check(mech, config, st)
    for k in range(len(st.t)):
        tol = 100 * EPS * ic.cond[k] * max(1.0, np.max(np.abs(st.u[k])), np.max(np.abs(st.lam[k])))
        assert np.max(np.abs(ic.u_lsq[k] - st.u[k])) <= tol
        assert np.max(np.abs(ic.lam_lsq[k] - st.lam[k])) <= tol


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("settings", [S.DEFAULT, S.TIGHT], ids=["mujoco_defaults", "tightened"])
def test_our_driving_forces_make_mujoco_follow_the_prescribed_motion(runs, config, settings):
    """Open loop from the prescribed state, MuJoCo's platform orientation (and d in configuration 2)
    stays within the derived integration + softness bound of the prescribed motion
    (tests/mujoco_support.py: forward_run). In configuration 1 d is held by the lock: its gap is
    bounded by the soft-constraint law where that law applies (timeconst >> dt: the default)."""
    r = runs(config, settings)
    assert r.rot_err <= r.bound_rot
    if config == 2 or settings is S.DEFAULT:
        assert r.d_err <= r.bound_d


@pytest.mark.parametrize("config", CONFIGS)
def test_loop_gap_at_default_softness_is_bounded_by_the_soft_constraint_law(runs, config):
    """At MuJoCo's defaults (timeconst 0.02 s = 10 steps) the cut gaps obey r'' + b r' + k r = -R f, an
    overdamped filter: |r| <= max|R f| / k_min. The gap is a real fraction of that bound (it is the
    softness, not noise), and tightening solref/solimp and the step shrinks it by orders of magnitude."""
    r = runs(config, S.DEFAULT)
    assert 0.1 * r.bound_gap <= r.gap <= r.bound_gap
    tight = runs(config, S.TIGHT)
    assert tight.gap < 1e-4 * r.gap and tight.rot_err < 1e-3 * r.rot_err
