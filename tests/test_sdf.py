"""The SDF reader: an SDF model loads as the closed chain it describes.

The four-bar of ``pus3sp.library.planar`` is written here as an SDF whose link frames are NOT the
library's (each is turned and shifted by its own offset, every joint frame is turned again, so the
axes, inertial and visual poses all have to be converted) and must give the library URDF's chain:
same sizes, masses, loop Jacobian and crank torque. Cassie (example-robot-data) is read as a real
robot: its tree, its four ball-joint cuts, its mass, one cut point recomputed from the file with numpy,
its springs and dampers, its meshes. The errors name the file, the element and the line.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from closedchain_reference import motion, periodic_law
from pus3sp.closedchain.assembly import closure_gaps
from pus3sp.closedchain.chain import JointDynamics
from pus3sp.closedchain.forces import trajectory_inverse_dynamics
from pus3sp.closedchain.formats import (
    MODEL_PATH_VARIABLE,
    chain_from_sdf_text,
    format_of_text,
    load_closed_chain,
    resolve_model_uri,
)
from pus3sp.closedchain.states import states_at
from pus3sp.errors import ModelError
from pus3sp.library import FourBarParams, build_fourbar
from pus3sp.library.planar import AXIS
from pus3sp.library.urdf import bar_inertia

P = FourBarParams()
JOINTS = ("crank", "coupler", "rocker")
#: Each SDF link frame in the library's link frame: (rpy [rad], xyz [m]); arbitrary, none an identity.
OFFSETS = {
    "ground": ((0.2, -0.4, 0.9), (0.03, -0.02, 0.01)),
    "crank_link": ((0.7, 0.1, -0.3), (0.02, 0.05, -0.04)),
    "coupler_link": ((-0.5, 0.8, 0.2), (0.21, -0.03, 0.02)),
    "rocker_link": ((1.1, -0.6, 0.4), (-0.05, 0.04, 0.15)),
}
#: Each joint frame in the library's child link frame: a rotation only (rpy [rad]).
JOINT_TURNS = {
    "crank": (0.3, 0.2, -0.1),
    "coupler": (-0.4, 0.5, 0.6),
    "rocker": (0.9, -0.2, 0.3),
    "C": (0.1, 0.7, -1.2),
}


def _se3(rpy, xyz) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz, dtype=float))


def _rot(angle: float) -> np.ndarray:
    """A library link's frame at planar angle ``angle``: rotation about +y by -angle."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _pose_text(M: pin.SE3) -> str:
    return " ".join(repr(float(x)) for x in (*M.translation, *pin.rpy.matrixToRpy(M.rotation)))


def fourbar_sdf(p: FourBarParams = P, axis_frame: str = "joint", relative_links: bool = False) -> str:
    """The library's four-bar as SDF, in link frames of our own (``OFFSETS``), the joint C a ``ball``.

    Args:
        axis_frame: ``"joint"`` (``<xyz>`` in the joint frame, SDF 1.6), ``"parent_model"``
            (``<use_parent_model_frame>``, SDF 1.6) or ``"expressed_in"`` (``expressed_in="__model__"``, 1.7).
        relative_links: give the moving links' poses ``relative_to`` their parent link (SDF 1.7).
    """
    t2, t3, t4 = p.assembly()
    B = p.crank.length * np.array([math.cos(t2), 0.0, math.sin(t2)])
    library = {  # the library's link frames in the world at the assembly pose
        "ground": pin.SE3.Identity(),
        "crank_link": pin.SE3(_rot(t2), np.zeros(3)),
        "coupler_link": pin.SE3(_rot(t3), B),
        "rocker_link": pin.SE3(_rot(t4), np.array([p.ground, 0.0, 0.0])),
    }
    T = {name: _se3(*off) for name, off in OFFSETS.items()}
    frame = {name: library[name] * T[name] for name in library}  # our SDF link frames
    bars = {"ground": (p.ground, None), "crank_link": (p.crank.length, p.crank)}
    bars |= {"coupler_link": (p.coupler.length, p.coupler), "rocker_link": (p.rocker.length, p.rocker)}
    parent_of = {"crank_link": "ground", "coupler_link": "crank_link", "rocker_link": "ground"}
    version = "1.7" if axis_frame == "expressed_in" or relative_links else "1.6"
    sdf = ET.Element("sdf", {"version": version})
    model = ET.SubElement(sdf, "model", {"name": "fourbar"})
    for name, (length, link) in bars.items():
        el = ET.SubElement(model, "link", {"name": name})
        pose = ET.SubElement(el, "pose")
        if relative_links and name in parent_of:
            pose.set("relative_to", parent_of[name])
            pose.text = _pose_text(frame[parent_of[name]].actInv(frame[name]))
        else:
            pose.text = _pose_text(frame[name])
        inertial = ET.SubElement(el, "inertial")
        com = 0.0 if link is None else link.r
        ET.SubElement(inertial, "pose").text = _pose_text(T[name].actInv(pin.SE3(np.eye(3), np.array([com, 0, 0]))))
        ET.SubElement(inertial, "mass").text = "3.0" if link is None else repr(link.mass)
        I3 = np.eye(3) if link is None else bar_inertia(link.mass, link.length, p.width, link.I)
        tensor = ET.SubElement(inertial, "inertia")
        for key, (i, j) in {
            "ixx": (0, 0),
            "ixy": (0, 1),
            "ixz": (0, 2),
            "iyy": (1, 1),
            "iyz": (1, 2),
            "izz": (2, 2),
        }.items():
            ET.SubElement(tensor, key).text = repr(float(I3[i, j]))
        visual = ET.SubElement(el, "visual", {"name": f"{name}_bar"})
        mid = pin.SE3(np.eye(3), np.array([0.5 * length, 0.0, 0.0]))
        ET.SubElement(visual, "pose").text = _pose_text(T[name].actInv(mid))
        box = ET.SubElement(ET.SubElement(ET.SubElement(visual, "geometry"), "box"), "size")
        box.text = f"{length!r} {p.width!r} {p.width!r}"
    ends = {"crank": ("ground", "crank_link"), "coupler": ("crank_link", "coupler_link")}
    ends |= {"rocker": ("ground", "rocker_link"), "C": ("coupler_link", "rocker_link")}
    for name, (parent, child) in ends.items():
        el = ET.SubElement(model, "joint", {"name": name, "type": "ball" if name == "C" else "revolute"})
        at = np.array([p.rocker.length, 0.0, 0.0]) if name == "C" else np.zeros(3)
        turn = pin.SE3(pin.rpy.rpyToMatrix(*JOINT_TURNS[name]), at)
        joint = library[child] * turn  # the joint frame in the world
        ET.SubElement(el, "pose").text = _pose_text(frame[child].actInv(joint))
        ET.SubElement(el, "parent").text = parent
        ET.SubElement(el, "child").text = child
        axis = ET.SubElement(el, "axis")
        in_joint = turn.rotation.T @ np.array(AXIS)
        in_model = joint.rotation @ in_joint
        xyz = ET.SubElement(axis, "xyz")
        xyz.text = " ".join(repr(float(x)) for x in (in_joint if axis_frame == "joint" else in_model))
        if axis_frame == "parent_model":
            ET.SubElement(axis, "use_parent_model_frame").text = "true"
        elif axis_frame == "expressed_in":
            xyz.set("expressed_in", "__model__")
        if name != "C":
            limit = ET.SubElement(axis, "limit")
            ET.SubElement(limit, "lower").text = "-10"
            ET.SubElement(limit, "upper").text = "10"
    ET.indent(sdf)
    return '<?xml version="1.0"?>\n' + ET.tostring(sdf, encoding="unicode") + "\n"


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), start=1) if needle in line)


def _in_library_order(chain, q_library: np.ndarray, library) -> np.ndarray:
    q = np.zeros(chain.model.nq)
    for name in JOINTS:
        q[chain.model.idx_qs[chain.joint_id(name)]] = q_library[library.model.idx_qs[library.joint_id(name)]]
    return q


@pytest.fixture(scope="module")
def library():
    return build_fourbar(P)


@pytest.fixture(scope="module")
def sdf_fourbar(library):
    chain = load_closed_chain(fourbar_sdf())
    chain.model.gravity = library.model.gravity
    return chain


# -- the four-bar ---------------------------------------------------------------------------------


def test_an_sdf_document_is_read_by_the_sdf_reader():
    assert format_of_text(fourbar_sdf()) == "sdf"


def test_the_four_bar_sdf_has_the_library_four_bar_sizes_and_mass(sdf_fourbar, library):
    """The ground is fixed (its 3 kg are not the moving mass); C is one 3-row spherical cut."""
    assert (sdf_fourbar.model.nq, sdf_fourbar.model.nv, sdf_fourbar.nc) == (3, 3, 3)
    assert (library.model.nq, library.nc) == (sdf_fourbar.model.nq, sdf_fourbar.nc)
    assert [lj.name for lj in sdf_fourbar.loops] == ["C"] and sdf_fourbar.loops[0].type == "spherical"
    # Masses are copied, not computed: equal to the last bit but for the summation order.
    assert pin.computeTotalMass(sdf_fourbar.model) == pytest.approx(pin.computeTotalMass(library.model), abs=1e-14)
    assert sdf_fourbar.actuated == ()


def test_the_four_bar_sdf_has_the_library_loop_jacobian(sdf_fourbar, library):
    """At a configuration off the closure, J = d(p1 - p2)/dq in world axes, columns matched by joint name.
    The two models place the same bodies through different frames: they agree to round-off in the
    composed placements (~1e-16 m per product, entries ~0.5 m); 1e-12 leaves room, a wrong pose
    convention moves entries by ~0.1."""
    q_library = np.array([0.3, -0.7, 1.1])
    q = _in_library_order(sdf_fourbar, q_library, library)
    J = states_at(sdf_fourbar, q).J[0]
    J_library = states_at(library, q_library).J[0]
    cols = [sdf_fourbar.v_index(n) for n in JOINTS]
    cols_library = [library.v_index(n) for n in JOINTS]
    assert np.max(np.abs(J_library[:, cols_library])) > 0.1
    assert np.max(np.abs(J[:, cols] - J_library[:, cols_library])) <= 1e-12


def test_the_four_bar_sdf_gives_the_library_crank_torque_along_a_motion(sdf_fourbar, library):
    """A full crank turn with an oscillation on top: the masses, inertias (given in turned inertial
    frames), joint axes and gravity are the library's, so the torques agree to round-off (~1e-13 N m
    for torques of a few N m and condition numbers ~4); 1e-9 N m is the bound asked for."""
    t = np.linspace(0.0, 1.0, 101)
    law = periodic_law(["crank"], [0.6], drift=[2 * math.pi])
    ours = trajectory_inverse_dynamics(sdf_fourbar, motion(["crank"], t, law), unknown=["crank"])
    theirs = trajectory_inverse_dynamics(library, motion(["crank"], t, law))
    assert ours.is_valid() and theirs.is_valid()
    assert np.max(np.abs(theirs.u[:, 0])) > 1.0
    assert np.max(np.abs(ours.u[:, 0] - theirs.u[:, 0])) <= 1e-9


@pytest.mark.parametrize(
    ("axis_frame", "relative_links"), [("parent_model", False), ("expressed_in", False), ("joint", True)]
)
def test_the_axis_frames_and_relative_poses_give_the_same_chain(sdf_fourbar, axis_frame, relative_links):
    """``use_parent_model_frame`` (1.6), ``expressed_in="__model__"`` (1.7) and link poses ``relative_to``
    their parent (1.7) describe the same mechanism: same loop Jacobian at a configuration (round-off
    in the converted axes and composed poses, ~1e-16; 1e-12)."""
    chain = load_closed_chain(fourbar_sdf(axis_frame=axis_frame, relative_links=relative_links))
    q = np.array([0.4, -0.2, 0.9])
    assert np.max(np.abs(states_at(chain, q).J[0] - states_at(sdf_fourbar, q).J[0])) <= 1e-12


def test_a_fixed_joint_closing_a_loop_is_a_weld_assembled_at_the_file_pose():
    """A link ``tip`` fixed to the rocker (tree) and to the coupler (the cut): a 6-row weld whose two
    frames coincide at q = 0 to round-off (~1e-16 m and rad). Poses ``relative_to`` a joint (1.7)."""
    tip = (
        '<link name="tip"><pose relative_to="C">0.01 0.02 0.03 0.3 0.2 0.1</pose><inertial><mass>0.1</mass>'
        '</inertial></link><joint name="tip_on_rocker" type="fixed"><parent>rocker_link</parent><child>tip</child>'
        '</joint><joint name="tip_on_coupler" type="fixed"><pose relative_to="coupler">0 0 0 0.5 0 0</pose>'
        "<parent>coupler_link</parent><child>tip</child></joint></model>"
    )
    chain = chain_from_sdf_text(fourbar_sdf(relative_links=True).replace("</model>", tip))
    assert [(lj.name, lj.type) for lj in chain.loops] == [("C", "spherical"), ("tip_on_coupler", "fixed")]
    assert chain.nc == 9
    gaps = closure_gaps(chain.model, chain.loops, chain.constraints, pin.neutral(chain.model))
    assert max(max(g.distance, g.turn) for g in gaps) <= 1e-12


def test_an_sdf_file_loads_by_its_path_and_names_itself_in_errors(tmp_path):
    path = tmp_path / "fourbar.sdf"
    path.write_text(fourbar_sdf(), encoding="utf-8")
    assert load_closed_chain(path).model.nq == 3
    bad = tmp_path / "bad.sdf"
    bad.write_text(fourbar_sdf().replace("<lower>-10</lower>", "<lower>nan</lower>", 1), encoding="utf-8")
    with pytest.raises(ModelError, match=rf"^{re.escape(str(bad))}, line \d+: <lower> of <joint name='crank'>"):
        load_closed_chain(str(bad))


# -- Cassie (example-robot-data) ------------------------------------------------------------------


def _sdf_pose(el: ET.Element) -> pin.SE3:
    """A ``<pose>`` read with numpy alone: x y z, then R = Rz(yaw) Ry(pitch) Rx(roll)."""
    x, y, z, r, p, w = (float(v) for v in el.findtext("pose").split())
    cr, sr, cp, sp, cw, sw = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(w), math.sin(w)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cw, -sw, 0], [sw, cw, 0], [0, 0, 1]])
    return pin.SE3(Rz @ Ry @ Rx, np.array([x, y, z]))


def test_cassie_has_22_tree_dofs(cassie):
    """26 joints: 22 revolutes (the 8 without <limit> stay one-coordinate revolutes) and 4 ball cuts."""
    assert (cassie.model.nq, cassie.model.nv) == (22, 22)


def test_cassie_is_cut_at_its_four_ball_joints(cassie):
    names = {"left-pitch-rod-joint", "right-pitch-rod-joint", "left-plantar-foot-joint", "right-plantar-foot-joint"}
    assert {lj.name for lj in cassie.loops} == names
    assert all(lj.type == "spherical" for lj in cassie.loops) and cassie.nc == 12


def test_cassie_cuts_close_at_the_neutral_pose(cassie):
    """Both sides of a cut are the same point of the file mapped through two branches: closed to
    round-off (~1e-15 m); 1e-9 m is the precision of the file's rounded numbers."""
    p = states_at(cassie, pin.neutral(cassie.model)).cut_points[0]
    assert np.max(np.linalg.norm(p[:, 0] - p[:, 1], axis=1)) <= 1e-9


def test_cassie_weighs_22_61_kg_below_the_fixed_pelvis(cassie):
    """The sum of the 22 moving links' <mass> (the 10.33 kg pelvis is the fixed base)."""
    assert pin.computeTotalMass(cassie.model) == pytest.approx(22.61, abs=0.01)


def test_cassie_plantar_cut_point_is_where_the_file_puts_the_joint(cassie, cassie_file):
    """The world position of ``left-plantar-foot-joint``, from the file with numpy alone: its pose is
    in its child's (left-foot) frame. Both sides of the chain's cut, through the pelvis and the two
    branches of the tree at q = 0, are there to round-off (~1e-15 m; 1e-12)."""
    model = ET.parse(cassie_file).getroot().find("model")
    link = {el.get("name"): el for el in model.findall("link")}
    joint = next(el for el in model.findall("joint") if el.get("name") == "left-plantar-foot-joint")
    assert joint.findtext("child").strip() == "left-foot" and joint.findtext("parent").strip() == "left-plantar-rod"
    world = (_sdf_pose(link["left-foot"]) * _sdf_pose(joint)).translation
    k = [lj.name for lj in cassie.loops].index("left-plantar-foot-joint")
    p = states_at(cassie, pin.neutral(cassie.model)).cut_points[0, k]
    assert cassie.loops[k].side1.link == "left-plantar-rod" and cassie.loops[k].side2.link == "left-foot"
    assert np.max(np.abs(p[0] - world)) <= 1e-12 and np.max(np.abs(p[1] - world)) <= 1e-12


def test_cassie_springs_and_dampers_are_recorded(cassie):
    """The file's <dynamics>: knee-shin 1500 N m/rad, tarsus-spring 1250, damping 1 on the motors,
    0.01 on the pitch-rod balls (a cut's own)."""
    passive = {d.joint: d for d in cassie.passive}
    for side in ("left", "right"):
        assert passive[f"{side}-knee-shin-joint"] == JointDynamics(f"{side}-knee-shin-joint", 0.1, 0.0, 1500.0, 0.0)
        assert passive[f"{side}-tarsus-spring-joint"].spring_stiffness == 1250.0
        assert passive[f"{side}-knee-op"].damping == 1.0
        assert passive[f"{side}-pitch-rod-joint"].damping == 0.01
    # a tree joint's damping is also on the Pinocchio model
    assert cassie.model.damping[cassie.v_index("left-knee-op")] == 1.0


def test_cassie_meshes_resolve_from_example_robot_data(cassie):
    assert cassie.missing_meshes == ()
    meshes = [g.meshPath for g in cassie.visual_model.geometryObjects]
    assert len(meshes) == 23 and all(Path(m).is_file() and m.endswith(".stl") for m in meshes)


# -- meshes ---------------------------------------------------------------------------------------

TRIANGLE_STL = (
    "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n"
)


def _with_mesh(uri: str) -> str:
    mesh = f"<visual name='part'><geometry><mesh><uri>{uri}</uri></mesh></geometry></visual>"
    return fourbar_sdf().replace('<visual name="crank_link_bar">', mesh + '<visual name="crank_link_bar">', 1)


def test_a_missing_mesh_warns_naming_the_file_and_the_uri_and_is_recorded(tmp_path, monkeypatch):
    monkeypatch.delenv(MODEL_PATH_VARIABLE, raising=False)
    path = tmp_path / "robot.sdf"
    path.write_text(_with_mesh("model://nowhere/meshes/part.stl"), encoding="utf-8")
    with pytest.warns(
        UserWarning, match=rf"{re.escape(str(path))}, line \d+: .*'model://nowhere/meshes/part.stl' not found"
    ):
        chain = load_closed_chain(path)
    assert chain.missing_meshes == ("model://nowhere/meshes/part.stl",)
    assert [g.name for g in chain.visual_model.geometryObjects if g.meshPath.endswith(".stl")] == []


def test_a_model_uri_resolves_through_pus3sp_model_path(tmp_path, monkeypatch):
    (tmp_path / "models" / "thing" / "meshes").mkdir(parents=True)
    stl = tmp_path / "models" / "thing" / "meshes" / "part.stl"
    stl.write_text(TRIANGLE_STL, encoding="utf-8")
    (tmp_path / "robot").mkdir()
    path = tmp_path / "robot" / "robot.sdf"
    path.write_text(_with_mesh("model://thing/meshes/part.stl"), encoding="utf-8")
    monkeypatch.setenv(MODEL_PATH_VARIABLE, str(tmp_path / "models"))
    chain = load_closed_chain(path)
    assert chain.missing_meshes == ()
    assert str(stl) in [g.meshPath for g in chain.visual_model.geometryObjects]


def test_a_model_uri_resolves_against_an_ancestor_of_the_file(tmp_path):
    """``model://pkg/robots/meshes/x.stl`` beside ``pkg/`` (as example-robot-data's), and ``package://pkg/x``
    inside it."""
    (tmp_path / "pkg" / "robots" / "deep").mkdir(parents=True)
    stl = tmp_path / "pkg" / "meshes" / "x.stl"
    stl.parent.mkdir()
    stl.write_text(TRIANGLE_STL, encoding="utf-8")
    folder = tmp_path / "pkg" / "robots" / "deep"
    assert resolve_model_uri("model://pkg/meshes/x.stl", folder, search=()) == stl
    assert resolve_model_uri("package://anything/meshes/x.stl", folder, search=()) == stl
    assert resolve_model_uri("model://pkg/meshes/y.stl", folder, search=()) is None


# -- errors ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", ["0 -1,5 0", "nan 0 1", "0 1"])
def test_a_malformed_number_is_refused_naming_the_joint_and_the_line(bad):
    text = fourbar_sdf()
    good = _line_of(text, "<xyz>")  # the first joint's axis: the crank's
    lines = text.splitlines()
    lines[good - 1] = f"        <xyz>{bad}</xyz>"
    with pytest.raises(ModelError) as err:
        chain_from_sdf_text("\n".join(lines), source="four.sdf")
    assert str(err.value).startswith(f"four.sdf, line {good}: <xyz> of <joint name='crank'>: {bad!r}")


def test_a_universal_tree_joint_is_refused_naming_it():
    text = fourbar_sdf().replace('<joint name="coupler" type="revolute">', '<joint name="coupler" type="universal">')
    line = _line_of(text, '<joint name="coupler"')
    with pytest.raises(
        ModelError, match=rf"line {line}: <joint name='coupler'>: type='universal' in the spanning tree"
    ):
        chain_from_sdf_text(text)


def test_a_revolute_joint_closing_a_loop_is_a_revolute_cut_with_the_library_crank_torque(library):
    """An SDF revolute joint whose child is in the tree already is a ``<loop_joint type="revolute">``: 5 rows,
    its axis the joint's (in the joint frame, link1's cut frame), the frames assembled at the file pose. Its
    crank torque is the library's spherical cut's (the hinge's extra rows are redundant in the plane) to the
    bound of the spherical SDF four-bar's test, 1e-9 N m."""
    text = fourbar_sdf().replace('<joint name="C" type="ball">', '<joint name="C" type="revolute">')
    chain = load_closed_chain(text)
    chain.model.gravity = library.model.gravity
    (lj,) = chain.loops
    assert (lj.type, chain.nc) == ("revolute", 5)
    turn = pin.rpy.rpyToMatrix(*JOINT_TURNS["C"])
    assert np.allclose(lj.axis, turn.T @ np.array(AXIS), atol=1e-15)
    t = np.linspace(0.0, 1.0, 51)
    law = periodic_law(["crank"], [0.6], drift=[2 * math.pi])
    ours = trajectory_inverse_dynamics(chain, motion(["crank"], t, law), unknown=["crank"])
    theirs = trajectory_inverse_dynamics(library, motion(["crank"], t, law))
    assert ours.is_valid() and theirs.is_valid()
    assert np.max(np.abs(ours.u[:, 0] - theirs.u[:, 0])) <= 1e-9


def test_a_prismatic_joint_closing_a_loop_is_a_prismatic_cut():
    """A prismatic joint closing the loop is a ``<loop_joint type="prismatic">`` with the joint's axis."""
    text = fourbar_sdf().replace('<joint name="C" type="ball">', '<joint name="C" type="prismatic">')
    chain = load_closed_chain(text)
    (lj,) = chain.loops
    turn = pin.rpy.rpyToMatrix(*JOINT_TURNS["C"])
    assert (lj.type, chain.nc) == ("prismatic", 5)
    assert np.allclose(lj.axis, turn.T @ np.array(AXIS), atol=1e-15)


def test_a_relative_to_naming_no_frame_is_refused():
    text = fourbar_sdf(relative_links=True).replace('relative_to="crank_link"', 'relative_to="crank_lnk"')
    with pytest.raises(ModelError, match=r"<pose> of <link name='coupler_link'>: 'crank_lnk' names neither"):
        chain_from_sdf_text(text)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t: t.replace("</model>", "</model><model name='two'/>"), "holds 2 <model> elements"),
        (lambda t: t.replace("</model>", "<include><uri>model://x</uri></include></model>"), "a nested <include>"),
        (lambda t: t.replace("</model>", "<model name='inner'/></model>"), "a nested <model>"),
    ],
)
def test_a_document_that_is_not_one_flat_model_is_refused(change, message):
    with pytest.raises(ModelError, match=message):
        chain_from_sdf_text(change(fourbar_sdf()))


def test_a_model_without_a_loop_is_refused():
    text = fourbar_sdf()
    start = text.index('<joint name="C"')
    text = text[:start] + text[text.index("</joint>", start) + len("</joint>") :]
    with pytest.raises(ModelError, match="no joint closes a loop"):
        chain_from_sdf_text(text)
