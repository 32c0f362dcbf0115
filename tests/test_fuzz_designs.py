"""Random designs and motions (hypothesis): every draw gives valid, flagged results or a documented error.

For every draw of mechanism geometry and case-study amplitudes:

* either a documented input error (a ParameterError for a design that cannot be built, an
  UnreachablePoseError for a motion a leg cannot follow), never any other exception;
* or both engines return results that pass their own validity check (``ForceTrajectory.is_valid``);
* the two engines flag the same samples and find the same singular instants, at the same times to the
  resolution round-off allows (:func:`_location_resolution`: 1e-9 s at a simple zero of det W, wider at a
  zero of higher order, where det W stays below its round-off level over an interval);
* where both give forces, they agree to the round-off the conditioning allows: both solve the same force
  problem, so their difference is bounded by ~ eps * cond * |x| (eps = 2.2e-16); the bound used is
  1e4 eps cond max(|x|, 1 N), a margin of 1e4 for the accumulated arithmetic of the two paths;
* the batched engine's forces satisfy the power balance sum_i Fd_i p_i' + (F_ext + F_spring) d' = dE/dt,
  with E the kinetic plus gravitational energy of the platform and the sliders written in closed form
  (no Pinocchio, no force solve), to a relative 1e-8 of the largest power term (round-off amplified by
  cond near singularities: samples with cond > 1e6 are left out);
* a motion that holds a singular pose (all amplitudes zero: the platform stays at R = I) is reported as
  ``indeterminate``, never with numbers.

The draws are derandomized (the same examples every run) and bounded (max_examples).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pus3sp
from pus3sp.dynamics.batched import _det_at
from pus3sp.dynamics.kinematics import leg_kinematics, platform_kinematics
from pus3sp.errors import ParameterError, UnreachablePoseError

EPS = np.finfo(float).eps
DT = 0.04

amplitude = st.one_of(st.just(0.0), st.floats(0.0, 0.6))
design = st.fixed_dictionaries(
    {
        "a": st.floats(0.10, 0.35),
        "b": st.floats(0.12, 0.40),
        "l1": st.floats(0.15, 0.60),
        "l0": st.floats(0.35, 0.80),
        "d0": st.floats(0.08, 0.25),
    }
)
motion = st.fixed_dictionaries({"A1": amplitude, "A2": amplitude, "A3": amplitude, "depth": st.floats(0.0, 0.06)})


def _run(geometry: dict, amplitudes: dict) -> tuple[pus3sp.ForceTrajectory, pus3sp.ForceTrajectory, object] | None:
    try:
        params = pus3sp.MechanismParams(**geometry)
        cs = pus3sp.CaseStudy(dt=DT, **amplitudes)
    except ParameterError:
        return None
    mech = pus3sp.build_mechanism(params)
    law = pus3sp.CaseStudyLaw(cs, params)
    try:
        ref = pus3sp.inverse_dynamics(mech, law, engine="reference")
    except UnreachablePoseError:
        with pytest.raises(UnreachablePoseError):
            pus3sp.inverse_dynamics(mech, law, engine="fast")
        return None
    return ref, pus3sp.inverse_dynamics(mech, law, engine="fast"), (mech, law)


def _location_resolution(mech, law, ft, t_s: float) -> float:
    """Half-width [s] of the interval around a located instant t_s on which det W(t) is not above its
    round-off level, so that its sign (and the zero's place) is not determined by the arithmetic.

    A backward error dW of relative size ~eps in the computation of det W perturbs it by
    |det W| tr(W^-1 dW) <= n eps cond |det W| (n = 6); taken at the bracket's samples (the largest of
    the two ends), this is the level (an upper estimate: the spread measured at the triple zero below is
    ~2e-17, a hundredth of it). At a
    simple zero det W leaves it within ~1e-12 s; at a triple zero (det ~ c (t - t0)^3, e.g. a = b and no
    torsion) it stays below it for ~1e-5 s. Measured on offsets 1e-12 .. 1e-3 s, geometric.
    """
    k = int(np.searchsorted(ft.t, t_s))  # t_s lies strictly between the samples k - 1 and k
    assert 0 < k < ft.t.size
    ends = np.array([ft.t[k - 1], ft.t[k]])
    scaled = ft.cond[[k - 1, k]] * np.abs(_det_at(mech, law, ends))
    if not np.any(np.isfinite(scaled)):  # no conditioning known at either end: the bracket is all we know
        return float(ends[1] - ends[0])
    level = 6 * EPS * np.max(scaled[np.isfinite(scaled)])
    h = np.geomspace(1e-12, 1e-3, 181)
    h = h[h < ends[1] - ends[0]]
    det = _det_at(mech, law, np.concatenate([t_s - h, t_s + h])).reshape(2, -1)
    below = np.flatnonzero(np.min(np.abs(det), axis=0) <= level)
    return float(h[below[-1]]) if below.size else 0.0


def _power_residual(mech, law, ft) -> tuple[np.ndarray, np.ndarray]:
    """Relative power-balance residual per sample of the batched engine's forces, and the samples used."""
    p = mech.params
    mo = law.sample()
    pk = platform_kinematics(mo, p)
    legs = leg_kinematics(mech, pk, mo.t)
    I_O = pk.R @ p.inertia_matrix @ np.transpose(pk.R, (0, 2, 1))
    dT = (
        p.m * np.sum(pk.dQ * pk.ddQ, axis=1)
        + np.einsum("ni,nij,nj->n", pk.omega, I_O, pk.alpha)
        + p.m_d * np.sum(legs.dp * legs.ddp, axis=1)
    )
    dV = p.m * p.g * pk.dQ[:, 2] + p.m_d * p.g * np.sum(legs.dp, axis=1)
    terms = np.stack([*(ft.Fd * legs.dp).T, (ft.F_ext + np.where(mo.config == 2, ft.F_spring, 0.0)) * mo.dd], axis=1)
    scale = np.maximum(np.max(np.abs(terms), axis=1), np.abs(dT + dV))
    scale = np.maximum(scale, 1e-6)
    use = ft.determined & (ft.cond < 1e6)
    return np.abs(np.sum(terms, axis=1) - dT - dV) / scale, use


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(design, motion)
def test_random_designs_give_valid_flagged_agreeing_results_or_a_documented_error(geometry, amplitudes):
    run = _run(geometry, amplitudes)
    if run is None:
        return
    ref, fast, (mech, law) = run
    assert ref.is_valid() and fast.is_valid()
    np.testing.assert_array_equal(ref.singular, fast.singular)
    assert [(s.kind, s.config) for s in ref.singularities] == [(s.kind, s.config) for s in fast.singularities]
    for a, b in zip(ref.singularities, fast.singularities):
        if a.t_s in ref.t or b.t_s in ref.t:  # a singular sample (or a held pose's start): a sample time
            assert a.t_s == b.t_s
            continue
        resolution = max(_location_resolution(mech, law, ft, a.t_s) for ft in (ref, fast))
        assert abs(a.t_s - b.t_s) <= 1e-9 + 2 * resolution
    both = ref.determined & fast.determined
    np.testing.assert_array_equal(ref.determined, fast.determined)
    for name in ("Fd", "rod_force", "F4_Q"):
        x, y = getattr(ref, name)[both], getattr(fast, name)[both]
        bound = 1e4 * EPS * ref.cond[both, None] * np.maximum(np.max(np.abs(x), axis=1, keepdims=True), 1.0)
        assert np.all(np.abs(x - y) <= bound), name
    residual, use = _power_residual(mech, law, fast)
    assert np.all(residual[use] <= 1e-8)


@pytest.mark.parametrize("engine", ["reference", "fast"])
def test_a_motion_that_holds_the_singular_home_pose_is_indeterminate_never_a_number(engine):
    params = pus3sp.MechanismParams()
    law = pus3sp.CaseStudyLaw(pus3sp.CaseStudy(A1=0.0, A2=0.0, A3=0.0, dt=DT), params)
    ft = pus3sp.inverse_dynamics(pus3sp.build_mechanism(params), law, engine=engine)
    assert set(ft.singular) == {"indeterminate"}
    assert not np.any(np.isfinite(ft.Fd)) and not np.any(np.isfinite(ft.F4_Q))
    assert [(str(s.kind), s.config, s.t_s) for s in ft.singularities] == [
        ("indeterminate", 1, 0.0),
        ("indeterminate", 2, 2.0),
    ]
    # the direction along which the forces are undetermined: a self-stress of the platform, W n = 0
    assert ft.null_direction is not None
    n = ft.null_direction[10]
    assert np.linalg.norm(n) == pytest.approx(1.0)
    assert ft.is_valid()


def test_an_instant_at_a_triple_zero_of_det_w_is_located_by_both_engines_to_its_round_off_resolution():
    """a = b with tilt only (no torsion): det W ~ 5 (t - 0.5)^3 near t = 0.5 s, below its round-off level
    (~1.7e-14) for ~1.5e-5 s; the engines located it 2.7e-8 s apart (a draw CI found), both within that."""
    run = _run(
        {"a": 0.25, "b": 0.25, "l1": 0.5, "l0": 0.5, "d0": 0.25}, {"A1": 0.0, "A2": 0.5, "A3": 0.0, "depth": 0.0}
    )
    assert run is not None
    ref, fast, (mech, law) = run
    a, b = (next(s for s in ft.singularities if abs(s.t_s - 0.5) < 0.01) for ft in (ref, fast))
    assert a.kind is b.kind is pus3sp.SingularKind.REMOVABLE
    resolution = max(_location_resolution(mech, law, ft, a.t_s) for ft in (ref, fast))
    assert 1e-6 < resolution < 1e-4  # a triple zero: (level / c)^(1/3) = 1.5e-5 s, level 1.7e-14, c 5
    assert abs(a.t_s - 0.5) <= 2 * resolution and abs(b.t_s - 0.5) <= 2 * resolution
    assert abs(a.t_s - b.t_s) <= 1e-9 + 2 * resolution


def test_equal_platform_and_base_radii_give_results_not_a_crash():
    """a = b used to crash the output layer (an infinite cond on a removable sample); now a flagged result."""
    run = _run(
        {"a": 0.2, "b": 0.2, "l1": 0.28, "l0": 0.55, "d0": 0.15},
        {"A1": 0.5235987755982988, "A2": 0.5235987755982988, "A3": 0.39269908169872414, "depth": 0.05},
    )
    assert run is not None
    ref, fast, _ = run
    assert ref.is_valid() and fast.is_valid()


@settings(
    max_examples=8,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(design, motion)
def test_random_designs_through_the_whole_command_give_files_or_exit_2_never_a_traceback(
    tmp_path, geometry, amplitudes
):
    """The output layer (table, summary, figures, report) on whatever a design gives: exit 0 with a complete
    set of files, or a documented input error (exit 2)."""
    import tempfile
    from pathlib import Path

    from pus3sp import cli

    here = Path(tempfile.mkdtemp(dir=tmp_path))  # hypothesis runs every example in the same tmp_path
    cfg = here / "design.toml"
    body = "\n".join(f"{k} = {v!r}" for k, v in geometry.items())
    motion_body = "\n".join(f"{k} = {v!r}" for k, v in amplitudes.items())
    cfg.write_text(f"[mechanism]\n{body}\n[case_study]\n{motion_body}\ndt = {DT}\n")
    out = here / "out"
    code = cli.main(["case-study", "--engine", "fast", "--config", str(cfg), "--out", str(out)])
    assert code in (0, 2)
    if code == 0:
        names = {p.name for p in out.iterdir()}
        assert {"case_study.csv", "case_study_columns.json", "summary.json"} <= names
        import json

        json.loads((out / "summary.json").read_text())  # valid JSON: no NaN
    else:
        assert not out.exists()
