"""``summary.json`` of a case-study run: ranges, singularities, the jumps at the switch, the paper's claims.

Each qualitative claim of the paper's section 3 is checked against the computed numbers and reported
as ``holds: true/false`` with the numbers behind it. Ranges use the regular samples only (the
parallel bands are excluded: there the forces are unbounded).
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np

from pus3sp.dynamics.results import ForceTrajectory
from pus3sp.dynamics.singularities import band_of
from pus3sp.errors import InputError, Pus3spError
from pus3sp.model.slide_law import SlideLaw, classify_inverse_dynamics
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.params import RunConfig
from pus3sp.studies.case_study import CaseStudyResult
from pus3sp.studies.sizing import actuator_sizing, slider_rates
from pus3sp.tolerances import DEFAULT_TOLERANCES as TOL

RANGE_COLUMNS = (
    "Fd1_N",
    "Fd2_N",
    "Fd3_N",
    "f1_N",
    "f2_N",
    "f3_N",
    "Fu_N_Q",
    "Fv_N_Q",
    "Fw_N_Q",
    "F_spring_N",
    "F_ext_N",
)


def _columns(f: ForceTrajectory) -> dict[str, np.ndarray]:
    cols = {f"Fd{k + 1}_N": f.Fd[:, k] for k in range(3)}
    cols.update({f"f{k + 1}_N": f.rod_force[:, k] for k in range(3)})
    cols.update({f"F{a}_N_Q": f.F4_Q[:, k] for k, a in enumerate("uvw")})
    cols["F_spring_N"], cols["F_ext_N"] = f.F_spring, f.F_ext
    return cols


def _intervals(t: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    """[start, end] times of the runs of True in mask."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    return [[_round(t[a]), _round(t[b])] for a, b in zip(starts, ends)]


def _round(x: float) -> float:
    return float(f"{float(x):.12g}")


def _finite(x: Any) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    return a[np.isfinite(a)]


def _max(x: Any) -> float:
    """Largest finite value, NaN when there is none (written as null: not determined)."""
    a = _finite(x)
    return float(np.max(a)) if a.size else float("nan")


def _min(x: Any) -> float:
    a = _finite(x)
    return float(np.min(a)) if a.size else float("nan")


def _ptp(x: Any) -> float:
    return _max(x) - _min(x)


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else float("nan")


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation over the samples where both are finite; NaN with fewer than 3 samples or a
    constant series (no trend to compare)."""
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3 or np.ptp(a[ok]) == 0.0 or np.ptp(b[ok]) == 0.0:
        return float("nan")
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def _holds(verdict: bool, *inputs: float) -> bool | None:
    """The claim's verdict, or None (null) when a number it rests on is not determined."""
    return None if any(not np.isfinite(x) for x in inputs) else bool(verdict)


def _case_study_claims(
    result: CaseStudyResult, regular: np.ndarray, calm: np.ndarray
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The jumps at the switch and the paper's section-3 claims checked on a case-study run."""
    f = result.forces
    p = result.config.mechanism
    cs = result.config.case_study
    if result.at_switch is None:
        raise InputError("the summary needs the forces at the switch: use case_study.with_switch_values")
    left, right = result.at_switch
    lc, rc = _columns(left), _columns(right)
    jumps = {
        name: {"left": _round(lc[name][0]), "right": _round(rc[name][0]), "jump": _round(rc[name][0] - lc[name][0])}
        for name in RANGE_COLUMNS
    }

    c1 = regular & (f.config == 1)
    c2 = regular & (f.config == 2)
    claims = []
    fw1 = f.F4_Q[c1, 2]
    claims.append(
        {
            "claim": "0-2 s: the constraint force along w stays below F_pre, "
            "so the slide stays locked (configuration 1)",
            "holds": _holds(_max(fw1) < p.F_pre, _max(fw1)),
            "numbers": {
                "Fw_max_N": _round(_max(fw1)),
                "Fw_min_N": _round(_min(fw1)),
                "F_pre_N": p.F_pre,
                "intervals_with_Fw_above_F_pre_s": _intervals(f.t, c1 & (f.F4_Q[:, 2] >= p.F_pre)),
                "Fw_max_where_cond_below_300_N": _round(_max(f.F4_Q[c1 & calm, 2])),
                "note": "Fw exceeds F_pre only next to the parallel singularities (the paper missed them): "
                "there the force-triggered slide would unlock",
            },
        }
    )
    fs2 = f.F_spring[c2]
    claims.append(
        {
            "claim": "2-4 s: the force along w (spring force) lies in [F_pre, F_max] (configuration 2)",
            "holds": _holds(_min(fs2) >= p.F_pre - 1e-9 and _max(fs2) <= p.F_max, _min(fs2)),
            "numbers": {
                "F_spring_min_N": _round(_min(fs2)),
                "F_spring_max_N": _round(_max(fs2)),
                "F_pre_N": p.F_pre,
                "F_max_N": p.F_max,
            },
        }
    )
    span = {a: _ptp(f.F4_Q[c1, k]) for k, a in enumerate("uv")}
    rel = {a: _ratio(abs(jumps[f"F{a}_N_Q"]["jump"]), span[a]) for a in "uv"}
    claims.append(
        {
            "claim": "Fu and Fv change little across the switch",
            "holds": _holds(max(rel.values()) < 0.05, *rel.values()),
            "numbers": {
                "jump_Fu_N": jumps["Fu_N_Q"]["jump"],
                "jump_Fv_N": jumps["Fv_N_Q"]["jump"],
                "config1_range_Fu_N": _round(span["u"]),
                "config1_range_Fv_N": _round(span["v"]),
                "relative_jump_max": _round(max(rel.values())),
                "threshold": 0.05,
            },
        }
    )
    jw = jumps["Fw_N_Q"]["jump"]
    claims.append(
        {
            "claim": "Fw jumps at the switch, by an amount tied to the initial external force",
            "holds": _holds(abs(jw) > 1e-6, jw),
            "numbers": {
                "Fw_left_N": jumps["Fw_N_Q"]["left"],
                "Fw_right_N": jumps["Fw_N_Q"]["right"],
                "jump_N": jw,
                "F_ext_right_N": jumps["F_ext_N"]["right"],
                "note": "Fw(2-) = F_spring(2+) + F_ext(2+) - m * jump of d'' (the w line carries both)",
                "Fw_left_minus_(F_spring+F_ext-m*dd_jump)_N": _round(
                    jumps["Fw_N_Q"]["left"]
                    - (jumps["F_spring_N"]["right"] + jumps["F_ext_N"]["right"] - p.m * (-2.0 * np.pi**2 * cs.depth))
                ),
            },
        }
    )
    fd_jumps = [jumps[f"Fd{k}_N"]["jump"] for k in (1, 2, 3)]
    claims.append(
        {
            "claim": "The driving forces are continuous at the switch",
            "holds": _holds(max(abs(j) for j in fd_jumps) < 1e-6, *fd_jumps),
            "numbers": {
                "jump_Fd_N": fd_jumps,
                "explanation": "d'' jumps by -2 pi^2 depth at the switch, so each slider's acceleration jumps; "
                "the rod forces do not (the w line passes through S), and Fd_i jumps by m_d "
                "times the slider's acceleration jump",
                "m_d_times_dd_jump_N": _round(p.m_d * (-2.0 * np.pi**2 * cs.depth)),
            },
        }
    )
    claims.append(
        {
            "claim": "The driving forces change little at the switch (relative to their regular range)",
            "holds": _holds(max(abs(j) for j in fd_jumps) < 0.1 * _ptp(f.Fd[c1]), *fd_jumps, _ptp(f.Fd[c1])),
            "numbers": {"jump_Fd_N": fd_jumps, "config1_range_Fd_N": _round(_ptp(f.Fd[c1]))},
        }
    )
    corr = _corr(-f.F_ext[c2], f.F_spring[c2])
    corr_calm = _corr(-f.F_ext[c2 & calm], f.F_spring[c2 & calm])
    claims.append(
        {
            "claim": "In configuration 2 the external force and the spring force follow the same trend "
            "(the middle leg resists the load)",
            "holds": _holds(corr > 0.8, corr),
            "numbers": {
                "correlation(-F_ext, F_spring)": _round(corr),
                "threshold": 0.8,
                "correlation_where_cond_below_300": _round(corr_calm),
                "note": "the pressing force -F_ext tracks F_spring except next to the parallel singularities",
            },
        }
    )
    return jumps, claims


def build_summary(result: CaseStudyResult, claims: bool = True) -> dict[str, Any]:
    """The summary as a JSON-ready dict.

    ``claims``: a case-study run also gets the jumps at the switch and the paper's section-3 claims (they
    need ``result.at_switch``); any other motion gets the keys that apply to every run.
    """
    f = result.forces
    p = result.config.mechanism
    cs = result.config.case_study
    regular = f.determined & (f.singular != "parallel")
    cols = _columns(f)

    def ranges_of(mask: np.ndarray) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for cfg in (1, 2):
            sel = mask & (f.config == cfg)
            if sel.any():
                out[f"config{cfg}"] = {
                    name: [_round(_min(cols[name][sel])), _round(_max(cols[name][sel]))] for name in RANGE_COLUMNS
                }
        return out

    ranges = ranges_of(regular)
    calm = f.well_conditioned(TOL)
    ranges_calm = ranges_of(regular & calm)
    case_study = claims and result.at_switch is not None
    jumps, claim_list = _case_study_claims(result, regular, calm) if case_study else ({}, [])
    bands = []
    for s in f.singularities:
        entry: dict[str, Any] = {
            "t_s": _round(s.t_s),
            "kind": str(s.kind),
            "config": s.config,
            "inconsistency": _round(s.inconsistency),
        }
        if s.kind in ("parallel", "indeterminate"):
            band = band_of(s, f.t, f.singular, f.config)
            if band is not None:
                entry["band_s"] = [_round(band[0]), _round(band[1])]
        bands.append(entry)

    law = classify_inverse_dynamics(SlideLaw.from_params(p), f, result.motion)
    bad = law.determined & ~law.consistent
    joint_law = {
        "regime_counts": {r: int(np.sum(law.regime == r)) for r in ("locked", "spring", "end_stop")},
        "consistent": bool(not bad.any()),
        "intervals_violating_the_law_s": _intervals(f.t, bad),
        "note": "where the locked slide would need Fw > F_pre, the prescribed locked motion is not what the "
        "force-triggered slide would do: it would unlock (see pus3sp simulate)",
    }
    return {
        **provenance(f.engine, result.config),
        "samples": int(f.t.size),
        **({"samples_added_s": samples_added(result.config)} if case_study else {}),
        "ranges_regular_samples": ranges,
        "ranges_well_conditioned_samples": ranges_calm,
        "well_conditioned_cond_threshold": TOL.well_conditioned_cond,
        "note_on_ranges": "outside the flagged bands but near a parallel singularity the forces are finite but "
        "large and depend on how close a sample falls: ranges_regular_samples change with dt, "
        "ranges_well_conditioned_samples (cond < threshold) do not",
        "singularities": bands,
        "parallel_band_cond_threshold": TOL.band_cond,
        **({"jumps_at_switch": {"t_s": cs.t_switch, **jumps}, "paper_claims": claim_list} if case_study else {}),
        "joint_law": joint_law,
        "sizing": actuator_sizing(f, slider_rates(result.mechanism, result.motion, f)[0], p.F_pre, TOL),
        "max_dynamics_residual_N": _round(_max(f.dynamics_residual[regular])),
        "max_loop_residual": {
            "position_m": _round(_max(f.closure_residual[:, 0])),
            "velocity_m_s": _round(_max(f.closure_residual[:, 1])),
            "acceleration_m_s2": _round(_max(f.closure_residual[:, 2])),
        },
    }


def samples_added(config: RunConfig) -> list[float]:
    """The case study's samples off the grid k dt [s]: t_switch and t_end where dt does not divide them
    (inserted so that both are sampled exactly; empty when dt divides both)."""
    return list(CaseStudyLaw(config.case_study, config.mechanism).samples.added_s)


def provenance(engine: str, config: RunConfig) -> dict[str, Any]:
    """What made a run: the engine, the versions of pus3sp, Pinocchio, numpy and Python, and the full
    parameter set (keys ``engine``, ``versions``, ``inputs``)."""
    import platform

    import pinocchio

    from pus3sp._version import __version__

    return {
        "engine": engine,
        "versions": {
            "pus3sp": __version__,
            "pinocchio": pinocchio.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
        "inputs": {
            "mechanism": dataclasses.asdict(config.mechanism),
            "case_study": dataclasses.asdict(config.case_study),
        },
    }


def summary_json(summary: dict[str, Any]) -> str:
    """JSON text; a non-finite number (e.g. a correlation over too few samples) becomes null, never NaN."""
    return json.dumps(_finite_or_null(summary), indent=2, default=_json_default, allow_nan=False) + "\n"


def _finite_or_null(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _finite_or_null(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_or_null(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    return x


def _json_default(x: Any) -> Any:
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, (tuple, np.ndarray)):
        return list(x)
    # a value of another type in a summary is a bug in pus3sp, not in the user's input: exit code 1
    raise Pus3spError(f"summary.json: a value of type {type(x).__name__} is not JSON-serialisable")
