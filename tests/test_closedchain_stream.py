"""``pus3sp closed-chain --stream`` (issue 24, item 2): the run in windows of samples writes what the run in one
piece writes, and a run too long to hold at once is refused up front pointing to --stream.

The slider-crank of tests/test_closedchain_dead_centre.py is driven through its dead centre (t = 0.5 s,
sample 200 of 401); the window is made 60 samples (by the memory budget), so that the motion is cut six
times and the dead centre lies in a window that does not start at the motion's start.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from pus3sp.cli import main
from test_closedchain_dead_centre import L_C, SLIDER_CRANK, slider_law

EPS = float(np.finfo(float).eps)


def _write_inputs(tmp_path):
    model = tmp_path / "slider_crank.urdf"
    model.write_text(SLIDER_CRANK, encoding="utf-8")
    t = np.linspace(0.0, 1.0, 401)
    q, v, a = (z[:, 0] for z in slider_law(t))
    lines = ["t_s,q_slider_joint,v_slider_joint,a_slider_joint"]
    lines += [",".join(repr(float(z)) for z in row) for row in zip(t, q, v, a)]
    motion = tmp_path / "m.csv"
    motion.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return model, motion


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    import pus3sp.closedchain.chunks as chunks
    from pus3sp.closedchain import load_closed_chain

    tmp = tmp_path_factory.mktemp("stream")
    model, motion = _write_inputs(tmp)
    base = ["closed-chain", "--model", str(model), "--motion", str(motion)]
    assert main([*base, "--out", str(tmp / "one")]) == 0
    per = chunks.bytes_per_sample(load_closed_chain(model), 1)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(chunks, "CHUNK_BYTES", 60.5 * per)
        assert main([*base, "--out", str(tmp / "streamed"), "--stream"]) == 0
        assert main([*base, "--out", str(tmp / "parquet"), "--stream", "--format", "parquet"]) == 0
    return tmp


def _table(path):
    with open(path, encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def _summary(tmp, name):
    return json.loads((tmp / name / "summary.json").read_text(encoding="utf-8"))


def test_the_streamed_table_has_the_same_columns_rows_and_flags(runs):
    head, rows = _table(runs / "one" / "inverse_dynamics.csv")
    head_s, rows_s = _table(runs / "streamed" / "inverse_dynamics.csv")
    assert head_s == head and len(rows_s) == len(rows) == 401
    k = head.index("singular")
    assert [r[k] for r in rows_s] == [r[k] for r in rows]
    assert [r[0] for r in rows_s] == [r[0] for r in rows]  # the times, exactly


def test_the_streamed_forces_equal_the_one_piece_run_to_a_bound_from_the_conditioning(runs):
    """The bound of tests/test_closedchain_chunks.py: 2 x 10 cond^3 (res / L + eps) times the largest force, res
    the larger of the two runs' closure residuals."""
    head, rows = _table(runs / "one" / "inverse_dynamics.csv")
    _, rows_s = _table(runs / "streamed" / "inverse_dynamics.csv")
    col = {name: i for i, name in enumerate(head)}

    def column(rs, name):
        return np.array([float(r[col[name]]) if r[col[name]] else np.nan for r in rs])

    u, u_s = column(rows, "tau_slider_joint"), column(rows_s, "tau_slider_joint")
    cond = column(rows, "cond")
    res = np.maximum(column(rows, "loop_residual_m"), column(rows_s, "loop_residual_m"))
    bound = 20.0 * cond**3 * (res / L_C + EPS) * np.nanmax(np.abs(u))
    regular = np.isfinite(u)
    assert np.array_equal(regular, np.isfinite(u_s))
    assert np.all(np.abs(u_s - u)[regular] <= bound[regular])


def test_the_streamed_summary_has_every_key_of_the_one_piece_run_and_says_it_streamed(runs):
    one, streamed = _summary(runs, "one"), _summary(runs, "streamed")
    assert set(one) <= set(streamed) and set(streamed) - set(one) == {"stream"}
    assert streamed["stream"]["chunks"] >= 6


def test_the_streamed_summary_reports_the_same_run(runs):
    """Counts, flags, names and the run's inputs are the same; the dead centre once, within 2e-6 s of the one
    piece's (each within 1e-6 s of the exact instant)."""
    one, streamed = _summary(runs, "one"), _summary(runs, "streamed")
    for key in (
        "samples",
        "t_span_s",
        "actuated",
        "undetermined_cut_forces",
        "undetermined_joint_wrench_components",
        "unbalanced_samples",
        "valid",
        "assembly",
        "inputs",
        "free_motions",
    ):
        assert streamed[key] == one[key], key
    (s,), (s1,) = streamed["singularities"], one["singularities"]
    assert s["kind"] == s1["kind"] and abs(s["t_s"] - s1["t_s"]) <= 2e-6
    (b,), (b1,) = streamed["branch_points"], one["branch_points"]
    assert b["t_sample_s"] == b1["t_sample_s"] and b["joints"] == b1["joints"]


def test_the_streamed_sizing_is_the_one_piece_sizing(runs):
    """Sample counts exactly; peaks, RMS, peak power and the positive work to the forces' bound near the dead
    centre (1e-6 of the peak: the samples next to it differ by up to 2e-4 of themselves at cond ~ 1e3, and the
    work sums them with dt = 2.5e-3); the net work (zero up to round-off: the motion comes back) within 1e-9 J."""
    one = _summary(runs, "one")["sizing"]["slider_joint"]
    streamed = _summary(runs, "streamed")["sizing"]["slider_joint"]
    for part in ("all", "well_conditioned"):
        a, b = one[part], streamed[part]
        assert a["samples"] == b["samples"]
        for key in ("peak_abs_N", "rms_N", "peak_power_W", "positive_work_J"):
            assert abs(a[key] - b[key]) <= 1e-6 * abs(a[key]), (part, key)
        assert abs(a["net_work_J"] - b["net_work_J"]) <= 1e-9


def test_the_streamed_parquet_table_holds_the_csv_rows(runs):
    import pyarrow.parquet as pq

    table = pq.read_table(runs / "parquet" / "inverse_dynamics.parquet")
    head, rows = _table(runs / "streamed" / "inverse_dynamics.csv")
    assert table.column_names == head and table.num_rows == len(rows)
    assert table.column("singular").to_pylist() == [r[head.index("singular")] for r in rows]
    tau = np.array(table.column("tau_slider_joint").to_numpy(zero_copy_only=False), dtype=float)
    csv_tau = np.array([float(r[head.index("tau_slider_joint")] or "nan") for r in rows])
    assert np.array_equal(np.isnan(tau), np.isnan(csv_tau))
    assert np.array_equal(tau[~np.isnan(tau)], csv_tau[~np.isnan(csv_tau)])  # the CSV's text round-trips


def test_the_streamed_run_writes_the_figures(runs):
    for name in ("actuator_forces.png", "cut_forces.png", "conditioning.png"):
        assert (runs / "streamed" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_motion_too_long_to_hold_is_refused_up_front_suggesting_stream(tmp_path, monkeypatch, capsys):
    """With 1 MB available, 401 samples of the slider-crank (6 kB each by the estimate) do not fit: exit 2,
    the memory named, --stream suggested, nothing written."""
    import pus3sp.resources

    model, motion = _write_inputs(tmp_path)
    monkeypatch.setattr(pus3sp.resources, "available_memory_bytes", lambda: 1_000_000)
    out = tmp_path / "out"
    code = main(["closed-chain", "--model", str(model), "--motion", str(motion), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "would need about" in err and "--stream" in err and "Traceback" not in err
    assert not out.exists()


def test_the_streamed_window_follows_the_memory_available(tmp_path, monkeypatch):
    """With 1 MB available the window is what half of it affords (123 samples of 4.06 kB), and the run completes."""
    import pus3sp.resources

    model, motion = _write_inputs(tmp_path)
    monkeypatch.setattr(pus3sp.resources, "available_memory_bytes", lambda: 1_000_000)
    out = tmp_path / "out"
    assert main(["closed-chain", "--model", str(model), "--motion", str(motion), "--out", str(out), "--stream"]) == 0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    from pus3sp.closedchain import load_closed_chain
    from pus3sp.closedchain.forces import bytes_per_sample

    per = bytes_per_sample(load_closed_chain(model), 1)
    assert summary["stream"]["window_samples"] == int(500_000 // per)
    assert summary["stream"]["chunks"] > 1 and summary["samples"] == 401
