"""MJCF out and in: every closed chain as a MuJoCo file, and MJCF files as closed chains.

The exporter is tested on the 3PUS-S(P) in both configurations, on a planar four-bar written by hand
(tests/data/four_bar.urdf) and on a UR5 closed by a loop (as in test_generic_core_ur5.py); the reader
on the files the exporter writes and on an MJCF file written by hand with the closures Pinocchio
4.1's parser gets wrong (tests/data/closures_handwritten.xml). MuJoCo, where it is used, is the
independent reference for the MJCF semantics.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pus3sp import cli
from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.closedchain.formats.mjcf_read import (
    is_mjcf_text,
    load_closed_chain_mjcf,
    mjcf_joint_locks,
    parser_constraint_mismatches,
)
from pus3sp.closedchain.formats.mjcf_write import MIN_BODY_INERTIA, MIN_BODY_MASS, chain_to_mjcf, regularise_inertias
from pus3sp.closedchain.one_state import complete_acceleration, complete_velocity
from pus3sp.closedchain.one_state import inverse_dynamics as chain_inverse_dynamics
from pus3sp.closedchain.workspace import Workspace
from pus3sp.commands.mjcf import mechanism_mjcf
from pus3sp.dynamics.reference import inverse_dynamics
from pus3sp.errors import ModelError
from pus3sp.model.mechanism import build_mechanism
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.params import CaseStudy

DATA = Path(__file__).resolve().parent / "data"
FOUR_BAR = DATA / "four_bar.urdf"
HANDWRITTEN = DATA / "closures_handwritten.xml"
EPS = np.finfo(float).eps


def _mujoco():
    return pytest.importorskip("mujoco", reason="MuJoCo (the `mujoco` package of the test extra) is not installed")


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _qpos(chain: ClosedChain, q: np.ndarray) -> np.ndarray:
    """Pinocchio's q in MuJoCo's layout (quaternions w first)."""
    out = []
    model = chain.model
    for j in range(1, model.njoints):
        qj = q[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]]
        out += [qj[3], qj[0], qj[1], qj[2]] if model.nqs[j] == 4 else list(qj)
    return np.array(out)


def _cut_gaps(chain: ClosedChain, q: np.ndarray) -> np.ndarray:
    """p1 - p2 of every cut in world axes, stacked (nc3,) [m]."""
    data = chain.model.createData()
    pin.forwardKinematics(chain.model, data, q)
    return np.concatenate(
        [
            (data.oMi[c.joint1_id] * c.joint1_placement).translation
            - (data.oMi[c.joint2_id] * c.joint2_placement).translation
            for c in chain.constraints
        ]
    )


@pytest.fixture(scope="module")
def four_bar() -> ClosedChain:
    return load_closed_chain(FOUR_BAR)


@pytest.fixture(scope="module")
def closed_ur5():
    """The UR5 of test_generic_core_ur5.py: tool0 held at a world point, three actuated joints."""
    from test_generic_core_ur5 import ACTUATED, Q_REF, TOOL_OFFSET, _ur5_urdf

    path = _ur5_urdf()
    if path is None:
        pytest.skip("example-robot-data's UR5 URDF is not installed")
    text = path.read_text(encoding="utf-8")
    for tag in ("visual", "collision", "transmission"):
        text = re.sub(rf"<{tag}\b.*?</{tag}>", "", text, flags=re.S)
    tree = pin.buildModelFromXML(text)
    data = tree.createData()
    pin.framesForwardKinematics(tree, data, Q_REF)
    held = (data.oMf[tree.getFrameId("tool0")] * pin.SE3(np.eye(3), TOOL_OFFSET)).translation
    xyz = " ".join(f"{x:.17g}" for x in TOOL_OFFSET)
    world = " ".join(f"{x:.17g}" for x in held)
    extra = (
        f'<loop_joint name="tool_hold" type="spherical"><link1 link="tool0" xyz="{xyz}" rpy="0 0 0"/>'
        f'<link2 link="world" xyz="{world}" rpy="0 0 0"/></loop_joint>\n'
    )
    extra += "".join(f'<transmission name="{j}_trans"><joint name="{j}"/></transmission>\n' for j in ACTUATED)
    return load_closed_chain(text.replace("</robot>", extra + "</robot>"), reference_q=Q_REF), Q_REF


# ---------------------------------------------------------------------------------------------------
# Export: the 3PUS-S(P)
# ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("configuration", [1, 2])
def test_exported_mechanism_loads_in_mujoco_with_its_joints_closures_and_motors(mech, tmp_path, configuration):
    """MuJoCo reads the file: the 13 tree joints in Pinocchio's order (qpos = q), three connects (and the
    slide lock in configuration 1), motors on P1..P3, the spring on the slide in configuration 2."""
    mujoco = _mujoco()
    path = _write(tmp_path, "m.xml", mechanism_mjcf(mech, configuration))
    m = mujoco.MjModel.from_xml_path(str(path))
    model = mech.chain.model
    assert [m.joint(i).name for i in range(m.njnt)] == [str(n) for n in model.names[1:]]
    assert [int(m.jnt_qposadr[i]) for i in range(m.njnt)] == [int(model.idx_qs[j]) for j in range(1, model.njoints)]
    kinds = [int(t) for t in m.eq_type]
    connect, joint = int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_JOINT)
    assert kinds == ([connect] * 3 + [joint] if configuration == 1 else [connect] * 3)
    assert [m.actuator(i).name for i in range(m.nu)] == ["P1_motor", "P2_motor", "P3_motor"]
    assert [m.joint(int(m.actuator_trnid[i, 0])).name for i in range(m.nu)] == ["P1", "P2", "P3"]
    slide = m.joint("slide").id
    if configuration == 2:
        p = mech.params
        assert m.jnt_stiffness[slide] == p.K and m.qpos_spring[m.jnt_qposadr[slide]] == pytest.approx(p.F_pre / p.K)
    else:
        assert m.jnt_stiffness[slide] == 0.0
    assert np.allclose(m.opt.gravity, [0.0, 0.0, -mech.params.g], rtol=0, atol=0)


def test_exported_mechanism_has_the_regularised_inertias_in_mujoco(mech, tmp_path):
    """MuJoCo's mass matrix at a case-study pose equals Pinocchio's CRBA of the regularised chain.

    Tolerance 1e-12 relative to max|M| (~2 kg): both are exact sums of the same inertias, which the file
    holds to 17 digits; a wrong axis, placement or inertia would differ at O(1e-3) or more.
    """
    mujoco = _mujoco()
    chain_r, changed = regularise_inertias(mech.chain)
    assert {r.joint for r in changed} >= {"U1_a", "U1_b", "S_rx"}  # the massless rods, crosses and gimbal
    m = mujoco.MjModel.from_xml_path(str(_write(tmp_path, "m.xml", mechanism_mjcf(mech, 1))))
    d = mujoco.MjData(m)
    from pus3sp.dynamics.kinematics import tree_configurations

    q = tree_configurations(mech, CaseStudyLaw(CaseStudy(), mech.params)(np.array([0.4, 1.1])))[0]
    for qk in q:
        d.qpos[:] = qk
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        data = chain_r.model.createData()
        Mp = pin.crba(chain_r.model, data, qk)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert np.max(np.abs(M - Mp)) <= 1e-12 * np.max(np.abs(Mp))


def test_regularisation_touches_only_bodies_below_the_bounds(mech):
    """Massless bodies get MIN_BODY_MASS at their origin and MIN_BODY_INERTIA principal moments; the
    platform (2 kg, 0.01..0.02 kg m^2) is left bit for bit; the sliders (0.5 kg, no rotational inertia)
    only get the inertia bound, which cannot act on them (they only translate)."""
    chain_r, changed = regularise_inertias(mech.chain)
    model, reg = mech.chain.model, chain_r.model
    slide = mech.chain.joint_id("slide")
    assert reg.inertias[slide] == model.inertias[slide]
    by_joint = {r.joint: r for r in changed}
    assert by_joint["U1_b"].mass_before == 0.0 and by_joint["U1_b"].mass_after == MIN_BODY_MASS
    assert by_joint["P1"].mass_after == by_joint["P1"].mass_before == mech.params.m_d
    for j in range(1, reg.njoints):
        assert reg.inertias[j].mass >= MIN_BODY_MASS
        assert np.min(np.linalg.eigvalsh(reg.inertias[j].inertia)) >= MIN_BODY_INERTIA * (1 - 1e-12)
    same, none = regularise_inertias(chain_r)
    assert same is chain_r and none == ()


@pytest.mark.parametrize("configuration", [1, 2])
def test_exported_mechanism_loads_in_pinocchios_mjcf_parser_with_the_same_tree(mech, tmp_path, configuration):
    """Pinocchio's own parser reads the same joints, placements and (regularised) inertias, and its own
    constraints agree with ours: the file avoids the parser's pitfalls.

    Tolerance 1e-14 (45 ulps of 1) on placements: they pass through a quaternion (w, x, y, z) written to
    17 digits, which the parser normalises, turns into a matrix (~4 ulps per entry) and composes with
    the next placement; inertia parameters are written as they are: 1e-15 kg (kg m^2).
    """
    path = _write(tmp_path, "m.xml", mechanism_mjcf(mech, configuration))
    parsed, constraints = pin.buildModelAndLegacyConstraintsFromMJCF(str(path))
    chain_r, _ = regularise_inertias(mech.chain)
    assert list(parsed.names) == list(chain_r.model.names)
    for j in range(1, parsed.njoints):
        gap = parsed.jointPlacements[j].homogeneous - chain_r.model.jointPlacements[j].homogeneous
        assert np.max(np.abs(gap)) <= 1e-14
        dyn = parsed.inertias[j].toDynamicParameters() - chain_r.model.inertias[j].toDynamicParameters()
        assert np.max(np.abs(dyn)) <= 1e-15
    assert len(constraints) == 3 and parser_constraint_mismatches(path) == []


def test_mujoco_and_pus3sp_see_the_same_cut_points_and_loop_jacobian_off_the_closure(mech, tmp_path, rng):
    """At random configurations (loops open), MuJoCo's connect residuals efc_pos are our p1 - p2 and its
    constraint Jacobian efc_J is our J = d(p1 - p2)/dq (LOCAL_WORLD_ALIGNED). Both are computed by each
    library from its own reading of the file, so this checks the cut geometry independently; tolerance
    1e-12 m (1e-12) on quantities of order 0.1-1: a misplaced site shows at its offset, >= 1e-3."""
    mujoco = _mujoco()
    chain = load_closed_chain_mjcf(_write(tmp_path, "m.xml", mechanism_mjcf(mech, 2)))
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "m.xml"))
    d = mujoco.MjData(m)
    ws = Workspace.for_chain(chain)
    from pus3sp.closedchain.one_state import chain_state

    for _ in range(3):
        q = rng.uniform(-0.3, 0.3, chain.model.nq)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        state = chain_state(chain, ws, q)
        assert np.max(np.abs(d.efc_pos[: chain.nc] - state.loop_residual)) <= 1e-12
        assert np.max(np.abs(d.efc_J.reshape(d.nefc, m.nv)[: chain.nc] - state.J)) <= 1e-12


# ---------------------------------------------------------------------------------------------------
# Round trip: URDF -> MJCF -> Pinocchio
# ---------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def coarse_law(mech):
    return CaseStudyLaw(CaseStudy(dt=0.01), mech.params)


def _agree_to_roundoff(a, b) -> None:
    """Same singular classification; forces equal to round-off where they are well-conditioned.

    Tolerance per sample 100 eps cond max(1, |F|): the models agree to a few ulps (placements through a
    quaternion), the force system amplifies relative perturbations by at most its condition number
    (the wrench matrix's, < 300 on these samples), and 100 eps covers the rounding of the RNEA and
    Jacobian passes (13 joints). Measured: 7e-13 N of 23 N.
    """
    assert list(a.singular) == list(b.singular)
    assert [(s.kind, round(s.t_s, 9)) for s in a.singularities] == [(s.kind, round(s.t_s, 9)) for s in b.singularities]
    wc = a.well_conditioned()
    assert wc.sum() > 0.8 * len(a)
    names = ("Fd", "rod_force", "F4_Q", "M4_Q", "F_ext")
    forces = [np.asarray(getattr(t, n), float)[wc].reshape(int(wc.sum()), -1) for t in (a, b) for n in names]
    fa, fb = np.hstack(forces[: len(names)]), np.hstack(forces[len(names) :])
    scale = 100 * EPS * a.cond[wc] * np.maximum(1.0, np.abs(fa).max(axis=1))
    assert np.all(np.abs(fa - fb).max(axis=1) <= scale), float(np.abs(fa - fb).max())


def test_urdf_to_mjcf_to_pinocchio_gives_the_same_forces_along_the_case_study(mech, coarse_law, tmp_path):
    """Exported exactly (no regularisation: Pinocchio needs none for the inverse dynamics), read back
    through build_mechanism(urdf=...), which also checks joints, placements and inertias against the
    parameters to 1e-12: the reference engine gives the same forces in both configurations."""
    path = _write(tmp_path, "exact.xml", chain_to_mjcf(mech.chain, min_mass=0.0, min_inertia=0.0))
    back = build_mechanism(mech.params, urdf=path)
    assert back.chain.actuated == mech.chain.actuated
    assert [lj.name for lj in back.chain.loops] == ["S_A1", "S_A2", "S_A3"]
    assert [(lj.side1.link, lj.side2.link) for lj in back.chain.loops] == [
        (f"rod{i}", "platform") for i in (1, 2, 3)
    ]  # the sites sit on the joints' bodies (see chain_to_mjcf); the cut points are the same
    _agree_to_roundoff(inverse_dynamics(mech, coarse_law), inverse_dynamics(back, coarse_law))


def test_regularised_export_reads_back_as_the_regularised_chain(mech, coarse_law, tmp_path):
    """The default export (massless bodies regularised for MuJoCo) reads back as regularise_inertias of
    the URDF chain: same forces to round-off. The regularisation itself changes the driving forces by
    ~ MIN_BODY_MASS x accelerations (< 1e-4 N here, measured 3e-5 N)."""
    chain_r, _ = regularise_inertias(mech.chain)
    mech_r = dataclasses.replace(mech, chain=chain_r)
    back_chain = load_closed_chain(_write(tmp_path, "reg.xml", mechanism_mjcf(mech, 1)))
    assert back_chain.model.gravity == mech.chain.model.gravity  # <option gravity> is read
    back = dataclasses.replace(mech, chain=back_chain, platform_frame=int(back_chain.model.getFrameId("platform")))
    ref = inverse_dynamics(mech_r, coarse_law)
    _agree_to_roundoff(ref, inverse_dynamics(back, coarse_law))
    ideal = inverse_dynamics(mech, coarse_law)
    wc = ideal.well_conditioned()
    assert 0.0 < np.max(np.abs(ref.Fd[wc] - ideal.Fd[wc])) < 1e-4


def test_three_dimensional_rods_round_trip_with_their_mass(tmp_path, coarse_law):
    """Rods of mass (0.2 kg, lateral forces): the round trip is exact for them too."""
    from pus3sp.params import MechanismParams

    heavy = build_mechanism(MechanismParams(m_rod=0.2))
    path = _write(tmp_path, "heavy.xml", chain_to_mjcf(heavy.chain, min_mass=0.0, min_inertia=0.0))
    back = build_mechanism(heavy.params, urdf=path)
    law = CaseStudyLaw(CaseStudy(dt=0.02), heavy.params)
    _agree_to_roundoff(inverse_dynamics(heavy, law), inverse_dynamics(back, law))


# ---------------------------------------------------------------------------------------------------
# Generic chains: a hand-written four-bar, a UR5 closed by a loop
# ---------------------------------------------------------------------------------------------------


def _same_inverse_dynamics(a: ClosedChain, b: ClosedChain, q, v_given, a_given) -> None:
    """Both chains give the same actuator forces and the same J^T lambda at a consistent state.

    lambda itself need not be unique (a planar loop cut by a spherical joint has a redundant row), so
    it is compared through J^T lambda. Tolerance 1e-12 relative to the largest generalized force:
    the models agree to a few ulps and these states are well-conditioned (cond < 1e3).
    """
    sols = []
    for chain in (a, b):
        ws = Workspace.for_chain(chain)
        idx = chain.v_indices(chain.actuated)
        v = complete_velocity(chain, ws, q, np.asarray(v_given, float), idx)
        acc = complete_acceleration(chain, ws, q, v, np.asarray(a_given, float), idx)
        sol = chain_inverse_dynamics(chain, ws, q, v, acc, idx)
        assert sol.dynamics_residual <= 1e-10 and sol.rank == chain.model.nv  # u determined
        sols.append(sol)
    scale = max(1.0, float(np.max(np.abs(sols[0].tau_tree))))
    assert np.max(np.abs(sols[0].u - sols[1].u)) <= 1e-12 * scale
    jl = [s.A[:, len(s.u) :] @ s.lam for s in sols]
    assert np.max(np.abs(jl[0] - jl[1])) <= 1e-12 * scale


def test_four_bar_written_by_hand_goes_to_mujoco_and_back(four_bar, tmp_path):
    """The four-bar URDF exports (one connect, a motor on the crank), loads in MuJoCo with its cut
    Jacobian equal to ours, and reads back giving the same crank torque."""
    text = chain_to_mjcf(four_bar)
    assert "<connect " in text and 'joint="crank_joint"' in text
    path = _write(tmp_path, "four_bar.xml", text)
    back = load_closed_chain(path)
    assert back.actuated == ("crank_joint",) and [lj.name for lj in back.loops] == ["cut_C"]
    q = np.zeros(3)  # the assembled pose of the file
    _same_inverse_dynamics(four_bar, back, q, [2.0], [-3.0])
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    for qk in (q, np.array([0.3, -0.2, 0.1])):
        d.qpos[:] = qk
        mujoco.mj_forward(m, d)
        from pus3sp.closedchain.one_state import chain_state

        st = chain_state(back, Workspace.for_chain(back), qk)
        assert np.max(np.abs(d.efc_J.reshape(d.nefc, m.nv) - st.J)) <= 1e-12
        assert np.max(np.abs(d.efc_pos - st.loop_residual)) <= 1e-12


def test_ur5_closed_by_a_loop_goes_to_mujoco_and_back(closed_ur5, tmp_path):
    """The UR5's root link is named ``world``, which MuJoCo reserves: it becomes ``world_link``; the
    held point lies on the root, where Pinocchio 4.1's parser drops sites, so it gets its own jointless
    body. The reference pose (not q = 0) is the keyframe ``reference``, which the reader uses."""
    chain, q_ref = closed_ur5
    text = chain_to_mjcf(chain, reference_q=q_ref)
    assert '<body name="world_link">' in text and '<key name="reference"' in text
    path = _write(tmp_path, "ur5.xml", text)
    back = load_closed_chain(path)
    assert np.allclose(back.model.referenceConfigurations["reference"], q_ref, rtol=0, atol=1e-15)
    assert parser_constraint_mismatches(path) == []
    _same_inverse_dynamics(chain, back, q_ref, [0.7, -0.5, 0.9], [1.5, 2.0, -1.2])
    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("reference").id)
    mujoco.mj_forward(m, d)
    assert np.max(np.abs(d.efc_pos)) <= 1e-12  # closed at the keyframe


# ---------------------------------------------------------------------------------------------------
# Import of an MJCF file written by hand
# ---------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def handwritten() -> ClosedChain:
    return load_closed_chain(HANDWRITTEN)


def test_handwritten_mjcf_reads_connects_weld_and_actuators(handwritten):
    assert [(lj.name, lj.type) for lj in handwritten.loops] == [
        ("coupler_pin", "spherical"),
        ("arm_pin", "spherical"),
        ("flap_hold", "fixed"),
    ]
    kinds = [c.type for c in handwritten.constraints]
    assert kinds == [pin.ContactType.CONTACT_3D, pin.ContactType.CONTACT_3D, pin.ContactType.CONTACT_6D]
    assert all(c.reference_frame == pin.ReferenceFrame.LOCAL_WORLD_ALIGNED for c in handwritten.constraints)
    assert handwritten.actuated == ("crank_j",)
    assert handwritten.model.nq == 8 and handwritten.model.nv == 7  # three hinges, a ball, a hinge


def test_handwritten_closures_agree_with_mujoco_off_the_closure(handwritten, rng):
    """At random configurations MuJoCo's equality residuals (connect: p1 - p2; weld: its translation
    rows) are ours, on all three closures, including the two Pinocchio's parser misplaces.
    Tolerance 1e-12 m on gaps of order 0.1 m."""
    mujoco = _mujoco()
    m = mujoco.MjModel.from_xml_path(str(HANDWRITTEN))
    d = mujoco.MjData(m)
    model = handwritten.model
    for _ in range(4):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        d.qpos[:] = _qpos(handwritten, q)
        mujoco.mj_forward(m, d)
        ours = _cut_gaps(handwritten, q)
        assert np.max(np.abs(d.efc_pos[:9] - ours)) <= 1e-12
        assert np.linalg.norm(ours) > 1e-2  # really off the closure


def test_handwritten_mjcf_read_and_written_again_is_the_same_model_for_mujoco(handwritten, rng):
    """MJCF -> ClosedChain -> MJCF (sites, a ball joint, a site weld for the body weld): at random states
    MuJoCo computes the same equality residuals (all rows, the weld's rotation included), constraint
    Jacobian, mass matrix and bias forces from both files. Tolerance 1e-13 on quantities of order 1:
    the placements are recomposed (a few ulps each)."""
    mujoco = _mujoco()
    again = chain_to_mjcf(handwritten, min_mass=0.0, min_inertia=0.0)
    assert '<weld name="flap_hold" site1=' in again and 'type="ball"' in again
    models = [mujoco.MjModel.from_xml_path(str(HANDWRITTEN)), mujoco.MjModel.from_xml_string(again)]
    datas = [mujoco.MjData(m) for m in models]
    model = handwritten.model
    for _ in range(3):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
        v = rng.normal(size=model.nv)
        out = []
        for m, d in zip(models, datas):
            d.qpos[:], d.qvel[:] = _qpos(handwritten, q), v
            mujoco.mj_forward(m, d)
            M = np.zeros((m.nv, m.nv))
            mujoco.mj_fullM(m, d, M)
            out.append((d.efc_pos.copy(), d.efc_J.copy(), M, d.qfrc_bias.copy()))
        for a, b in zip(*out):
            assert a.shape == b.shape and np.max(np.abs(a - b)) <= 1e-13


def test_pinocchio_41_parser_misplaces_two_of_the_handwritten_closures():
    """Documents the parser pitfalls the reader guards against (docs/mujoco.md): a connect anchored on a
    jointless body is placed at its parent joint's origin, and a site of the root body is dropped. If
    this fails after a Pinocchio upgrade, the parser was fixed: update the docs."""
    assert parser_constraint_mismatches(HANDWRITTEN) == ["coupler_pin", "arm_pin"]


def test_handwritten_closures_hold_at_qpos0(handwritten):
    """Body-semantics closures hold by construction at qpos0 (crank_j's ref = 30 degrees: qpos0 != 0)."""
    qpos0 = handwritten.model.referenceConfigurations["qpos0"]
    assert qpos0[0] == pytest.approx(np.pi / 6, abs=1e-15)
    assert np.max(np.abs(_cut_gaps(handwritten, qpos0))) <= 1e-12


def test_joint_locks_are_listed_but_are_no_closure(mech):
    text = mechanism_mjcf(mech, 1)
    assert mjcf_joint_locks(text) == {"slide": 0.0}
    assert len(load_closed_chain(text).constraints) == 3


# ---------------------------------------------------------------------------------------------------
# Bad MJCF: an error naming the element
# ---------------------------------------------------------------------------------------------------

GOOD = HANDWRITTEN.read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('anchor="0 0.02 0"', 'anchor="0 0,02 0"'), r"<connect name='coupler_pin'> anchor='0 0,02 0'"),
        (('pos="0.3 0 0" euler', 'pos="0.3 0" euler'), r"pos='0.3 0' has 2 numbers, expected 3"),
        (('<body name="base">', '<body name="base" pos="0 0 1">'), r"ignores the pose of a jointless root body"),
        (("</worldbody>", '<body name="other"/></worldbody>'), r"holds 2 bodies \['base', 'other'\]"),
        (("</equality>", '<tendon tendon1="t"/></equality>'), r"<tendon> equality is not supported"),
        (
            ("</equality>", '<joint joint1="crank_j" joint2="rocker_j"/></equality>'),
            r"couples joint .crank_j. to joint .rocker_j.",
        ),
        (('<motor name="crank_motor" joint="crank_j"/>', '<motor name="m" tendon="t"/>'), r"does not act on a joint"),
        (('site2="ground_pt"', 'site2="nowhere"'), r"site2='nowhere', which is not in the model"),  # crashes pin
        (('body2="rocker"', 'body2="nobody"'), r"body2='nobody', which is not in the model"),
        (('joint="crank_j"/>', 'joint="crank"/>'), r"\(an actuator\) names joint='crank'"),
        (('joint="crank_j"/>', 'joint="arm_ball"/>'), r"drives joint 'arm_ball', which has 3 dofs"),
    ],
)
def test_bad_mjcf_is_a_model_error_naming_it(edit, message):
    old, new = edit
    assert old in GOOD
    with pytest.raises(ModelError, match=message):
        load_closed_chain(GOOD.replace(old, new))


def test_mjcf_without_closures_is_refused():
    text = re.sub(r"<equality>.*?</equality>", "", GOOD, flags=re.S)
    with pytest.raises(ModelError, match="no <connect> or <weld> equality"):
        load_closed_chain(text)


def test_open_closure_at_the_reference_is_refused(four_bar):
    text = chain_to_mjcf(four_bar).replace('<site name="cut_C_2" pos="0 0 0.6"', '<site name="cut_C_2" pos="0 0 0.61"')
    with pytest.raises(ModelError, match=r"equality 'cut_C': its two frames are 1.000e-02 m"):
        load_closed_chain(text)


def test_mjcf_is_recognised_by_its_root_element():
    assert is_mjcf_text('<?xml version="1.0"?>\n<!-- a comment -->\n<mujoco model="x"/>')
    assert not is_mjcf_text('<?xml version="1.0"?>\n<robot name="mujoco"/>')


# ---------------------------------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------------------------------


def test_mjcf_command_writes_a_file_mujoco_loads(tmp_path):
    """The issue's acceptance check: ``pus3sp mjcf -o m.xml`` then ``mujoco.MjModel.from_xml_path``."""
    target = tmp_path / "m.xml"
    assert cli.main(["mjcf", "-o", str(target)]) == 0
    mujoco = _mujoco()
    m = mujoco.MjModel.from_xml_path(str(target))
    assert (m.nq, m.neq, m.nu) == (13, 4, 3)
    assert cli.main(["mjcf", "--configuration", "2", "-o", str(target)]) == 0
    assert mujoco.MjModel.from_xml_path(str(target)).neq == 3


def test_mjcf_command_exports_any_closed_chain_and_reads_mjcf_back(tmp_path):
    first, second = tmp_path / "fb.xml", tmp_path / "fb2.xml"
    assert cli.main(["mjcf", "--urdf", str(FOUR_BAR), "-o", str(first)]) == 0
    assert cli.main(["mjcf", "--urdf", str(first), "-o", str(second)]) == 0
    a, b = load_closed_chain(first), load_closed_chain(second)
    assert [str(n) for n in a.model.names] == [str(n) for n in b.model.names]
    assert np.max(np.abs(_cut_gaps(a, np.array([0.2, 0.1, -0.3])) - _cut_gaps(b, np.array([0.2, 0.1, -0.3])))) < 1e-15


@pytest.mark.parametrize(
    ("argv", "code", "message"),
    [
        (["--urdf", "URDF", "--configuration", "2"], 2, "--configuration applies to the 3PUS-S(P)"),
        (["--urdf", "MISSING"], 2, "cannot read URDF file"),
        (["-o", "UNWRITABLE"], 3, "cannot"),
    ],
)
def test_mjcf_command_errors_have_their_exit_codes(tmp_path, capsys, argv, code, message):
    subs = {"URDF": str(FOUR_BAR), "MISSING": str(tmp_path / "none.urdf"), "UNWRITABLE": str(tmp_path / "no" / "m.xml")}
    assert cli.main(["mjcf", *[subs.get(a, a) for a in argv]]) == code
    assert message in capsys.readouterr().err
