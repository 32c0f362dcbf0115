"""No model data dropped between MJCF and pus3sp (issue 23 item 3, issue 21 item 4).

Reading: a body without ``<inertial>`` has the inertia MuJoCo computes from its geoms (MuJoCo itself is the
reference, and one box is derived by hand); what the reader cannot represent (mesh inertias, negative masses,
a gear of 0, joint couplings, URDF ``<mimic>``) is refused naming it. Writing: whatever ``pus3sp mjcf``
writes reads back as the same model (masses, inertias, joint placements, cut frames), Cassie's export keeps
its meshes and the pelvis's inertia, and ``--base free`` puts the pelvis on a ``<freejoint>``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pus3sp import cli
from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.closedchain.formats.mjcf_read import read_mjcf_actuated_joints
from pus3sp.closedchain.formats.mjcf_write import chain_to_mjcf
from pus3sp.errors import ModelError
from pus3sp.library import build_delta, build_fivebar, build_fourbar
from pus3sp.model.mechanism import build_mechanism
from pus3sp.params import MechanismParams

DATA = Path(__file__).resolve().parent / "data"
FOUR_BAR = DATA / "four_bar.urdf"
EPS = np.finfo(float).eps


def _mujoco():
    return pytest.importorskip("mujoco", reason="MuJoCo (the `mujoco` package of the test extra) is not installed")


# A hinge per body at the body's origin (so Pinocchio's joint frame is the body frame), one closure (the reader
# needs one), angles in radians. Each body exercises one rule of MuJoCo's inertia from geoms.
GEOM_BODIES = {
    "box": '<geom type="box" size="0.1 0.2 0.3" pos="0.05 0 0"/>',
    "turned_box": '<geom type="box" size="0.1 0.2 0.3" pos="0.05 -0.02 0.1" euler="0.3 -0.2 0.7"/>',
    "sphere_mass": '<geom type="sphere" size="0.05" pos="0 0.3 0" mass="2"/>',
    "capsule_fromto": '<geom type="capsule" size="0.02" fromto="0 0 0 0.3 0.1 -0.05" density="500"/>',
    "cylinder": '<geom type="cylinder" size="0.03 0.1" pos="0 0 -0.2" quat="0.9 0.1 -0.3 0.2"/>',
    "box_fromto": '<geom type="box" size="0.02 0.04" fromto="0.1 0 0 0.1 0.2 0.3"/>',
    "ellipsoid": '<geom type="ellipsoid" size="0.03 0.05 0.07" pos="0.1 0 -0.2" axisangle="1 1 0 0.4"/>',
    "several": '<geom type="box" size="0.05 0.05 0.05"/><geom type="sphere" size="0.04" pos="0.2 0 0" density="7800"/>'
    '<geom type="capsule" size="0.01 0.1" pos="0 0.1 0" zaxis="1 1 0"/>',
    "default_class": '<geom class="steel"/>',
    "group_outside_range": '<geom type="box" size="0.05 0.05 0.05"/><geom type="box" size="0.05 0.05 0.05" group="4" '
    'pos="1 0 0"/>',
    "downwards_fromto": '<geom type="box" size="0.02 0.04" fromto="0 0 0.3 0 0 0"/>',
    "ellipsoid_fromto": '<geom type="ellipsoid" size="0.02 0.04" fromto="0 0.1 0.3 0.2 0 0"/>',
    "cylinder_fromto": '<geom type="cylinder" size="0.02" fromto="0 0.1 0.3 -0.2 0 0"/>',
}


def _geom_mjcf(compiler: str = 'angle="radian" inertiagrouprange="0 3"', extra_body: str = "") -> str:
    bodies = "".join(
        f'<body name="{name}" pos="0 0 {0.1 * k}"><joint name="{name}_j" type="hinge" axis="0 1 0"/>{geoms}</body>'
        for k, (name, geoms) in enumerate(GEOM_BODIES.items())
    )
    return f"""<mujoco model="geoms"><compiler {compiler}/>
  <default><default class="steel"><geom type="box" size="0.02 0.03 0.04" density="7850"/></default></default>
  <worldbody><body name="base">{bodies}{extra_body}<site name="s0" pos="0 0 0"/></body></worldbody>
  <equality><connect name="pin" body1="box" anchor="0 0 0"/></equality>
</mujoco>"""


def _pinocchio_inertia(chain: ClosedChain, body: str) -> pin.Inertia:
    return chain.model.inertias[chain.model.getJointId(f"{body}_j")]


def test_a_body_without_inertial_has_the_inertia_of_its_box_derived_by_hand():
    """Box of half sizes (0.1, 0.2, 0.3) m at x = 0.05 m, MuJoCo's default density 1000 kg/m^3:
    m = 1000 * 8 * 0.1 * 0.2 * 0.3 = 48 kg; about its centre I = m/3 diag(b^2 + c^2, a^2 + c^2, a^2 + b^2)
    = 16 diag(0.13, 0.10, 0.05) = diag(2.08, 1.6, 0.8) kg m^2."""
    chain = load_closed_chain(_geom_mjcf())
    Y = _pinocchio_inertia(chain, "box")
    assert abs(Y.mass - 48.0) <= 8 * EPS * 48.0
    np.testing.assert_allclose(Y.lever, [0.05, 0.0, 0.0], rtol=0, atol=8 * EPS)
    np.testing.assert_allclose(Y.inertia, np.diag([2.08, 1.6, 0.8]), rtol=0, atol=16 * EPS * 2.08)


@pytest.mark.parametrize("mode", ["auto", "true"])
def test_inertias_from_geoms_equal_mujocos(mode):
    """MuJoCo's body_mass, body_ipos and the inertia it stores as principal moments body_inertia in the frame
    body_iquat, for every geom rule; with inertiafromgeom="true" the geoms override an <inertial>. MuJoCo's
    principal axes come from its own eigen-solver: round-off of the largest moment (1e-12 of it is the bound,
    some 200 times what is measured)."""
    mujoco = _mujoco()
    decoy = (
        '<body name="decoy"><joint name="decoy_j" type="hinge"/><inertial pos="0 0 0" mass="9" diaginertia="1 1 1"/>'
    )
    decoy += '<geom type="sphere" size="0.1"/></body>'
    text = _geom_mjcf(f'angle="radian" inertiagrouprange="0 3" inertiafromgeom="{mode}"', decoy)
    chain = load_closed_chain(text)
    m = mujoco.MjModel.from_xml_string(text)
    for body in [*GEOM_BODIES, "decoy"]:
        b = m.body(body).id
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, m.body_iquat[b])
        R = R.reshape(3, 3)
        expected = R @ np.diag(m.body_inertia[b]) @ R.T
        Y = _pinocchio_inertia(chain, body)
        scale = float(np.max(m.body_inertia[b]))
        assert abs(Y.mass - m.body_mass[b]) <= 1e-12 * m.body_mass[b], body
        np.testing.assert_allclose(Y.lever, m.body_ipos[b], rtol=0, atol=1e-12, err_msg=body)
        np.testing.assert_allclose(Y.inertia, expected, rtol=0, atol=1e-12 * scale, err_msg=body)
    assert (_pinocchio_inertia(chain, "decoy").mass == 9.0) == (mode == "auto")


def test_a_mesh_geom_giving_a_body_its_inertia_is_refused_naming_the_body():
    """Pinocchio 4.1 gives such a body 1 kg and a unit inertia; MuJoCo computes the mesh's volume."""
    text = (
        _geom_mjcf()
        .replace('<geom class="steel"/>', '<geom name="shell" type="mesh" mesh="part"/>')
        .replace("<worldbody>", '<asset><mesh name="part" file="part.stl"/></asset><worldbody>')
    )
    with pytest.raises(ModelError, match=r"body 'default_class' takes its inertia from its geoms.*<geom name='shell'>"):
        load_closed_chain(text)


def test_a_frame_element_is_refused_rather_than_read_without_its_geoms():
    text = _geom_mjcf().replace('<geom class="steel"/>', '<frame pos="0 0 1"><geom class="steel"/></frame>')
    with pytest.raises(ModelError, match=r"<frame> in <worldbody> is not supported"):
        load_closed_chain(text)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('mass="2"', 'mass="-2"', r"<geom> mass='-2' is negative"),
        ('density="500"', 'density="-500"', r"<geom> density='-500' is negative"),
        ("<geom class=", '<inertial pos="0 0 0" mass="-1" diaginertia="1 1 1"/><geom class=', "mass='-1' is negative"),
    ],
)
def test_a_negative_mass_or_density_in_mjcf_is_refused(old, new, message):
    text = _geom_mjcf()
    assert old in text
    with pytest.raises(ModelError, match=message):
        load_closed_chain(text.replace(old, new, 1))


def test_a_negative_mass_in_mjcf_is_exit_2_naming_it(tmp_path, capsys):
    path = tmp_path / "neg.xml"
    path.write_text(_geom_mjcf().replace('mass="2"', 'mass="-2"'), encoding="utf-8")
    assert cli.main(["mjcf", "--urdf", str(path), "-o", str(tmp_path / "out.xml")]) == 2
    assert "mass='-2' is negative" in capsys.readouterr().err


def test_option_gravity_is_the_models_gravity_and_its_flag_turns_it_off():
    text = _geom_mjcf().replace("<worldbody>", '<option gravity="0.5 0 -3.7"/><worldbody>')
    np.testing.assert_array_equal(load_closed_chain(text).model.gravity.linear, [0.5, 0.0, -3.7])
    off = text.replace(
        '<option gravity="0.5 0 -3.7"/>', '<option gravity="0 0 -9.81"><flag gravity="disable"/></option>'
    )
    np.testing.assert_array_equal(load_closed_chain(off).model.gravity.linear, [0.0, 0.0, 0.0])


def test_a_motor_gear_is_accepted_and_a_gear_of_zero_is_refused():
    """The table reports the joint's generalized force whatever the gear (the actuator's force times it)."""
    text = _geom_mjcf().replace("</mujoco>", '<actuator><motor name="m" joint="box_j" gear="50"/></actuator></mujoco>')
    assert load_closed_chain(text).actuated == ("box_j",)
    with pytest.raises(ModelError, match=r"actuator <motor name='m'> on joint 'box_j' has gear 0.0: it drives nothing"):
        read_mjcf_actuated_joints(text.replace('gear="50"', 'gear="0 0 0 0 0 0"'))


def test_a_urdf_mimic_joint_is_refused_naming_it_and_its_line(tmp_path, capsys):
    limit = '<limit lower="-6.3" upper="6.3" effort="100" velocity="100"/>'
    text = FOUR_BAR.read_text(encoding="utf-8").replace(
        f'{limit}\n  </joint>\n  <link name="coupler">',
        f'{limit}\n    <mimic joint="crank_joint" multiplier="2"/>\n  </joint>\n  <link name="coupler">',
    )
    assert "<mimic" in text
    line = text.splitlines().index('    <mimic joint="crank_joint" multiplier="2"/>') + 1
    with pytest.raises(ModelError, match=rf"line {line}: joint 'coupler_joint' mimics joint 'crank_joint'"):
        load_closed_chain(text)
    path = tmp_path / "mimic.urdf"
    path.write_text(text, encoding="utf-8")
    assert cli.main(["mjcf", "--urdf", str(path)]) == 2
    assert "mimics joint 'crank_joint'" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------------
# Round trips: read(write(chain)) is the chain
# ---------------------------------------------------------------------------------------------------


def _loop_across_a_fixed_joint() -> ClosedChain:
    """The four-bar with a second cut between two links joined by a fixed joint (coupler_tip, fixed to the
    coupler 0.9 m along x, and the coupler's point there): both sides on one Pinocchio body."""
    text = FOUR_BAR.read_text(encoding="utf-8").replace(
        "</robot>",
        '<loop_joint name="across_fixed" type="spherical"><link1 link="coupler_tip"/>'
        '<link2 link="coupler" xyz="0.9 0 0"/></loop_joint></robot>',
    )
    return load_closed_chain(text)


CHAINS = {
    "four_bar": build_fourbar,
    "five_bar": build_fivebar,
    "delta": build_delta,
    "four_bar_file": lambda: load_closed_chain(FOUR_BAR),
    "loop_across_a_fixed_joint": _loop_across_a_fixed_joint,
    "3PUS-S(P)": lambda: build_mechanism(MechanismParams()).chain,
}


def _cut_frames(chain: ClosedChain, q: np.ndarray) -> np.ndarray:
    """The world placements of both frames of every cut (homogeneous matrices stacked), at q."""
    data = chain.model.createData()
    pin.forwardKinematics(chain.model, data, q)
    return np.array(
        [
            [
                (data.oMi[c.joint1_id] * c.joint1_placement).homogeneous,
                (data.oMi[c.joint2_id] * c.joint2_placement).homogeneous,
            ]
            for c in chain.constraints
        ]
    )


@pytest.mark.parametrize("name", list(CHAINS))
def test_what_the_writer_writes_the_reader_reads_back_as_the_same_model(name, rng):
    """Masses, inertias (10 dynamic parameters per joint, the universe's included), joint placements, joint
    types, cut types and both cut frames in the world at random configurations. The writer prints every number
    in full (repr) but composes placements and moves inertias between frames: a few round-offs of the model's
    largest length (bound 64 eps of it)."""
    chain = CHAINS[name]()
    back = load_closed_chain(chain_to_mjcf(chain, min_mass=0.0, min_inertia=0.0))
    a, b = chain.model, back.model
    assert [str(n) for n in a.names] == [str(n) for n in b.names]
    assert [j.shortname() for j in a.joints] == [j.shortname() for j in b.joints]
    scale = max(1.0, max(float(np.max(np.abs(M.translation))) for M in a.jointPlacements))
    for j in range(a.njoints):
        assert np.max(np.abs(a.jointPlacements[j].homogeneous - b.jointPlacements[j].homogeneous)) <= 64 * EPS * scale
        pa, pb = a.inertias[j].toDynamicParameters(), b.inertias[j].toDynamicParameters()
        assert np.max(np.abs(pa - pb)) <= 64 * EPS * max(1.0, float(np.max(np.abs(pa)))) * scale**2, str(a.names[j])
    assert [c.type for c in chain.constraints] == [c.type for c in back.constraints]
    assert [lj.name for lj in chain.loops] == [lj.name for lj in back.loops]
    for _ in range(3):
        q = pin.integrate(a, pin.neutral(a), rng.uniform(-1.0, 1.0, a.nv))
        assert np.max(np.abs(_cut_frames(chain, q) - _cut_frames(back, q))) <= 64 * EPS * scale


def test_the_mjcf_command_writes_a_loop_across_a_fixed_joint_that_it_reads_back(tmp_path):
    """Before, the reader refused its own output ("joins two frames of the same body"); MuJoCo loads it too."""
    src = tmp_path / "fb.urdf"
    src.write_text(
        FOUR_BAR.read_text(encoding="utf-8").replace(
            "</robot>",
            '<loop_joint name="across_fixed" type="spherical"><link1 link="coupler_tip"/>'
            '<link2 link="coupler" xyz="0.9 0 0"/></loop_joint></robot>',
        ),
        encoding="utf-8",
    )
    first, second = tmp_path / "a.xml", tmp_path / "b.xml"
    assert cli.main(["mjcf", "--urdf", str(src), "-o", str(first)]) == 0
    assert cli.main(["mjcf", "--urdf", str(first), "-o", str(second)]) == 0
    assert [lj.name for lj in load_closed_chain(second).loops] == ["cut_C", "across_fixed"]
    assert _mujoco().MjModel.from_xml_path(str(first)).neq == 2


# ---------------------------------------------------------------------------------------------------
# Cassie out: meshes, the pelvis's inertia, a free base
# ---------------------------------------------------------------------------------------------------

#: Cassie's weight with the pelvis fixed, 323.1414 N (issue 21), over g = 9.81 m/s^2: the total mass [kg].
CASSIE_MASS = 323.1414 / 9.81


@pytest.fixture(scope="module")
def cassie_exports(cassie_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("cassie")
    paths = {}
    for base in ("fixed", "free"):
        paths[base] = out / f"cassie_{base}.xml"
        assert cli.main(["mjcf", "--model", str(cassie_file), "--base", base, "--out", str(paths[base])]) == 0
    return paths


def _world_inertias_mujoco(mujoco, m) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """body name -> (mass, centre of mass, inertia about it), in the world at qpos0."""
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    out = {}
    for b in range(1, m.nbody):
        R = d.ximat[b].reshape(3, 3)
        out[m.body(b).name] = (float(m.body_mass[b]), d.xipos[b].copy(), R @ np.diag(m.body_inertia[b]) @ R.T)
    return out


def test_cassie_exported_loads_in_mujoco_with_its_meshes_and_every_bodys_inertia(cassie, cassie_exports):
    """Each of our bodies (a joint's, the pelvis's on the universe) against the MuJoCo body that carries its
    joint: mass to 1e-12 relative; centre of mass and inertia in the world at the file's pose to 1e-12 of
    the largest (MuJoCo's principal axes come from its eigen-solver; written numbers are repr-exact)."""
    mujoco = _mujoco()
    m = mujoco.MjModel.from_xml_path(str(cassie_exports["fixed"]))
    assert m.nmesh > 0 and sum(m.geom_type == mujoco.mjtGeom.mjGEOM_MESH) == len(cassie.visual_model.geometryObjects)
    theirs = _world_inertias_mujoco(mujoco, m)
    model = cassie.model
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    for j in range(model.njoints):
        body = "pelvis" if j == 0 else m.body(m.jnt_bodyid[m.joint(str(model.names[j])).id]).name
        mass, com, inertia = theirs[body]
        Y = data.oMi[j].act(model.inertias[j])
        assert abs(mass - Y.mass) <= 1e-12 * Y.mass, body
        np.testing.assert_allclose(com, Y.lever, rtol=0, atol=1e-12, err_msg=body)
        np.testing.assert_allclose(
            inertia, Y.inertia, rtol=0, atol=1e-12 * float(np.max(np.abs(Y.inertia))), err_msg=body
        )
    assert abs(float(np.sum(m.body_mass)) - CASSIE_MASS) <= 1e-6  # 323.1414 N is given to 1e-4 N: 1e-5 kg
    assert abs(float(np.sum(m.body_mass)) - sum(Y.mass for Y in model.inertias)) <= 1e-12 * CASSIE_MASS


def test_cassie_exported_with_a_free_base_has_its_pelvis_on_a_freejoint(cassie, cassie_exports):
    mujoco = _mujoco()
    m = mujoco.MjModel.from_xml_path(str(cassie_exports["free"]))
    free = [k for k in range(m.njnt) if m.jnt_type[k] == mujoco.mjtJoint.mjJNT_FREE]
    assert len(free) == 1
    pelvis = m.jnt_bodyid[free[0]]
    assert m.body(pelvis).name == "pelvis" and m.body_parentid[pelvis] == 0
    assert abs(m.body_mass[pelvis] - cassie.model.inertias[0].mass) <= 1e-12 * m.body_mass[pelvis]
    np.testing.assert_allclose(m.qpos0[:3], [0.0, 0.0, 1.01], rtol=0, atol=1e-15)  # the file's pose
    assert m.nq == cassie.model.nq + 7 and m.nmesh > 0
    assert abs(float(np.sum(m.body_mass)) - CASSIE_MASS) <= 1e-6


def test_cassie_exports_read_back_into_pus3sp(cassie, cassie_exports):
    fixed, free = (load_closed_chain(cassie_exports[b]) for b in ("fixed", "free"))
    assert fixed.model.nq == cassie.model.nq and free.model.joints[1].shortname() == "JointModelFreeFlyer"
    total = sum(Y.mass for Y in cassie.model.inertias)
    for chain in (fixed, free):
        assert abs(sum(Y.mass for Y in chain.model.inertias) - total) <= 1e-12 * total
        assert len(chain.visual_model.geometryObjects) == len(cassie.visual_model.geometryObjects)


def test_a_free_base_read_back_is_written_again_on_a_top_level_freejoint(cassie_exports, tmp_path):
    """MuJoCo takes a <freejoint> on a top-level body only; the chain read back has a free-flyer root."""
    again = tmp_path / "again.xml"
    assert cli.main(["mjcf", "--model", str(cassie_exports["free"]), "--out", str(again)]) == 0
    mujoco = _mujoco()
    m0, m1 = (mujoco.MjModel.from_xml_path(str(p)) for p in (cassie_exports["free"], again))
    assert m1.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m1.body_parentid[m1.jnt_bodyid[0]] == 0
    assert (m1.nq, m1.nbody, m1.nmesh) == (m0.nq, m0.nbody, m0.nmesh)
    np.testing.assert_allclose(m1.body_mass, m0.body_mass, rtol=1e-12, atol=0)


def test_mjcf_base_free_is_refused_for_the_3pus(capsys):
    assert cli.main(["mjcf", "--base", "free"]) == 2
    assert "--base free applies to a chain given by --urdf" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------------
# The documented rule: every link ending a branch carries mass (or a loop or an actuator holds it)
# ---------------------------------------------------------------------------------------------------

DANGLING = (
    '<joint name="flag_joint" type="revolute"><parent link="rocker"/><child link="flag"/>'
    '<origin xyz="0 0 0.3"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
    '<link name="flag"/>'
)


def test_a_massless_link_ending_a_branch_that_nothing_holds_is_refused_naming_it(tmp_path, capsys):
    text = FOUR_BAR.read_text(encoding="utf-8").replace("</robot>", DANGLING + "</robot>")
    with pytest.raises(
        ModelError, match=r"link 'flag' ends a branch \(moved by joint 'flag_joint'\) and carries no mass"
    ):
        load_closed_chain(text)
    path = tmp_path / "dangling.urdf"
    path.write_text(text, encoding="utf-8")
    assert cli.main(["mjcf", "--urdf", str(path)]) == 2
    assert "link 'flag' ends a branch" in capsys.readouterr().err


def test_a_massless_branch_end_is_fine_when_it_has_mass_a_cut_or_an_actuator():
    """The paper's rods are massless and end at a cut; a massless actuated leaf's torque is 0; with mass the
    balance determines the joint."""
    massive = DANGLING.replace(
        '<link name="flag"/>',
        '<link name="flag"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" '
        'izz="1e-4"/></inertial></link>',
    )
    driven = DANGLING + '<transmission name="t"><joint name="flag_joint"/></transmission>'
    for extra in (massive, driven):
        chain = load_closed_chain(FOUR_BAR.read_text(encoding="utf-8").replace("</robot>", extra + "</robot>"))
        assert chain.model.existJointName("flag_joint")
    rods = build_mechanism(MechanismParams()).chain.model
    assert all(rods.inertias[rods.getJointId(f"U{i}_b")].mass == 0.0 for i in (1, 2, 3))
