"""The workspace map agrees with the inverse dynamics: the motion's parallel instants lie on its singular
surface, its static forces and lock margin equal a static inverse-dynamics call, its reach agrees with the
leg inverse kinematics, and its file reads without pus3sp."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pus3sp
from pus3sp import cli
from pus3sp.dynamics.kinematics import leg_kinematics, platform_kinematics
from pus3sp.errors import UnreachablePoseError
from pus3sp.motion.euler import rotation_zyz
from pus3sp.motion.samples import PlatformMotion
from pus3sp.studies.workspace import WorkspaceGrid, evaluate_poses, orientation_angles, workspace_map


@pytest.fixture(scope="module")
def mech():
    return pus3sp.build_mechanism()


@pytest.fixture(scope="module")
def poses(mech):
    """Random poses: azimuth, tilt, torsion [rad] (tilt up to 0.7 rad, torsion +-0.8 rad)."""
    rng = np.random.default_rng(7)
    n = 300
    return rng.uniform(0, 2 * np.pi, n), rng.uniform(0.0, 0.7, n), rng.uniform(-0.8, 0.8, n)


def test_the_orientation_angles_invert_the_parameterisation(poses):
    az, tilt, tor = poses
    R = rotation_zyz(np.stack([az, tilt, tor - az], axis=1))
    back = orientation_angles(R)
    np.testing.assert_allclose(back[:, 1], tilt, atol=1e-12)
    np.testing.assert_allclose(np.mod(back[:, 0] - az + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)
    np.testing.assert_allclose(np.mod(back[:, 2] - tor + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)


def test_the_case_studys_parallel_instants_lie_on_the_maps_singular_surface(mech):
    """The engines locate the instants to 1e-12 s; the normalised det there is ~ its rate (< 10/s) times that,
    while 1 ms away it is ~1e-3: the measure vanishes at the instants and changes sign through them."""
    law = pus3sp.CaseStudyLaw(pus3sp.CaseStudy(), mech.params)
    instants = [s.t_s for s in pus3sp.inverse_dynamics(mech, law, engine="fast").singularities if s.kind == "parallel"]
    assert len(instants) == 4
    for t_s in instants:
        t = np.array([t_s - 1e-3, t_s, t_s + 1e-3])
        mo = law(t)
        ang = orientation_angles(platform_kinematics(mo, mech.params).R)
        s = evaluate_poses(mech, ang[:, 0], ang[:, 1], ang[:, 2], mo.d, mo.config)["singularity"]
        assert abs(s[1]) < 1e-9 and s[0] * s[2] < 0 and min(abs(s[0]), abs(s[2])) > 1e-5


def test_static_forces_and_lock_margin_equal_a_static_inverse_dynamics_call(mech, poses):
    """At rest (zero rates) the map's Fd and F_pre - Fw are the reference engine's forces for that pose."""
    az, tilt, tor = (x[:40] for x in poses)
    n = az.size
    d = np.full(n, mech.params.d0)
    values = evaluate_poses(mech, az, tilt, tor, d, np.ones(n, dtype=int))
    ok = values["reachable"] & (values["cond"] < 1e6)
    assert ok.sum() > 20
    phi = np.stack([az, tilt, tor - az], axis=1)[ok]
    m = ok.sum()
    still = PlatformMotion(
        np.arange(m, dtype=float),
        phi,
        np.zeros((m, 3)),
        np.zeros((m, 3)),
        d[ok],
        np.zeros(m),
        np.zeros(m),
        np.ones(m, dtype=int),
    )
    ft = pus3sp.inverse_dynamics(mech, still, engine="reference")
    np.testing.assert_allclose(values["Fd_static_N"][ok], ft.Fd, atol=1e-9)
    np.testing.assert_allclose(values["lock_margin_N"][ok], mech.params.F_pre - ft.F4_Q[:, 2], atol=1e-9)


def test_reach_agrees_with_the_leg_inverse_kinematics_and_names_the_limiting_leg(poses):
    """A design with short rods, so that part of the grid is out of reach."""
    mech = pus3sp.build_mechanism(pus3sp.MechanismParams(l1=0.12, a=0.2, b=0.25))
    az, tilt, tor = poses
    n = az.size
    d = np.full(n, mech.params.d0)
    values = evaluate_poses(mech, az, tilt, tor, d, np.ones(n, dtype=int))
    assert 0 < values["reachable"].sum() < n
    for k in range(n):
        mo = PlatformMotion(
            np.array([0.0]),
            np.array([[az[k], tilt[k], tor[k] - az[k]]]),
            np.zeros((1, 3)),
            np.zeros((1, 3)),
            d[k : k + 1],
            np.zeros(1),
            np.zeros(1),
            np.ones(1, dtype=int),
        )
        try:
            leg_kinematics(mech, platform_kinematics(mo, mech.params), mo.t)
            assert values["reachable"][k] and values["limiting_leg"][k] == 0
        except UnreachablePoseError as exc:
            assert not values["reachable"][k] and values["limiting_leg"][k] == exc.leg


def test_the_map_is_the_pointwise_evaluation_on_its_grid(mech):
    grid = WorkspaceGrid.regular(mech, 6, n_d=1)
    ws = workspace_map(mech, grid, chunk=37)  # a chunk size that does not divide the grid
    j, a, ti, to = 1, 2, 3, 4
    one = evaluate_poses(
        mech, grid.azimuth_rad[[a]], grid.tilt_rad[[ti]], grid.torsion_rad[[to]], grid.d_m[[j]], grid.config[[j]]
    )
    for name, v in one.items():
        np.testing.assert_array_equal(ws.fields[name][j, a, ti, to], v[0])


def test_the_command_writes_a_map_that_reads_with_numpy_alone(tmp_path):
    out = tmp_path / "ws"
    assert cli.main(["workspace", "--resolution", "8", "--d-values", "1", "--out", str(out)]) == 0
    data = np.load(out / "workspace.npz")
    schema = json.loads((out / "workspace_schema.json").read_text())
    for name, meta in schema["fields"].items():
        assert list(data[name].shape) == meta["shape"]
    assert data["reachable"].shape == (2, 8, 8, 8) and list(data["config"]) == [1, 2]
    summary = json.loads((out / "summary.json").read_text())
    crossings = summary["motion"]["parallel_crossings"]
    assert [c["config"] for c in crossings] == [1, 1, 2, 2]
    assert all(abs(c["singularity"]) < 1e-9 for c in crossings)
    for png in ("workspace_singular_config1.png", "workspace_singular_config2.png", "workspace_lock_margin.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_grid_of_one_point_is_refused(tmp_path, capsys):
    assert cli.main(["workspace", "--resolution", "1", "--out", str(tmp_path / "o")]) == 2
    assert "--resolution 1" in capsys.readouterr().err
