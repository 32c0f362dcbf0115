"""The robot.yaml reader: a plain URDF closed, actuated and re-jointed as a YAML file beside it says.

The convention is the LAAS/Gepetto parallel-robot zoo's (``closed_loop`` pairs of frames, ``type``
3d/6d, ``name_mot``, ``joint_name``/``joint_type``); the robots are written here: the library's
five-bar as a plain tree with a massless frame at the tip of each distal link. Closed at those two
frames it must be the library's five-bar (sizes, mass, loop Jacobian); the joint replacements are
checked against placements computed with numpy; every refusal names the file, the key and the line.
"""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pus3sp.closedchain.assembly import closure_gaps
from pus3sp.closedchain.formats import (
    MODEL_PATH_VARIABLE,
    RobotYaml,
    load_closed_chain,
    load_closed_chain_urdf_yaml,
    read_robot_yaml,
)
from pus3sp.closedchain.states import states_at
from pus3sp.errors import ModelError
from pus3sp.library import FiveBarParams, build_fivebar
from pus3sp.library.planar import AXIS
from pus3sp.library.urdf import UrdfWriter, bar_inertia, rot_y

P = FiveBarParams()
JOINTS = ("crank1", "distal1", "crank2", "distal2")
TRIANGLE_STL = (
    "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n"
)
CLOSED_3D = "closed_loop: [[P1, P2]]\ntype: [3d]\nname_mot: [crank1, crank2]\n"


def fivebar_tree(p: FiveBarParams = P, aligned: bool = False, transmissions: bool = False) -> str:
    """The five-bar of ``pus3sp.library.planar`` as a plain tree (no ``<loop_joint>``): the same links and
    joints, plus massless links ``P1``/``P2`` fixed at the tips of ``distal1_link``/``distal2_link``; with
    ``aligned`` each is turned to the world's axes at the assembly pose (so a weld holds there)."""
    t1, t3, t2, t4 = p.assembly()
    w = UrdfWriter("fivebar_tree")
    w.link("ground")
    for i, (crank, distal, t_c, t_d, x) in enumerate(
        ((p.crank1, p.distal1, t1, t3, 0.0), (p.crank2, p.distal2, t2, t4, p.ground)), start=1
    ):
        for name, link in ((f"crank{i}_link", crank), (f"distal{i}_link", distal)):
            w.link(
                name,
                mass=link.mass,
                com=(link.r, 0.0, 0.0),
                inertia=bar_inertia(link.mass, link.length, p.width, link.I),
            )
        w.joint(f"crank{i}", "revolute", "ground", f"crank{i}_link", (x, 0.0, 0.0), rot_y(-t_c), AXIS)
        w.joint(
            f"distal{i}",
            "revolute",
            f"crank{i}_link",
            f"distal{i}_link",
            (crank.length, 0.0, 0.0),
            rot_y(t_c - t_d),
            AXIS,
        )
        w.link(f"P{i}")
        turn = rot_y(t_d) if aligned else None  # the distal link is at rot_y(-t_d) in the world
        w.joint(f"P{i}_on_distal{i}", "fixed", f"distal{i}_link", f"P{i}", (distal.length, 0.0, 0.0), turn)
        if transmissions:
            w.transmission(f"crank{i}")
    return w.text()


def _write(folder: Path, yaml_text: str, urdf_text: str | None = None, name: str = "robot.urdf") -> Path:
    urdf = folder / name
    urdf.write_text(fivebar_tree() if urdf_text is None else urdf_text, encoding="utf-8")
    (folder / "robot.yaml").write_text(yaml_text, encoding="utf-8")
    return urdf


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), start=1) if needle in line)


def _in_order(chain, q_other: np.ndarray, other) -> np.ndarray:
    q = np.zeros(chain.model.nq)
    for name in JOINTS:
        q[chain.model.idx_qs[chain.joint_id(name)]] = q_other[other.model.idx_qs[other.joint_id(name)]]
    return q


def _body_placement(model: pin.Model, q: np.ndarray, link: str) -> pin.SE3:
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(link, pin.BODY)]


def _q_of(model: pin.Model, values: dict[str, float]) -> np.ndarray:
    q = pin.neutral(model)
    for name, value in values.items():
        q[model.idx_qs[model.getJointId(name)]] = value
    return q


def _se3_error(a: pin.SE3, b: pin.SE3) -> float:
    return float(np.max(np.abs(a.homogeneous - b.homogeneous)))


@pytest.fixture(scope="module")
def library():
    return build_fivebar(P)


@pytest.fixture(scope="module")
def tree():
    return pin.buildModelFromXML(fivebar_tree())


# -- (a) a 3d closure is the library's five-bar ---------------------------------------------------


def test_a_3d_pair_closes_the_five_bar_as_the_library_does(tmp_path, library):
    chain = load_closed_chain(_write(tmp_path, CLOSED_3D))
    assert (chain.model.nq, chain.model.nv, chain.nc) == (library.model.nq, library.model.nv, library.nc) == (4, 4, 3)
    assert [(lj.name, lj.type) for lj in chain.loops] == [("P1__P2", "spherical")]
    assert (chain.loops[0].side1.link, chain.loops[0].side2.link) == ("distal1_link", "distal2_link")
    assert chain.constraints[0].type == pin.ContactType.CONTACT_3D
    assert chain.constraints[0].reference_frame == pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    # The same inertias, summed in the same order (the massless tips add nothing).
    assert pin.computeTotalMass(chain.model) == pytest.approx(pin.computeTotalMass(library.model), abs=1e-14)


def test_a_3d_pair_has_the_library_loop_jacobian(tmp_path, library):
    """Off the closure, J = d(p1 - p2)/dq in world axes, columns matched by joint name. Both models put
    the tips at the same places through the same joint placements (the tip frames are composed once
    more, round-off ~1e-16 m); 1e-12 leaves room, a misplaced tip moves entries by ~0.1."""
    chain = load_closed_chain(_write(tmp_path, CLOSED_3D))
    q_library = np.array([0.3, -0.7, 1.1, 0.4])
    q = _in_order(chain, q_library, library)
    J, J_library = states_at(chain, q).J[0], states_at(library, q_library).J[0]
    cols, cols_library = chain.v_indices(JOINTS), library.v_indices(JOINTS)
    assert np.max(np.abs(J_library[:, cols_library])) > 0.1
    assert np.max(np.abs(J[:, cols] - J_library[:, cols_library])) <= 1e-12


# -- (b) a 6d closure is a weld --------------------------------------------------------------------


def test_a_6d_pair_is_a_weld_assembled_where_the_frames_coincide(tmp_path):
    urdf = _write(tmp_path, "closed_loop: [[P1, P2]]\ntype: [6D]\n", fivebar_tree(aligned=True))
    chain = load_closed_chain(urdf)
    assert [(lj.name, lj.type) for lj in chain.loops] == [("P1__P2", "fixed")] and chain.nc == 6
    assert chain.constraints[0].type == pin.ContactType.CONTACT_6D
    gap = closure_gaps(chain.model, chain.loops, chain.constraints, pin.neutral(chain.model))[0]
    assert max(gap.distance, gap.turn) <= 1e-12
    # Its first three rows are the point's: the 3d closure's Jacobian (world axes both).
    (tmp_path / "robot.yaml").write_text("closed_loop: [[P1, P2]]\ntype: [3d]\n", encoding="utf-8")
    point = load_closed_chain(urdf)
    q = np.array([0.2, -0.5, 0.9, 0.3])
    assert np.max(np.abs(states_at(chain, q).J[0][:3] - states_at(point, q).J[0])) <= 1e-12


# -- (c) joint replacements ------------------------------------------------------------------------


def test_spherical_makes_a_ball_at_the_same_placement(tmp_path, tree):
    chain = load_closed_chain(_write(tmp_path, CLOSED_3D + "joint_name: [distal1]\njoint_type: [SPHERICAL]\n"))
    model = chain.model
    jid = chain.joint_id("distal1")
    assert model.joints[jid].shortname() == "JointModelSpherical"
    assert (model.nqs[jid], model.nvs[jid], model.nq, model.nv) == (4, 3, 7, 6)
    for link in ("distal1_link", "P1"):
        ours, theirs = _body_placement(model, pin.neutral(model), link), _body_placement(tree, pin.neutral(tree), link)
        assert _se3_error(ours, theirs) <= 1e-12
    # The joints kept keep their URDF limits (the writer's +-1e3 rad, 1e6 N m, 1e3 rad/s).
    for name in ("crank1", "crank2", "distal2"):
        iq, iv = model.idx_qs[chain.joint_id(name)], chain.v_index(name)
        assert (model.lowerPositionLimit[iq], model.upperPositionLimit[iq]) == (-1e3, 1e3)
        assert (model.upperEffortLimit[iv], model.upperVelocityLimit[iv]) == (1e6, 1e3)


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_a_ujoint_is_two_revolutes_about_the_joint_frame_axes(tmp_path, tree):
    """distal1 becomes distal1_X (about x of its joint frame) then distal1_Y (about y), the URDF axis
    (0, -1, 0) unused: distal1_link is at oM(crank1_link) * M_joint * Rx(a) * Ry(b), built in numpy."""
    chain = load_closed_chain(_write(tmp_path, CLOSED_3D + "joint_name: [distal1]\njoint_type: [UJOINT_XY]\n"))
    model = chain.model
    names = [str(n) for n in model.names]
    assert "distal1" not in names and names.index("distal1_X") + 1 == names.index("distal1_Y")
    assert [model.joints[model.getJointId(n)].shortname() for n in ("distal1_X", "distal1_Y")] == [
        "JointModelRX",
        "JointModelRY",
    ]
    assert model.parents[model.getJointId("distal1_Y")] == model.getJointId("distal1_X")
    assert model.existFrame("distal1_X", pin.JOINT) and model.existFrame("distal1_Y", pin.JOINT)
    assert (model.nq, model.nv) == (5, 5)
    a, b, c = 0.4, -0.7, 0.3
    ours = _body_placement(model, _q_of(model, {"distal1_X": a, "distal1_Y": b, "crank1": c}), "distal1_link")
    crank = _body_placement(tree, _q_of(tree, {"crank1": c}), "crank1_link")
    joint = tree.jointPlacements[tree.getJointId("distal1")]
    R = crank.rotation @ joint.rotation @ _rx(a) @ _ry(b)
    p = crank.translation + crank.rotation @ joint.translation
    assert np.max(np.abs(ours.rotation - R)) <= 1e-12 and np.max(np.abs(ours.translation - p)) <= 1e-12
    # The body rides on the second revolute: it carries the tip frame and the cut.
    assert model.frames[model.getFrameId("distal1_link", pin.BODY)].parentJoint == model.getJointId("distal1_Y")
    assert chain.loops[0].side1.link == "distal1_link"


def test_fixed_removes_the_joint_and_keeps_the_child_where_it_was(tmp_path, tree):
    chain = load_closed_chain(_write(tmp_path, CLOSED_3D + "joint_name: [distal2]\njoint_type: [FIXED]\n"))
    model = chain.model
    assert not model.existJointName("distal2") and (model.nq, model.nv) == (tree.nq - 1, tree.nv - 1)
    values = {"crank1": 0.2, "distal1": -0.3, "crank2": 0.5}
    ours = _body_placement(model, _q_of(model, values), "distal2_link")
    theirs = _body_placement(tree, _q_of(tree, values), "distal2_link")
    assert _se3_error(ours, theirs) <= 1e-12
    # The tip now rides on crank2's body; the locked body's mass is merged into it.
    assert chain.loops[0].side2.link == "crank2_link"
    assert pin.computeTotalMass(model) == pytest.approx(pin.computeTotalMass(tree), abs=1e-14)


# -- (d) the actuated joints -----------------------------------------------------------------------


def test_name_mot_names_the_actuated_joints_in_its_order(tmp_path):
    chain = load_closed_chain(_write(tmp_path, "closed_loop: [[P1, P2]]\ntype: [3d]\nname_mot: [crank2, crank1]\n"))
    assert chain.actuated == ("crank2", "crank1")
    assert list(chain.v_indices(chain.actuated)) == [chain.v_index("crank2"), chain.v_index("crank1")]


def test_without_name_mot_the_urdf_transmissions_are_the_actuators(tmp_path):
    chain = load_closed_chain(
        _write(tmp_path, "closed_loop: [[P1, P2]]\ntype: [3d]\n", fivebar_tree(transmissions=True))
    )
    assert chain.actuated == ("crank1", "crank2")


def test_a_locked_joint_cannot_be_actuated(tmp_path):
    yaml_text = (
        "closed_loop: [[P1, P2]]\ntype: [3d]\nname_mot: [crank1, distal2]\njoint_name: [distal2]\njoint_type: [FIXED]\n"
    )
    urdf = _write(tmp_path, yaml_text)
    with pytest.raises(ModelError, match=r"robot\.yaml, line 3: name_mot\[1\]: 'distal2' is FIXED in joint_type"):
        load_closed_chain(urdf)


# -- (e) meshes ------------------------------------------------------------------------------------


def _with_mesh(uri: str) -> str:
    mesh = f'<visual name="part"><geometry><mesh filename="{uri}"/></geometry></visual>'
    return fivebar_tree().replace('<link name="crank1_link">', '<link name="crank1_link">' + mesh, 1)


def test_an_empty_package_mesh_resolves_beside_the_urdf(tmp_path, monkeypatch):
    monkeypatch.delenv(MODEL_PATH_VARIABLE, raising=False)
    (tmp_path / "part.stl").write_text(TRIANGLE_STL, encoding="utf-8")
    chain = load_closed_chain(_write(tmp_path, CLOSED_3D, _with_mesh("package:///part.stl")))
    assert chain.missing_meshes == ()
    (part,) = [g for g in chain.visual_model.geometryObjects if g.meshPath.endswith(".stl")]
    assert part.meshPath == str(tmp_path / "part.stl")
    assert part.parentJoint == chain.joint_id("crank1")


def test_a_mesh_resolves_through_pus3sp_model_path(tmp_path, monkeypatch):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "part.stl").write_text(TRIANGLE_STL, encoding="utf-8")
    (tmp_path / "robot").mkdir()
    monkeypatch.setenv(MODEL_PATH_VARIABLE, str(tmp_path / "meshes"))
    chain = load_closed_chain(_write(tmp_path / "robot", CLOSED_3D, _with_mesh("package:///part.stl")))
    assert str(tmp_path / "meshes" / "part.stl") in [g.meshPath for g in chain.visual_model.geometryObjects]


def test_a_missing_mesh_warns_naming_the_file_and_the_uri_and_is_recorded(tmp_path, monkeypatch):
    monkeypatch.delenv(MODEL_PATH_VARIABLE, raising=False)
    urdf = _write(tmp_path, CLOSED_3D, _with_mesh("package:///missing.stl"))
    with pytest.warns(
        UserWarning, match=rf"^{re.escape(str(urdf))}: <link name='crank1_link'>: mesh 'package:///missing"
    ):
        chain = load_closed_chain(urdf)
    assert chain.missing_meshes == ("package:///missing.stl",)
    assert [g.meshPath for g in chain.visual_model.geometryObjects if g.meshPath.endswith(".stl")] == []


# -- dispatch --------------------------------------------------------------------------------------


def test_an_explicit_loops_file_closes_a_urdf_of_any_name(tmp_path):
    urdf = tmp_path / "fivebar.urdf"
    urdf.write_text(fivebar_tree(), encoding="utf-8")
    loops = tmp_path / "closures.yml"
    loops.write_text(CLOSED_3D, encoding="utf-8")
    assert load_closed_chain(urdf, loops=loops).nc == 3
    assert load_closed_chain_urdf_yaml(str(urdf), str(loops)).actuated == ("crank1", "crank2")
    assert load_closed_chain(fivebar_tree(), loops=str(loops)).nc == 3  # the URDF as text


def test_a_urdf_with_loop_joints_and_a_yaml_is_refused_naming_both(tmp_path):
    from pus3sp.library.planar import fivebar_urdf

    urdf = _write(tmp_path, CLOSED_3D, fivebar_urdf(P))
    with pytest.raises(ModelError, match=rf"{re.escape(str(urdf))} declares <loop_joint> \['P'\] and .*robot\.yaml"):
        load_closed_chain(urdf)


def test_loops_with_a_document_that_is_not_a_urdf_is_refused(tmp_path):
    loops = tmp_path / "robot.yaml"
    loops.write_text(CLOSED_3D, encoding="utf-8")
    with pytest.raises(ModelError, match=r"closes a URDF, not a mjcf document"):
        load_closed_chain("<mujoco model='m'/>", loops=loops)


def test_a_pair_not_assembled_is_refused_unless_assemble(tmp_path):
    """P1 against distal2's proximal end: 0.35 m apart at the file's pose."""
    urdf = _write(tmp_path, "closed_loop: [[P1, distal2_link]]\ntype: [3d]\n")
    with pytest.raises(
        ModelError, match=r"robot\.yaml, line 1: closed_loop\[0\]: the frames 'P1' and 'distal2_link' are"
    ):
        load_closed_chain(urdf)
    chain = load_closed_chain(urdf, assemble=True)
    gap = closure_gaps(chain.model, chain.loops, chain.constraints, pin.neutral(chain.model))[0]
    assert gap.distance == pytest.approx(P.distal1.length, abs=1e-12)


# -- (f) errors ------------------------------------------------------------------------------------


def test_read_robot_yaml_gives_the_checked_contents(tmp_path):
    path = tmp_path / "robot.yaml"
    path.write_text(
        "closed_loop:\n  - [a, b]\n  - ['c', \"d\"]\ntype: [3D, 6d]\njoint_name: [j]\njoint_type: [ujoint_zx]\n",
        encoding="utf-8",
    )
    spec = read_robot_yaml(path)
    assert spec == RobotYaml(str(path), (("a", "b"), ("c", "d")), ("3d", "6d"), (), ("j",), ("UJOINT_ZX",))
    assert spec.where("closed_loop", 1) == f"{path}, line 3: closed_loop[1]"


@pytest.mark.parametrize(
    ("yaml_text", "needle", "message"),
    [
        (
            "closed_loop: [[P1, P2]]\ntype: [3d]\nclosed_loops: []\n",
            "closed_loops",
            r"closed_loops: unknown key; the keys are \['closed_loop', 'type'",
        ),
        (
            "closed_loop: [[P1, P2]]\ntype: [3d, 3d]\n",
            "type",
            r"type: has 2 entries and closed_loop 1: the two are parallel lists",
        ),
        (
            CLOSED_3D + "joint_name: [distal1, distal2]\njoint_type: [FIXED]\n",
            "joint_type",
            r"joint_type: has 1 entries and joint_name 2",
        ),
        (
            CLOSED_3D + "joint_name: [distal1]\njoint_type: [BALL]\n",
            "joint_type",
            r"joint_type\[0\]: 'BALL' is not one of \['SPHERICAL', 'FIXED', 'UJOINT_XY'",
        ),
        ("closed_loop: [[P1, P2]]\ntype: [2d]\n", "type", r"type\[0\]: '2d' is not one of \['3d', '6d'\]"),
        (
            "closed_loop: [[P1, P2, P3]]\ntype: [3d]\n",
            "closed_loop",
            r"closed_loop\[0\]: expected a pair \[frame1, frame2\]",
        ),
        (
            "closed_loop: P1\ntype: [3d]\n",
            "closed_loop",
            r"closed_loop: expected a non-empty list of \[frame1, frame2\] pairs",
        ),
        (
            "closed_loop: [[P1, P2]]\ntype: [3d]\nname_mot: [crank1, 7]\n",
            "name_mot",
            r"name_mot\[1\]: expected a name \(a string; quote it",
        ),
        (
            "closed_loop: [[P1, P2]]\ntype: [3d]\nname_mot: [crank1, crank1]\n",
            "name_mot",
            r"name_mot\[1\]: 'crank1' is given twice",
        ),
        ("closed_loop: [[P1, P2]]\ntype: [3d]\ntype: [6d]\n", "type: [6d]", r"type: given twice \(first at line 2\)"),
        (CLOSED_3D + "joint_name: [distal1]\n", "joint_name", r"joint_name: is given without joint_type"),
        ("closed_loop: [[P1, P2]\ntype: [3d]\n", "type", r"not valid YAML"),
    ],
)
def test_a_bad_yaml_is_refused_naming_the_file_the_key_and_the_line(tmp_path, yaml_text, needle, message):
    urdf = _write(tmp_path, yaml_text)
    line = _line_of(yaml_text, needle)
    with pytest.raises(ModelError, match=rf"^{re.escape(str(tmp_path / 'robot.yaml'))}, line {line}: {message}"):
        load_closed_chain(urdf)


@pytest.mark.parametrize(
    ("yaml_text", "needle", "message"),
    [
        ("closed_loop: [[P1, P2]]\ntype: [3d]\n# a comment\nname_mot: [crank1]\n", None, None),
        (
            "type: [3d]\nclosed_loop:\n  - [P1, P3]\n",
            "[P1, P3]",
            r"closed_loop\[0\]: the URDF has no link or joint 'P3' \(no frame of that name\)",
        ),
        (
            CLOSED_3D + "joint_name: [distal3]\njoint_type: [SPHERICAL]\n",
            "joint_name",
            r"joint_name\[0\]: 'distal3' is not a joint of the URDF \(did you mean",
        ),
        (
            CLOSED_3D + "joint_name: [P1_on_distal1]\njoint_type: [SPHERICAL]\n",
            "joint_name",
            r"joint_name\[0\]: 'P1_on_distal1' is a fixed joint of the URDF",
        ),
        (
            "closed_loop: [[P1, P2]]\ntype: [3d]\nname_mot: [crank3]\n",
            "name_mot",
            r"name_mot\[0\]: 'crank3' is not a joint of the URDF",
        ),
        (
            "closed_loop: [[P1, distal1_link]]\ntype: [3d]\n",
            "closed_loop",
            r"closed_loop\[0\]: 'P1' and 'distal1_link' are on the same body",
        ),
    ],
)
def test_a_yaml_naming_what_the_urdf_lacks_is_refused_naming_the_key_and_the_line(tmp_path, yaml_text, needle, message):
    urdf = _write(tmp_path, yaml_text)
    if needle is None:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert load_closed_chain(urdf).actuated == ("crank1",)
        return
    line = _line_of(yaml_text, needle)
    with pytest.raises(ModelError, match=rf"^{re.escape(str(tmp_path / 'robot.yaml'))}, line {line}: {message}"):
        load_closed_chain(urdf)


def test_an_empty_or_unreadable_yaml_is_refused(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing\n", encoding="utf-8")
    with pytest.raises(ModelError, match=rf"^{re.escape(str(empty))}: the file is empty"):
        read_robot_yaml(empty)
    with pytest.raises(ModelError, match=r"cannot read YAML file .*nowhere\.yaml"):
        read_robot_yaml(tmp_path / "nowhere.yaml")
    listed = tmp_path / "list.yaml"
    listed.write_text("- closed_loop\n", encoding="utf-8")
    with pytest.raises(ModelError, match=rf"^{re.escape(str(listed))}, line 1: expected a mapping of the keys"):
        read_robot_yaml(listed)
