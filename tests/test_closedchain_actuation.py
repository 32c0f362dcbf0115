"""Mobility, actuation and redundant loop rows: the engine answers only what the physics determines.

* A motion must prescribe as many joints as the chain's mobility (nv - rank J), and as many generalized
  forces must be unknown: a mismatch is refused with the numbers, never answered by least squares.
* A sample whose regular force system has no solution (a passive joint the motion drives) is flagged
  ``unbalanced`` and carries no force.
* Whether an actuator force is determined is judged relative to the whole loop Jacobian: an actuator
  carrying the whole mechanism (its loop-Jacobian column is round-off) has a unique force.
* A loop that the model makes planar only to its data's rounding (an axis tilted by 5e-8 rad, as
  Cassie's SDF has) closes on its other rows; what the redundant row leaves is reported as the data's
  closure defect, and the forces are those of the planar chain.

Every chain here is written in the test from the library's four-bar and five-bar (pus3sp.library).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from closedchain_reference import motion, periodic_law
from pus3sp.closedchain import JointMotion, complete_states, load_closed_chain, trajectory_inverse_dynamics
from pus3sp.errors import ClosureError, ModelError
from pus3sp.library import build_fivebar, build_fourbar
from pus3sp.library.planar import AXIS, FourBarParams, _planar_rotation
from pus3sp.library.urdf import UrdfWriter, bar_inertia

P = FourBarParams()
T = np.linspace(0.0, 1.0, 101)
EPS = np.finfo(float).eps


def fourbar(*, turntable: bool = False, tilt: float = 0.0, pendulum: bool = False, actuated=("crank",)) -> str:
    """The library's four-bar (crank at A, pin C cut by a ball), optionally on a turntable turning about the
    world z axis, with the rocker's axis tilted by ``tilt`` rad out of the plane's normal, and with a
    pendulum hanging from the middle of the coupler."""
    t2, t3, t4 = P.assembly()
    w = UrdfWriter("fourbar_variant")
    w.link("ground")
    base = "ground"
    if turntable:
        w.link("turntable", mass=2.0, com=(0.2, 0.0, 0.0), inertia=np.diag([0.02, 0.02, 0.03]))
        w.joint("yaw", "revolute", "ground", "turntable", (0, 0, 0), None, (0.0, 0.0, 1.0))
        base = "turntable"
    for name, link in (("crank_link", P.crank), ("coupler_link", P.coupler), ("rocker_link", P.rocker)):
        w.link(name, mass=link.mass, com=(link.r, 0, 0), inertia=bar_inertia(link.mass, link.length, P.width, link.I))
    w.joint("crank", "revolute", base, "crank_link", (0, 0, 0), _planar_rotation(t2), AXIS)
    w.joint(
        "coupler", "revolute", "crank_link", "coupler_link", (P.crank.length, 0, 0), _planar_rotation(t3 - t2), AXIS
    )
    tilted = (math.sin(tilt), math.cos(tilt), 0.0)
    w.joint("rocker", "revolute", base, "rocker_link", (P.ground, 0, 0), _planar_rotation(t4), tilted)
    w.loop_joint("C", "spherical", "coupler_link", (P.coupler.length, 0, 0), "rocker_link", (P.rocker.length, 0, 0))
    if pendulum:
        w.link("bob", mass=0.3, com=(0.0, 0.0, -0.1), inertia=np.diag([1e-4, 1e-4, 1e-4]))
        w.joint("swing", "revolute", "coupler_link", "bob", (P.coupler.length / 2, 0, 0), None, AXIS)
    for name in actuated:
        w.transmission(name)
    return w.text()


def crank_law(extra: dict[str, float] | None = None):
    """The crank turning about its assembly angle (and any other joint held at a constant value)."""
    names = ["crank", *(extra or {})]
    offset = [0.0, *(extra or {}).values()]
    amplitude = [0.5] + [0.0] * len(extra or {})
    return names, periodic_law(names, amplitude, omega=2 * math.pi, offset=offset)


def test_one_actuator_for_a_fivebar_of_mobility_two_is_refused_with_the_numbers():
    chain = build_fivebar()
    law = periodic_law(("crank1", "crank2"), [0.3, -0.2])
    with pytest.raises(ModelError, match=r"rank 2 \(1 redundant\): mobility 2, but only 1 generalized force"):
        trajectory_inverse_dynamics(chain, motion(("crank1", "crank2"), T, law), unknown=["crank1"])


def test_prescribing_two_joints_of_a_fourbar_of_mobility_one_is_refused():
    chain = build_fourbar()
    names, law = crank_law()
    closed = complete_states(chain, motion(names, T, law))
    cols = [chain.v_index("crank"), chain.v_index("rocker")]
    both = JointMotion.from_samples(("crank", "rocker"), T, closed.x[:, cols], closed.v[:, cols], closed.a[:, cols])
    with pytest.raises(ModelError, match=r"mobility 1, but the motion prescribes 2 joint\(s\)"):
        trajectory_inverse_dynamics(chain, both, unknown=["crank"])


def test_two_actuators_for_one_degree_of_freedom_are_refused_as_redundant_actuation():
    chain = build_fourbar()
    names, law = crank_law()
    with pytest.raises(ModelError, match=r"the actuation is redundant"):
        trajectory_inverse_dynamics(chain, motion(names, T, law), unknown=["crank", "rocker"])


def test_a_passive_joint_the_motion_drives_is_refused_naming_it():
    """Actuating the crank and the coupler (both in the loop) leaves the pendulum driven with nothing to hold
    it: no force balances its generalized force at any configuration, so no force is given."""
    chain = load_closed_chain(fourbar(pendulum=True, actuated=("crank", "coupler")))
    names, law = crank_law({"swing": 0.4})
    with pytest.raises(ModelError, match=r"cannot balance the generalized force of \['swing'\]"):
        trajectory_inverse_dynamics(chain, motion(names, T, law))


def test_with_the_pendulum_actuated_its_static_torque_is_the_moment_of_its_weight():
    """At rest, u_swing = -axis . (r x m g): r from the swing joint to the bob's centre of mass and the
    joint's axis from Pinocchio's forward kinematics (not the engine)."""
    import pinocchio as pin

    chain = load_closed_chain(fourbar(pendulum=True, actuated=("crank", "swing")))
    still = JointMotion.from_samples(("crank", "swing"), np.array([0.0]), [[0.2, 0.4]], [[0.0, 0.0]], [[0.0, 0.0]])
    forces = trajectory_inverse_dynamics(chain, still)
    assert forces.singular[0] == "" and forces.is_valid()
    model = chain.model
    data = model.createData()
    pin.forwardKinematics(model, data, forces.states.q[0])
    j = model.getJointId("swing")
    M = data.oMi[j]
    r = M.rotation @ model.inertias[j].lever
    axis = M.rotation @ np.array(AXIS, dtype=float)
    weight = model.inertias[j].mass * np.array([0.0, 0.0, -9.81])
    expected = -axis @ np.cross(r, weight)
    assert abs(expected) > 0.05  # the premise: a moment to hold
    assert forces.u[0, 1] == pytest.approx(expected, abs=1e-12)


def test_an_actuator_carrying_the_whole_mechanism_has_its_force_though_its_loop_column_is_round_off():
    """The turntable's rotation moves both sides of the cut together, so its loop-Jacobian column is
    round-off; the cut forces are internal to its subtree, so its torque is the RNEA torque itself
    (independent of the cut forces): u_yaw = tau_tree[yaw] to round-off of the torques."""
    chain = load_closed_chain(fourbar(turntable=True, actuated=("yaw", "crank")))
    law = periodic_law(("yaw", "crank"), [0.7, 0.5], omega=2 * math.pi, offset=[0.0, 0.0])
    forces = trajectory_inverse_dynamics(chain, motion(("yaw", "crank"), T, law))
    yaw = chain.v_index("yaw")
    assert np.max(np.abs(forces.states.J[:, :, yaw])) < 1e-12  # the premise: a round-off column
    assert np.all(np.isfinite(forces.u)) and forces.is_valid()
    scale = np.max(np.abs(forces.tau_tree))
    np.testing.assert_allclose(forces.u[:, 0], forces.tau_tree[:, yaw], atol=1e3 * EPS * scale)


def test_a_planar_loop_cut_by_a_ball_has_one_redundant_row_along_the_planes_normal():
    forces = trajectory_inverse_dynamics(build_fourbar(), motion(*crank_law()[:1], T, crank_law()[1]))
    R = forces.states.redundant_rows
    assert R is not None and R.shape == (T.size, 3, 1)
    np.testing.assert_allclose(np.abs(R[:, :, 0]), np.tile([0.0, 1.0, 0.0], (T.size, 1)), atol=1e-12)
    assert np.max(forces.states.closure_defect) <= 1e-14  # exactly planar: nothing left


def test_a_loop_planar_only_to_its_datas_rounding_closes_on_its_other_rows_with_the_planar_forces():
    """The rocker's axis tilted by 5e-8 rad (Cassie's right plantar loop is planar to 5.6e-8 rad): no
    configuration meets all three rows near the motion, so the closure is met on the two in-plane rows
    to Newton's precision, the out-of-plane gap (of order tilt x size = 5e-8 x 0.4 m) is reported as the
    data's defect, and the crank torque is the planar four-bar's to the tilt's order (5e-8 relative)."""
    planar = trajectory_inverse_dynamics(build_fourbar(), motion(*crank_law()[:1], T, crank_law()[1]))
    chain = load_closed_chain(fourbar(tilt=5e-8))
    names, law = crank_law()
    tilted = trajectory_inverse_dynamics(chain, motion(names, T, law))
    st = tilted.states
    assert np.max(st.closure_residual[:, 0]) <= 1e-12
    assert 1e-11 < np.max(st.closure_defect[:, 0]) <= 1e-7
    assert tilted.is_valid()
    scale = np.max(np.abs(planar.u))
    np.testing.assert_allclose(tilted.u, planar.u, atol=1e-6 * scale)


def straight_fourbar(coupler: float | None = None, rocker: float | None = None) -> str:
    """The library's four-bar written with every link along the ground line at zero (every joint angle 0):
    the loop is open there (C on the coupler at x = a + b, on the rocker at x = d + c); ``coupler`` and
    ``rocker`` replace those links' lengths [m]."""
    w = UrdfWriter("straight_fourbar")
    w.link("ground")
    b = P.coupler.length if coupler is None else coupler
    c = P.rocker.length if rocker is None else rocker
    for name, link, length in (
        ("crank_link", P.crank, P.crank.length),
        ("coupler_link", P.coupler, b),
        ("rocker_link", P.rocker, c),
    ):
        w.link(name, mass=link.mass, com=(link.r, 0, 0), inertia=bar_inertia(link.mass, length, P.width, link.I))
    w.joint("crank", "revolute", "ground", "crank_link", (0, 0, 0), None, AXIS)
    w.joint("coupler", "revolute", "crank_link", "coupler_link", (P.crank.length, 0, 0), None, AXIS)
    w.joint("rocker", "revolute", "ground", "rocker_link", (P.ground, 0, 0), None, AXIS)
    w.loop_joint("C", "spherical", "coupler_link", (b, 0, 0), "rocker_link", (c, 0, 0))
    w.transmission("crank")
    return w.text()


def test_a_fourbar_whose_file_pose_is_open_is_refused_unless_assembled():
    with pytest.raises(ModelError, match=r"apart at the reference configuration"):
        load_closed_chain(straight_fourbar())
    load_closed_chain(straight_fourbar(), assemble=True)


def test_a_fourbar_assembled_from_its_open_file_pose_gives_the_textbook_crank_torque():
    """Self-assembly at the first sample (Levenberg-Marquardt, then Newton) lands on one of the two
    assembly modes; on it the crank torque is Norton's energy-method torque (fourbar_reference, numpy
    only) to round-off (1e-8 N m, as the library's four-bar)."""
    import fourbar_reference as ref

    chain = load_closed_chain(straight_fourbar(), assemble=True)
    t = np.linspace(0.0, 1.0, 201)
    law = periodic_law(["crank"], [0.6], omega=2 * math.pi, offset=[math.pi / 3])
    forces = trajectory_inverse_dynamics(chain, motion(["crank"], t, law))
    assert forces.is_valid() and not forces.singularities
    st = forces.states
    fb = ref.FourBar(
        P.crank.length,
        P.coupler.length,
        P.rocker.length,
        P.ground,
        (P.crank.mass, P.coupler.mass, P.rocker.mass),
        (P.crank.r, P.coupler.r, P.rocker.r),
        (P.crank.I, P.coupler.I, P.rocker.I),
    )
    # every frame is the ground's at zero and the axes are the library's: a joint angle is its link's planar angle
    theta2, theta4 = st.x[:, chain.v_index("crank")], st.x[:, chain.v_index("rocker")]
    sigma = next(
        s
        for s in (1, -1)
        if abs(math.remainder(float(ref.positions(fb, theta2[:1], s)[1][0] - theta4[0]), 2 * math.pi)) < 1e-9
    )
    T2 = ref.crank_torque(fb, theta2, st.v[:, 0], st.a[:, 0], sigma, (0.0, -P.g))
    assert np.max(np.abs(T2)) > 0.1  # a real load (0.37-0.6 N m)
    np.testing.assert_allclose(forces.u[:, 0], T2, atol=1e-8)


def test_a_loop_that_cannot_close_names_the_loop_and_its_gap():
    """Crank and coupler reach 0.07-0.17 m from the crank's pivot, the rocker's end lies 0.39-0.41 m from it:
    no configuration closes C."""
    chain = load_closed_chain(straight_fourbar(coupler=0.05, rocker=0.01), assemble=True)
    with pytest.raises(ClosureError, match=r"loop 'C' is \d\.\d+e-\d+ m open"):
        trajectory_inverse_dynamics(chain, motion(*crank_law()[:1], T, crank_law()[1]))


def _closed_chain_cli(urdf_text: str, tmp_path, *extra: str) -> dict:
    from pus3sp.cli import main

    tmp_path.mkdir(parents=True, exist_ok=True)
    urdf = tmp_path / "m.urdf"
    urdf.write_text(urdf_text, encoding="utf-8")
    t = np.linspace(0.0, 0.5, 26)
    q, v, a = periodic_law(["crank"], [0.3], omega=2 * math.pi, offset=[math.pi / 3])(t)
    rows = ["t_s,q_crank,v_crank,a_crank"] + [
        ",".join(repr(float(c)) for c in (t[k], q[k, 0], v[k, 0], a[k, 0])) for k in range(t.size)
    ]
    (tmp_path / "m.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    out = tmp_path / "out"
    args = ["closed-chain", "--model", str(urdf), "--motion", str(tmp_path / "m.csv"), "--out", str(out), *extra]
    assert main(args) == 0
    import json

    return json.loads((out / "summary.json").read_text(encoding="utf-8"))


def test_the_command_assembles_an_open_file_and_reports_the_mode_it_took(tmp_path):
    summary = _closed_chain_cli(straight_fourbar(), tmp_path)
    assembly = summary["assembly"]
    # at the file's pose C on the coupler is at a + b = 0.54 m, on the rocker at d + c = 0.70 m: 0.16 m apart
    assert assembly["file_pose_gap_m"] == pytest.approx(0.16, abs=1e-12)
    assert assembly["start"] == "the file's pose" and set(assembly["first_sample_joints"]) == {
        "crank",
        "coupler",
        "rocker",
    }
    assert summary["valid"] is True


def test_initial_joint_values_choose_the_other_assembly_mode(tmp_path):
    """The two modes of the four-bar at the first crank angle (Norton's two roots): started near the one the
    file's pose does not reach, the run takes it."""
    import fourbar_reference as ref

    first = _closed_chain_cli(straight_fourbar(), tmp_path / "a")["assembly"]["first_sample_joints"]
    fb = ref.FourBar(P.crank.length, P.coupler.length, P.rocker.length, P.ground, (1, 1, 1), (0, 0, 0), (0, 0, 0))
    theta2 = np.array([math.pi / 3])
    modes = {s: ref.positions(fb, theta2, s) for s in (1, -1)}
    taken = min(modes, key=lambda s: abs(math.remainder(float(modes[s][1][0]) - first["rocker"], 2 * math.pi)))
    t3, t4 = (float(x[0]) for x in modes[-taken])
    initial = tmp_path / "initial.csv"
    # the coupler's joint angle is its planar angle relative to the crank's
    initial.write_text(f"q_coupler,q_rocker\n{t3 - math.pi / 3 + 0.05!r},{t4 + 0.05!r}\n", encoding="utf-8")
    second = _closed_chain_cli(straight_fourbar(), tmp_path / "b", "--initial", str(initial))["assembly"]
    assert abs(math.remainder(second["first_sample_joints"]["rocker"] - t4, 2 * math.pi)) < 1e-9
    assert second["start"] == str(initial)


def test_a_skew_undetermined_direction_is_named_once_and_the_other_components_are_written():
    """The four-bar on a turntable turned 0.7 rad: its plane's normal, the cut force no motion determines, is
    skew to the world axes. Every world component of the cut force is written (the minimum-norm force, with
    no component along the normal) and the normal is named, instead of three empty components."""
    chain = load_closed_chain(fourbar(turntable=True, actuated=("yaw", "crank")))
    law = periodic_law(("yaw", "crank"), [0.2, 0.5], omega=2 * math.pi, offset=[0.7, 0.0])
    forces = trajectory_inverse_dynamics(chain, motion(("yaw", "crank"), T, law))
    assert forces.undetermined == () and np.all(np.isfinite(forces.lam))
    ((d,),) = [[d for d in forces.undetermined_directions if d.loop == "C"]]
    yaw = float(forces.states.x[0, chain.v_index("yaw")])
    normal = np.array([-math.sin(yaw), math.cos(yaw), 0.0])  # the plane's normal, y turned by the yaw
    assert abs(abs(float(d.direction @ normal)) - 1.0) <= 1e-12
    assert abs(float(forces.lam[0, :3] @ normal)) <= 1e-9 * np.max(np.abs(forces.lam[0]))
    assert forces.is_valid()


def test_an_axis_aligned_undetermined_direction_still_empties_its_component_and_is_named():
    forces = trajectory_inverse_dynamics(build_fourbar(), motion(*crank_law()[:1], T, crank_law()[1]))
    assert forces.undetermined == ("C.fy",)
    ((d,),) = [[d for d in forces.undetermined_directions if d.loop == "C"]]
    np.testing.assert_allclose(np.abs(d.direction), [0.0, 1.0, 0.0], atol=1e-12)


def test_a_urdf_dampers_force_is_added_to_the_crank_torque_it_acts_on():
    """<dynamics damping="0.3"/> on the crank: the actuator must also overcome -c v, so its torque grows by
    exactly 0.3 N m s/rad times the crank's rate, the rest unchanged."""
    from pus3sp.closedchain.passive import passive_elements, passive_forces
    from pus3sp.library import fourbar_urdf

    text = fourbar_urdf(P)
    damped = text.replace(
        '<joint name="crank" type="revolute">',
        '<joint name="crank" type="revolute">\n    <dynamics damping="0.3" friction="0"/>',
        1,
    )
    assert damped != text
    chain = load_closed_chain(damped)
    assert passive_elements(chain).applied == ("crank",)
    names, law = crank_law()
    plain = trajectory_inverse_dynamics(load_closed_chain(text), motion(names, T, law))
    with_damper = trajectory_inverse_dynamics(
        chain, motion(names, T, law), tau_known=lambda st: passive_forces(chain, st)
    )
    np.testing.assert_allclose(with_damper.u[:, 0] - plain.u[:, 0], 0.3 * with_damper.states.v[:, 0], atol=1e-12)


def test_the_command_applies_the_files_passive_elements_unless_told_not_to(tmp_path):
    from pus3sp.library import fourbar_urdf

    text = fourbar_urdf(P).replace(
        '<joint name="crank" type="revolute">',
        '<joint name="crank" type="revolute">\n    <dynamics damping="0.3" friction="0"/>',
        1,
    )
    with_passive = _closed_chain_cli(text, tmp_path / "a")
    without = _closed_chain_cli(text, tmp_path / "b", "--no-passive")
    assert with_passive["passive"] == {"applied": ["crank"], "not_applied": [], "off": False}
    assert without["passive"]["off"] is True
    import csv

    with open(tmp_path / "a" / "out" / "inverse_dynamics.csv", encoding="utf-8") as fh:
        header = next(csv.reader(fh))
    assert "tau_passive_crank" in header


def test_a_load_at_a_point_in_link_axes_changes_the_crank_torque_as_virtual_work_says():
    """3 N along the coupler's own x and -2 N along its z, 0.1 m along it, and a 0.2 N m torque about its own
    axis: the crank torque changes by du with du q' + F . p' + T . w = 0, the point's velocity p' by a
    central difference of its position and the torque's axis from Pinocchio's forward kinematics."""
    import pinocchio as pin

    from pus3sp.closedchain.loads import LinkLoad

    chain = build_fourbar()
    names, law = crank_law()
    t = np.linspace(0.05, 0.95, 19)
    load = LinkLoad("coupler_link", point=(0.1, 0.0, 0.0), force=(3.0, 0.0, -2.0), torque=(0.0, -0.2, 0.0), axes="link")
    plain = trajectory_inverse_dynamics(chain, motion(names, t, law))
    loaded = trajectory_inverse_dynamics(chain, motion(names, t, law), loads=[load])
    model, data = chain.model, chain.model.createData()
    fid = model.getFrameId("coupler_link")

    def placements(times):
        out = []
        for q in complete_states(chain, motion(names, times, law)).q:
            pin.framesForwardKinematics(model, data, q)
            out.append(data.oMf[fid].copy())
        return out

    h = 1e-5
    now, ahead, behind = placements(t), placements(t + h), placements(t - h)
    power = []
    for M, Ma, Mb in zip(now, ahead, behind):
        p_dot = (Ma.act(np.array(load.point)) - Mb.act(np.array(load.point))) / (2 * h)
        w = pin.log3(Ma.rotation @ Mb.rotation.T) / (2 * h)  # the link's angular velocity, world axes
        power.append(M.rotation @ np.array(load.force) @ p_dot + M.rotation @ np.array(load.torque) @ w)
    du = loaded.u[:, 0] - plain.u[:, 0]
    assert np.max(np.abs(du)) > 0.1
    # central differences err by h^2 |p'''| / 6 ~ 1e-10: the powers agree to ~1e-9 W
    np.testing.assert_allclose(du * law(t)[1][:, 0] + np.array(power), 0.0, atol=1e-8)


def test_the_command_reads_loads_from_toml_as_the_python_api_takes_them(tmp_path):
    from pus3sp.closedchain.loads import LinkLoad
    from pus3sp.library import fourbar_urdf

    toml = tmp_path / "loads.toml"
    toml.write_text(
        '[[load]]\nlink = "rocker_link"\npoint = [0.15, 0.0, 0.0]\nforce = [0.0, 0.0, -5.0]\n', encoding="utf-8"
    )
    summary = _closed_chain_cli(fourbar_urdf(P), tmp_path / "a", "--loads", str(toml))
    assert summary["loads"] == [
        {
            "link": "rocker_link",
            "point_m": [0.15, 0.0, 0.0],
            "frame": "world",
            "force_N": [0.0, 0.0, -5.0],
            "torque_Nm": [0.0, 0.0, 0.0],
        }
    ]
    import csv

    with open(tmp_path / "a" / "out" / "inverse_dynamics.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["t_s"]) for r in rows])
    q, v, a = periodic_law(["crank"], [0.3], omega=2 * math.pi, offset=[math.pi / 3])(t)
    py = trajectory_inverse_dynamics(
        build_fourbar(),
        JointMotion.from_samples(("crank",), t, q, v, a),
        loads=[LinkLoad("rocker_link", point=(0.15, 0.0, 0.0), force=(0.0, 0.0, -5.0))],
    )
    np.testing.assert_allclose([float(r["tau_crank"]) for r in rows], py.u[:, 0], atol=1e-12)


def test_a_loads_file_with_an_unknown_key_is_refused_naming_it(tmp_path):
    from pus3sp.closedchain.loads import read_loads
    from pus3sp.errors import InputError

    toml = tmp_path / "bad.toml"
    toml.write_text('[[load]]\nlink = "rocker_link"\nforse = [1, 0, 0]\n', encoding="utf-8")
    with pytest.raises(InputError, match=r"\[\[load\]\] number 1: unknown key\(s\) \['forse'\]"):
        read_loads(toml)


def _crank_file(tmp_path, rate_factor: float) -> tuple:
    """A crank rising 0.3 rad/s over 1 s, its v column the true rate times rate_factor, a = 0."""
    from pus3sp.library import fourbar_urdf

    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "m.urdf").write_text(fourbar_urdf(P), encoding="utf-8")
    t = np.linspace(0.0, 1.0, 21)
    rows = ["t_s,q_crank,v_crank,a_crank"] + [f"{x!r},{0.3 * x!r},{0.3 * rate_factor!r},0.0" for x in t.tolist()]
    (tmp_path / "m.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    return tmp_path / "m.urdf", tmp_path / "m.csv"


def test_rates_that_contradict_the_positions_are_refused_naming_the_column_and_line(tmp_path, capsys):
    from pus3sp.cli import main

    urdf, csv_path = _crank_file(tmp_path, 0.0)
    code = main(["closed-chain", "--model", str(urdf), "--motion", str(csv_path), "--out", str(tmp_path / "o")])
    assert code == 2
    err = capsys.readouterr().err
    assert re.search(r"line \d+: v_crank is 0\.0 where q_crank moves at 0\.3 ", err) and "a unit or sign error?" in err


def test_rates_in_degrees_per_second_are_refused(tmp_path, capsys):
    from pus3sp.cli import main

    urdf, csv_path = _crank_file(tmp_path, math.degrees(1.0))
    assert main(["closed-chain", "--model", str(urdf), "--motion", str(csv_path), "--out", str(tmp_path / "o")]) == 2
    assert "v_crank is 17.18" in capsys.readouterr().err


def test_static_takes_every_row_as_a_static_pose(tmp_path):
    from pus3sp.cli import main

    urdf, csv_path = _crank_file(tmp_path, 0.0)
    out = tmp_path / "o"
    assert main(["closed-chain", "--model", str(urdf), "--motion", str(csv_path), "--out", str(out), "--static"]) == 0
    import csv

    with open(out / "inverse_dynamics.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    # a static pose's torque holds the weight only: the same at every row whatever the file's rates say
    static = trajectory_inverse_dynamics(
        build_fourbar(), JointMotion.from_samples(("crank",), [0.0], [[0.3]], [[0.0]], [[0.0]])
    )
    assert float(rows[-1]["tau_crank"]) == pytest.approx(float(static.u[0, 0]), abs=1e-12)


def test_the_summary_sizes_every_actuator_with_the_tables_peak_and_its_work(tmp_path):
    """The sizing peak is the table's largest |tau|, and the net work is the trapezoidal integral of the power
    tau q' (computed here from the table's own columns)."""
    import csv

    from pus3sp.library import fourbar_urdf

    summary = _closed_chain_cli(fourbar_urdf(P), tmp_path / "a")
    with open(tmp_path / "a" / "out" / "inverse_dynamics.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    tau = np.array([float(r["tau_crank"]) for r in rows])
    t = np.array([float(r["t_s"]) for r in rows])
    sizing = summary["sizing"]["crank"]["all"]
    assert sizing["peak_abs_Nm"] == float(np.max(np.abs(tau)))
    assert sizing["t_peak_s"] == float(t[np.argmax(np.abs(tau))])
    rate = periodic_law(["crank"], [0.3], omega=2 * math.pi, offset=[math.pi / 3])(t)[1][:, 0]
    power = tau * rate
    np.testing.assert_allclose(sizing["net_work_J"], np.trapezoid(power, t), rtol=1e-9, atol=1e-12)
    assert sizing["positive_work_J"] >= max(sizing["net_work_J"], 0.0)
