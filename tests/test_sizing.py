"""Actuator sizing: the slider rates and powers in the table, and the work in summary.json, checked
against finite differences and an energy balance written without the package's force solve."""

from __future__ import annotations

import numpy as np
import pytest

import pus3sp
from pus3sp.dynamics.kinematics import leg_kinematics, platform_kinematics
from pus3sp.studies.sizing import actuator_sizing, slider_rates

WINDOW = (0.05, 0.6)  # configuration 1, far from the singular instants (0, 0.7295 s)
DT = 1e-4


@pytest.fixture(scope="module")
def window():
    mech = pus3sp.build_mechanism()
    law = pus3sp.CaseStudyLaw(pus3sp.CaseStudy(), mech.params)
    t = np.round(np.arange(WINDOW[0], WINDOW[1] + DT / 2, DT), 12)
    forces = pus3sp.inverse_dynamics(mech, law, t, engine="fast")
    return mech, law.sample(t), forces


def test_slider_velocities_and_accelerations_are_the_time_derivatives_of_their_positions(window):
    """Central differences of p (error ~ h^2 p''' / 6 ~ 1e-8 m/s at h = 1e-4 s) against p' and p''."""
    mech, motion, forces = window
    dp, ddp = slider_rates(mech, motion)
    h = DT
    np.testing.assert_allclose((forces.p[2:] - forces.p[:-2]) / (2 * h), dp[1:-1], atol=1e-6)
    np.testing.assert_allclose((dp[2:] - dp[:-2]) / (2 * h), ddp[1:-1], atol=1e-5)


@pytest.mark.parametrize("engine", ["reference", "fast"])
def test_both_engines_carry_the_slider_rates_the_motion_gives(window, engine):
    """The rates each engine computed on its way (the table reads them) are those of the leg kinematics
    of the motion, to round-off (1e-12 m/s against rates of ~0.1 m/s)."""
    mech, motion, _ = window
    forces = pus3sp.inverse_dynamics(
        mech, pus3sp.CaseStudyLaw(pus3sp.CaseStudy(), mech.params), motion.t, engine=engine
    )
    dp, ddp = slider_rates(mech, motion)
    np.testing.assert_allclose(forces.dp, dp, rtol=0, atol=1e-12)
    np.testing.assert_allclose(forces.ddp, ddp, rtol=0, atol=1e-10)
    assert slider_rates(mech, motion, forces)[0] is forces.dp


def test_actuator_work_equals_the_change_of_energy_in_a_locked_window(window):
    """Configuration 1 (d' = 0, no external force): sum_i int Fd_i p_i' dt = Delta(T + V) of the platform
    and the sliders, T and V written in closed form. The trapezoidal rule's error over 0.55 s at
    dt = 1e-4 s is ~ T dt^2 max|P''| / 12 ~ 1e-7 J for |P''| ~ 1e3 W/s^2; the bound 1e-5 J leaves room."""
    mech, motion, forces = window
    dp, _ = slider_rates(mech, motion)
    sizing = actuator_sizing(forces, dp, mech.params.F_pre)
    work = sum(sizing[f"Fd{i}"]["all"]["net_work_J"] for i in (1, 2, 3))
    p = mech.params
    pk = platform_kinematics(motion, p)
    legs = leg_kinematics(mech, pk, motion.t)
    I_O = pk.R @ p.inertia_matrix @ np.transpose(pk.R, (0, 2, 1))
    E = (
        0.5 * p.m * np.sum(pk.dQ**2, axis=1)
        + 0.5 * np.einsum("ni,nij,nj->n", pk.omega, I_O, pk.omega)
        + 0.5 * p.m_d * np.sum(legs.dp**2, axis=1)
        + p.m * p.g * pk.Q[:, 2]
        + p.m_d * p.g * np.sum(legs.p, axis=1)
    )
    assert work == pytest.approx(E[-1] - E[0], abs=1e-5)
    assert all(sizing[f"Fd{i}"]["all"]["positive_work_J"] >= sizing[f"Fd{i}"]["all"]["net_work_J"] for i in (1, 2, 3))


def test_the_table_has_the_rates_and_powers_after_the_original_columns(tmp_path):
    import csv

    from pus3sp import cli

    assert cli.main(["case-study", "--dt", "0.05", "--out", str(tmp_path / "o")]) == 0
    with open(tmp_path / "o" / "case_study.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0])
    assert header[:29][-1] == "loop_residual_m"  # today's columns first, unchanged
    assert header[29:] == [
        *(f"pdot{i}_m_s" for i in (1, 2, 3)),
        *(f"pddot{i}_m_s2" for i in (1, 2, 3)),
        *(f"P{i}_W" for i in (1, 2, 3)),
    ]
    for r in rows:
        if r["Fd1_N"]:
            assert float(r["P1_W"]) == pytest.approx(float(r["Fd1_N"]) * float(r["pdot1_m_s"]), rel=1e-12, abs=1e-12)


def test_the_summary_sizing_says_how_far_each_peak_is_from_a_parallel_singularity(tmp_path):
    import json

    from pus3sp import cli

    assert cli.main(["case-study", "--dt", "0.01", "--out", str(tmp_path / "o")]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())["sizing"]
    every, calm = s["Fd1"]["all"], s["Fd1"]["well_conditioned"]
    assert every["peak_abs_N"] >= calm["peak_abs_N"]
    assert every["time_to_nearest_parallel_instant_s"] < 0.02  # the overall peak sits next to a pole
    assert calm["time_to_nearest_parallel_instant_s"] > every["time_to_nearest_parallel_instant_s"]
    assert s["lock"]["well_conditioned"]["min_lock_margin_N"] < 0  # the known unlock next to the poles
