"""Revolute and prismatic cuts (``<loop_joint type="revolute|prismatic">`` with ``<axis>``): 5 rows each.

Checked against what shares nothing with their rows: finite differences of the residuals (the Jacobian is
their exact derivative, the drift the derivative of J along the motion), the spherical cut of the same
four-bar and the textbook formula (the crank torque, and the in-plane pin force), and a slider-crank whose
slider is held on the ground by a prismatic cut against the crank torque by virtual work in numpy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import fourbar_reference as ref
from closedchain_reference import motion, periodic_law
from pus3sp.closedchain.cuts import cut_drift, cut_kinematics
from pus3sp.closedchain.forces import trajectory_inverse_dynamics
from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.closedchain.layout import to_q
from pus3sp.closedchain.workspace import chain_layout, position_pass, velocity_pass
from pus3sp.errors import URDFError
from pus3sp.library import FourBarParams
from pus3sp.library.planar import fourbar_urdf

EPS = np.finfo(float).eps


def _link(name: str, mass: float = 1.0, com: float = 0.0) -> str:
    return (
        f'<link name="{name}"><inertial><origin xyz="{com} 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial></link>'
    )


def _joint(name: str, parent: str, child: str, xyz: str, rpy: str, axis: str, kind: str = "revolute") -> str:
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
        '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
    )


def _spatial_chain(kind: str):
    """Two branches of joints with skew axes from the ground to a cut of type ``kind`` with a skew axis and
    turned cut frames: every term of the rows is exercised (the frames need not meet: only derivatives are
    checked, at configurations that do not close)."""
    links = "".join(_link(n) for n in ("ground", "l1", "l2", "l3", "m1", "m2"))
    third = "prismatic" if kind == "revolute" else "revolute"
    joints = "".join(
        [
            _joint("j1", "ground", "l1", "0 0 0.1", "0.1 0.2 0.3", "0 0 1"),
            _joint("j2", "l1", "l2", "0.3 0 0", "0.4 0 -0.2", "1 0 0"),
            _joint("j3", "l2", "l3", "0 0.25 0.1", "0 0.3 0.1", "0.3 1 0", third),
            _joint("k1", "ground", "m1", "0.5 0 0", "-0.2 0.1 0", "0 1 0"),
            _joint("k2", "m1", "m2", "0 0 0.35", "0.3 -0.1 0.5", "1 1 0"),
        ]
    )
    cut = (
        f'<loop_joint name="cut" type="{kind}"><link1 link="l3" xyz="0.1 0.05 -0.02" rpy="0.3 -0.4 0.2"/>'
        '<link2 link="m2" xyz="-0.05 0.12 0.2" rpy="-0.1 0.5 0.7"/><axis xyz="1 2 3"/></loop_joint>'
    )
    return load_closed_chain(f'<robot name="spatial">{links}{joints}{cut}</robot>', tolerance=1e3)


def _kinematics(chain, x):
    L = chain_layout(chain)
    Jw, P = position_pass(chain, L, to_q(L, x))
    return cut_kinematics(L, Jw, P)


@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_the_jacobian_of_a_cut_is_the_derivative_of_its_residual(kind):
    """Central differences of phi (5 rows) against J at configurations that do not close. Truncation is
    h^2 / 6 |phi'''| <= 1e-12 * 1 m (lengths below 1 m, unit vectors), round-off eps |phi| / h <= 3e-10:
    1e-8 is ten times their sum; a missing term (the lever (e x d) of a slider, the turn of link2's axis)
    is of the order of the rows themselves (0.1 or more)."""
    chain = _spatial_chain(kind)
    L = chain_layout(chain)
    assert L.nc == 5
    rng = np.random.default_rng(7)
    x = rng.uniform(-1.0, 1.0, (4, L.nv))
    kin = _kinematics(chain, x)
    assert np.abs(kin.phi).max() > 0.05  # not closed: every term of the exact derivative counts
    h = 1e-6
    fd = np.empty_like(kin.J)
    for i in range(L.nv):
        e = np.zeros(L.nv)
        e[i] = h
        fd[:, :, i] = (_kinematics(chain, x + e).phi - _kinematics(chain, x - e).phi) / (2 * h)
    assert np.abs(fd - kin.J).max() <= 1e-8


@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_the_drift_of_a_cut_is_the_rate_of_its_jacobian_along_the_motion(kind):
    """gamma = (d/dt J) v at zero acceleration: central differences of J along x + t v, times v. The same
    bounds as the Jacobian's (J''' and round-off of J / h): 1e-7 (velocities of norm ~2)."""
    chain = _spatial_chain(kind)
    L = chain_layout(chain)
    rng = np.random.default_rng(11)
    x = rng.uniform(-1.0, 1.0, (3, L.nv))
    v = rng.uniform(-1.0, 1.0, (3, L.nv))
    kin = _kinematics(chain, x)
    dJw, _, _ = velocity_pass(chain, to_q(L, x), v, ())
    gamma = cut_drift(L, kin, dJw, v)
    h = 1e-6
    dJ = (_kinematics(chain, x + h * v).J - _kinematics(chain, x - h * v).J) / (2 * h)
    assert np.abs(np.einsum("mij,mj->mi", dJ, v) - gamma).max() <= 1e-7


def test_a_cut_axis_is_required_and_only_for_revolute_and_prismatic_cuts():
    """A revolute cut without <axis> and a spherical one with it are both refused, naming the loop."""
    text = fourbar_urdf(FourBarParams())
    with pytest.raises(URDFError, match=r"<loop_joint name='C'>: a revolute cut needs <axis"):
        load_closed_chain(text.replace('type="spherical">', 'type="revolute">'))
    with pytest.raises(URDFError, match=r"<loop_joint name='C'>: type='spherical' takes no <axis>"):
        load_closed_chain(text.replace('type="spherical">', 'type="spherical"><axis xyz="0 1 0"/>'))
    with pytest.raises(URDFError, match=r"is not a direction"):
        load_closed_chain(text.replace('type="spherical">', 'type="revolute"><axis xyz="0 0 0"/>'))


# ------------------------------------------------------------------------------------------------
# The four-bar cut by a hinge
# ------------------------------------------------------------------------------------------------

P = FourBarParams()
T = np.arange(0.0, 1.0 + 1e-3 / 2, 2e-3)


@pytest.fixture(scope="module")
def fourbars():
    law = periodic_law(["crank"], [0.6], drift=[2 * math.pi])
    text = fourbar_urdf(P)
    out = {}
    for kind, tag in (("spherical", 'type="spherical">'), ("revolute", 'type="revolute"><axis xyz="0 -1 0"/>')):
        chain = load_closed_chain(text.replace('type="spherical">', tag))
        out[kind] = trajectory_inverse_dynamics(chain, motion(["crank"], T, law))
    return out


def test_a_revolute_cut_gives_the_four_bar_the_crank_torque_of_the_spherical_cut(fourbars):
    """Both solves are exact: they differ by round-off, 100 cond eps max |T| (cond the largest of the two
    force systems'); the hinge's equals the textbook torque to the 1e-8 N m test_library_fourbar holds the
    spherical cut to (the textbook's closed forms carry their own round-off, ~1e-12 N m here)."""
    s, r = fourbars["spherical"], fourbars["revolute"]
    assert s.is_valid() and r.is_valid()
    fb = ref.FourBar(
        P.crank.length,
        P.coupler.length,
        P.rocker.length,
        P.ground,
        (P.crank.mass, P.coupler.mass, P.rocker.mass),
        (P.crank.r, P.coupler.r, P.rocker.r),
        (P.crank.I, P.coupler.I, P.rocker.I),
    )
    t2 = P.crank_angle + s.states.x[:, 0]
    sigma = 1 if P.branch == 1 else -1
    T2 = ref.crank_torque(fb, t2, s.states.v[:, 0], s.states.a[:, 0], sigma, (0.0, -P.g))
    if np.abs(T2 - s.u[:, 0]).max() > 1e-6:  # the other closed-form root is this assembly
        T2 = ref.crank_torque(fb, t2, s.states.v[:, 0], s.states.a[:, 0], -sigma, (0.0, -P.g))
    bound = 100 * max(s.cond.max(), r.cond.max()) * EPS * np.abs(T2).max()
    assert np.abs(T2).max() > 1.0
    assert np.abs(r.u[:, 0] - s.u[:, 0]).max() <= bound
    assert np.abs(r.u[:, 0] - T2).max() <= 1e-8


def test_a_revolute_cut_gives_the_four_bar_the_in_plane_pin_force_of_the_spherical_cut(fourbars):
    """The pin force at C in the plane (x, z) is the same (to 100 cond eps times its size); the hinge's rows
    across the axis are redundant in a planar four-bar of pins (its 5 rows have rank 2 in the plane), so
    the force along the axis and the two moments across it are undetermined: NaN, and listed as such,
    while the moment along the axis is 0: a hinge transmits none."""
    s, r = fourbars["spherical"], fourbars["revolute"]
    ws, wr = s.loop_wrench("C"), r.loop_wrench("C")
    bound = 100 * max(s.cond.max(), r.cond.max()) * EPS * np.nanmax(np.abs(ws))
    assert np.abs(wr[:, [0, 2]] - ws[:, [0, 2]]).max() <= bound
    assert np.all(np.isnan(wr[:, [1, 3, 5]])) and np.all(wr[:, 4] == 0.0)
    assert set(r.undetermined) == {"C.fy", "C.mb", "C.mc"}


# ------------------------------------------------------------------------------------------------
# A slider-crank closed by a prismatic cut
# ------------------------------------------------------------------------------------------------

R_CRANK, L_ROD, THETA0, G = 0.1, 0.3, math.pi / 3, 9.81
M = (0.5, 0.8, 1.2)  # crank, rod, slider [kg]
COM = (0.05, 0.12)  # crank's and rod's centres of mass along them [m]
IYY = 0.02  # every link's moment of inertia about its centre of mass, about the plane's normal [kg m^2]


def _slider_crank_urdf() -> str:
    """Crank (actuated, at the origin), rod, slider in the plane (x, z), every joint about -y (planar angles
    counterclockwise from x toward z); the slider is held on the ground's x axis by a prismatic cut."""
    s0 = -R_CRANK * math.sin(THETA0) / L_ROD
    psi0 = math.atan2(s0, math.sqrt(1 - s0**2))
    xs0 = R_CRANK * math.cos(THETA0) + L_ROD * math.cos(psi0)
    links = _link("ground") + _link("crank", M[0], COM[0]) + _link("rod", M[1], COM[1]) + _link("slider", M[2])
    joints = (
        _joint("crank", "ground", "crank", "0 0 0", f"0 {-THETA0} 0", "0 -1 0")
        + _joint("wrist", "crank", "rod", f"{R_CRANK} 0 0", f"0 {-(psi0 - THETA0)} 0", "0 -1 0")
        + _joint("pin", "rod", "slider", f"{L_ROD} 0 0", f"0 {psi0} 0", "0 -1 0")
    )
    cut = (
        '<loop_joint name="slide" type="prismatic"><link1 link="slider" xyz="0 0 0" rpy="0 0 0"/>'
        f'<link2 link="ground" xyz="{xs0!r} 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/></loop_joint>'
    )
    tr = '<transmission name="t"><joint name="crank"/></transmission>'
    return f'<robot name="slider_crank">{links}{joints}{cut}{tr}</robot>'


def _virtual_work_torque(theta, w, al):
    """The crank torque [N m], and the sum of its terms' sizes, by virtual work:
    T = sum_i m_i (a_Gi - g) . dG_i/dtheta + I alpha_i dphi_i/dtheta over the crank, the rod (angle psi,
    sin psi = -r sin theta / l) and the slider (x_s = r cos theta + l cos psi; it does not turn), with the
    closed-form velocity coefficients and their derivatives."""
    r, rod = R_CRANK, L_ROD
    s, c = np.sin(theta), np.cos(theta)
    sp = -r * s / rod
    cp = np.sqrt(1 - sp**2)
    k = -r * c / (rod * cp)  # dpsi/dtheta
    dk = r * s / (rod * cp) - r * c * sp * k / (rod * cp**2)  # d2psi/dtheta2
    g = np.array([0.0, -G])
    u1, u1p = np.stack([c, s], -1), np.stack([-s, c], -1)
    up, upp = np.stack([cp, sp], -1), np.stack([-sp, cp], -1)
    # centres of mass: dG/dtheta (G1, G2, G3) and d2G/dtheta2
    d1 = [COM[0] * u1p, r * u1p + COM[1] * k[:, None] * upp, None]
    dd1 = [-COM[0] * u1, -r * u1 + COM[1] * (dk[:, None] * upp - (k**2)[:, None] * up), None]
    dxs = -r * s - rod * sp * k
    ddxs = -r * c - rod * (cp * k**2 + sp * dk)
    d1[2] = np.stack([dxs, 0 * dxs], -1)
    dd1[2] = np.stack([ddxs, 0 * dxs], -1)
    terms = []
    for m, d, dd in zip(M, d1, dd1):
        a = dd * (w**2)[:, None] + d * al[:, None]
        terms += [m * np.einsum("ni,ni->n", a, d), -m * np.einsum("i,ni->n", g, d)]
    terms.append(IYY * al)  # the crank
    terms.append(IYY * (k * al + dk * w**2) * k)  # the rod; the slider does not turn
    torque = np.sum(terms, axis=0)
    size = np.sum(np.abs(terms), axis=0)
    return torque, size


def test_a_prismatic_cut_gives_the_slider_crank_the_crank_torque_by_virtual_work():
    """The slider held by a prismatic cut to the ground (5 rows, rank 2 in the plane): the crank torque along
    a full turn equals the virtual-work formula to (100 cond eps + cond |phi| / r) times the sum of the
    formula's terms' sizes (round-off, and the closure residual phi the states are completed to); the slider's force
    across the axis in the plane (z) is determined, the moment about the plane's normal too, and they hold
    the slider in balance."""
    # (the cut's force components are named in its axis frame: pus3sp.closedchain.systems.cut_component_names)
    chain = load_closed_chain(_slider_crank_urdf())
    law = periodic_law(["crank"], [0.5], drift=[2 * math.pi])
    f = trajectory_inverse_dynamics(chain, motion(["crank"], T, law))
    assert f.is_valid() and not f.singularities
    theta = THETA0 + f.states.x[:, 0]
    Tw, size = _virtual_work_torque(theta, f.states.v[:, 0], f.states.a[:, 0])
    assert np.abs(Tw).max() > 0.5
    # round-off of the solve, and the closure's own residual phi (Newton stops at ~1e-13 m): it moves the
    # configuration by up to cond |phi| / r (r = 0.1 m, the shortest link) and the torque by size times that
    closure = f.cond.max() * f.states.closure_residual[:, 0].max() / R_CRANK
    bound = (100 * f.cond.max() * EPS + closure) * size.max()
    assert np.abs(f.u[:, 0] - Tw).max() <= bound
    # the slider's Newton-Euler equations with the hand formula's acceleration: the cut wrench on it (link1, about
    # its point) plus the rod's through the pin joint plus its weight give m3 a; no moment about the plane's
    # normal (the pin and the slider's centre of mass are at its point): 100 cond eps of the forces
    r, rod = R_CRANK, L_ROD
    w, al = f.states.v[:, 0], f.states.a[:, 0]
    sp = -r * np.sin(theta) / rod
    cp = np.sqrt(1 - sp**2)
    k = -r * np.cos(theta) / (rod * cp)
    dk = r * np.sin(theta) / (rod * cp) - r * np.cos(theta) * sp * k / (rod * cp**2)
    ax = (-r * np.sin(theta) - rod * sp * k) * al + (-r * np.cos(theta) - rod * (cp * k**2 + sp * dk)) * w**2
    cut = f.loop_wrench("slide", on="link1")
    pin_ = f.joint_wrench_world["pin"]
    scale = 1.0 + np.abs(cut[:, 2]).max()
    assert np.abs(cut[:, 0] + pin_[:, 0] - M[2] * ax).max() <= 100 * f.cond.max() * EPS * scale
    assert np.abs(cut[:, 2] + pin_[:, 2] - M[2] * G).max() <= 100 * f.cond.max() * EPS * scale
    assert np.abs(cut[:, 4]).max() <= 100 * f.cond.max() * EPS * scale
    # the axis frame of a = x is (x, b = -z, c = y): the force along the plane's normal c and the moments
    # about x and -z are the planar mechanism's redundant rows; fb (the slider's normal force in the plane)
    # and mc (about the plane's normal) are determined
    assert set(f.undetermined) == {"slide.fc", "slide.ma", "slide.mb"}


# ------------------------------------------------------------------------------------------------
# MJCF out
# ------------------------------------------------------------------------------------------------


def test_a_revolute_cut_is_written_to_mjcf_as_two_connects_along_its_axis(tmp_path):
    """MuJoCo has no hinge equality: the cut at C is written as ``connect`` C at the cut point and C_axis
    0.1 m along the axis. MuJoCo loads it with both equalities, and at the reference keyframe each
    connect's two sites coincide, C_axis's 0.1 m from C's along the axis (world -y): placements composed
    in floating point, 1e-12 m."""
    mujoco = pytest.importorskip("mujoco", reason="MuJoCo (the `mujoco` package of the test extra) is not installed")
    from pus3sp.closedchain.formats.mjcf_write import chain_to_mjcf

    text = fourbar_urdf(P).replace('type="spherical">', 'type="revolute"><axis xyz="0 -1 0"/>')
    xml = chain_to_mjcf(load_closed_chain(text))
    assert xml.count("<connect ") == 2 and 'name="C_axis"' in xml
    path = tmp_path / "hinge_cut.xml"
    path.write_text(xml)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "reference"))
    mujoco.mj_forward(m, d)
    site = {
        n: d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, n)]
        for n in ("C_1", "C_2", "C_axis_1", "C_axis_2")
    }
    assert m.neq == 2
    assert np.abs(site["C_1"] - site["C_2"]).max() <= 1e-12
    assert np.abs(site["C_axis_1"] - site["C_axis_2"]).max() <= 1e-12
    assert np.abs(site["C_axis_1"] - site["C_1"] - np.array([0.0, -0.1, 0.0])).max() <= 1e-12


def test_a_prismatic_cut_is_refused_by_the_mjcf_writer_naming_it():
    from pus3sp.closedchain.formats.mjcf_write import chain_to_mjcf
    from pus3sp.errors import ModelError

    with pytest.raises(ModelError, match=r"loop 'slide': a prismatic cut has no MJCF equality"):
        chain_to_mjcf(load_closed_chain(_slider_crank_urdf()))


# ------------------------------------------------------------------------------------------------
# The table
# ------------------------------------------------------------------------------------------------


def test_a_prismatic_cut_has_its_axis_frame_columns_in_the_table_and_its_dictionary(tmp_path):
    """`pus3sp closed-chain` on the slider-crank: the cut's world columns (as a weld's) and, by addition, its
    five transmitted components in its axis frame (a = x, b = -z, c = y), each described with its frame.
    The determined ones agree with the world columns they project (fb = -fz, mc = my: the same
    multipliers through the axis frame, round-off of unit vectors, 1e-12 of the force); the undetermined
    ones (the planar mechanism's redundant rows) are empty cells, listed in the summary."""
    import csv
    import json

    from pus3sp.cli import main

    urdf = tmp_path / "slider_crank.urdf"
    urdf.write_text(_slider_crank_urdf())
    t = np.linspace(0.0, 0.5, 26)
    q, v, a = 0.3 * np.sin(2 * np.pi * t), 0.6 * np.pi * np.cos(2 * np.pi * t), -1.2 * np.pi**2 * np.sin(2 * np.pi * t)
    rows = ["t_s,q_crank,v_crank,a_crank"] + [",".join(repr(float(x)) for x in r) for r in zip(t, q, v, a)]
    (tmp_path / "m.csv").write_text("\n".join(rows) + "\n")
    out = tmp_path / "out"
    assert main(["closed-chain", "--urdf", str(urdf), "--motion", str(tmp_path / "m.csv"), "--out", str(out)]) == 0
    with open(out / "inverse_dynamics.csv", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        cells = list(reader)
    cols = {h: np.array([float(r[i]) if r[i] else np.nan for r in cells]) for i, h in enumerate(header)}
    world = [f"slide_{c}" for c in ("fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm")]
    axial = [f"slide_{c}" for c in ("fb_N", "fc_N", "ma_Nm", "mb_Nm", "mc_Nm")]
    assert [h for h in header if h.startswith("slide_")] == world + axial
    columns = json.loads((out / "inverse_dynamics_columns.json").read_text())
    assert all(columns[c]["frame"] == "axis frame of cut slide" for c in axial)
    assert columns["slide_fb_N"]["unit"] == "N" and "on link2's body from link1's" in columns["slide_fb_N"]["meaning"]
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["undetermined_cut_forces"]) == ["slide_fc_N", "slide_ma_Nm", "slide_mb_Nm"]
    assert np.all(np.isnan(cols["slide_fc_N"])) and np.all(np.isfinite(cols["slide_fb_N"]))
    size = np.abs(cols["slide_fb_N"]).max()
    assert size > 1.0
    assert np.abs(cols["slide_fb_N"] + cols["slide_fz_N"]).max() <= 1e-12 * size
    assert np.abs(cols["slide_mc_Nm"] - cols["slide_my_Nm"]).max() <= 1e-12 * (1.0 + np.abs(cols["slide_my_Nm"]).max())


# ------------------------------------------------------------------------------------------------
# A contact as a cut to the world on a free base
# ------------------------------------------------------------------------------------------------


def test_a_weld_to_the_world_holds_a_free_base_with_the_wrench_of_newtons_law():
    """The four-bar's ground link set free (with_free_base) and welded to the URDF's world link by a cut (a
    foot held on the ground): 9 coordinates, 9 rows of rank 8 (the planar loop's redundant row), so the
    crank alone drives it. Its torque is the fixed four-bar's (to round-off and the closure residual's effect);
    the weld's wrench on
    the ground link is what the world must apply to the whole mechanism: force m (a_G - g), moment about
    the origin dh_G + c x m (a_G - g), from Pinocchio's centre of mass and centroidal momentum rate (not
    the engine), to 100 cond eps of the forces times the mechanism's size."""
    import pinocchio as pin

    from pus3sp.closedchain.base import with_free_base
    from pus3sp.library import build_fourbar

    text = fourbar_urdf(P).replace(
        '<link name="ground"',
        '<link name="world"/><joint name="anchor" type="fixed"><parent link="world"/><child link="ground"/>'
        '<origin xyz="0 0 0" rpy="0 0 0"/></joint><link name="ground"',
        1,
    )
    i = text.index("<transmission")
    foot = (
        '<loop_joint name="foot" type="fixed"><link1 link="ground" xyz="0.2 0 0" rpy="0 0 0"/>'
        '<link2 link="world" xyz="0.2 0 0" rpy="0 0 0"/></loop_joint>'
    )
    fixed = build_fourbar(P)
    chain = load_closed_chain(text[:i] + foot + text[i:], gravity=fixed.model.gravity.linear)
    free = with_free_base(chain)
    assert (free.chain.model.nv, free.chain.nc) == (9, 9)
    law = periodic_law(["crank"], [0.6], drift=[2 * math.pi])
    f = trajectory_inverse_dynamics(free.chain, motion(["crank"], T[::5], law))
    ref_fixed = trajectory_inverse_dynamics(fixed, motion(["crank"], T[::5], law))
    assert f.is_valid() and f.undetermined == ("C.fy",)
    # round-off, and each solve's closure residual phi moving its configuration by cond |phi| / (the crank's length)
    phi = max(f.states.closure_residual[:, 0].max(), ref_fixed.states.closure_residual[:, 0].max())
    closure = f.cond.max() * phi / P.crank.length
    assert (
        np.abs(f.u[:, 0] - ref_fixed.u[:, 0]).max() <= (100 * f.cond.max() * EPS + closure) * np.abs(ref_fixed.u).max()
    )
    model = free.chain.model
    data = model.createData()
    mass = sum(model.inertias[j].mass for j in range(1, model.njoints))
    w = f.loop_wrench("foot", on="link1")  # on the ground link from the world, about (0.2, 0, 0)
    moment = w[:, 3:] + np.cross(np.array([0.2, 0.0, 0.0]), w[:, :3])
    st = f.states
    size = 1.0 + np.abs(w[:, :3]).max()
    for n in range(len(st)):
        pin.centerOfMass(model, data, st.q[n], st.v[n], st.a[n])
        pin.computeCentroidalMomentumTimeVariation(model, data, st.q[n], st.v[n], st.a[n])
        force = mass * (data.acom[0] - model.gravity.linear)
        expected = np.asarray(data.dhg.angular) + np.cross(data.com[0], force)
        assert np.abs(w[n, :3] - force).max() <= 100 * f.cond.max() * EPS * size
        assert np.abs(moment[n] - expected).max() <= 100 * f.cond.max() * EPS * size * (
            1.0 + chain_layout(free.chain).scale
        )
