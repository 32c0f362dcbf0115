"""What a streamed closed-chain run keeps instead of its samples (issue 24, item 2): the sizing, the printed
ranges and the figures' series, each gathered chunk by chunk, against the same computed from the whole run;
and the table written chunk by chunk against the table written at once."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pus3sp.closedchain import load_closed_chain, trajectory_inverse_dynamics
from pus3sp.closedchain.motion import JointMotion
from pus3sp.closedchain.sizing import SizingAccumulator, actuator_sizing
from pus3sp.commands.closed_chain import table_columns
from pus3sp.errors import Pus3spError
from pus3sp.output.chain_figures import DecimatedSeries, figure_series
from pus3sp.output.chain_report import RunningRanges, table_ranges
from pus3sp.output.tables import TableWriter, csv_bytes
from test_closedchain_dead_centre import SLIDER_CRANK, slider_law

EPS = float(np.finfo(float).eps)


@pytest.fixture(scope="module")
def forces():
    """The slider-crank through its dead centre: a sample without a force (200), a parallel instant."""
    chain = load_closed_chain(SLIDER_CRANK)
    return trajectory_inverse_dynamics(
        chain, JointMotion.from_function(["slider_joint"], np.linspace(0.0, 1.0, 401), slider_law)
    )


def _pieces(forces, cuts=(0, 97, 200, 201, 330, 401)):
    """The run split at samples 97, 200 (the dead centre starts a piece), 201 and 330, each piece carrying the
    run's instants (the sizing reads the parallel instants once per piece: duplicates change no distance)."""
    return [forces.take(np.arange(a, b), None) for a, b in itertools.pairwise(cuts)]


def test_the_sizing_gathered_chunk_by_chunk_is_the_sizing_of_the_whole_run(forces):
    """Counts, peaks and their times exactly (a maximum of maxima); RMS and works to the round-off of their sums
    in another order: N eps of the sum of the magnitudes (here of the largest power times the span)."""
    whole = actuator_sizing(forces)["slider_joint"]
    acc = SizingAccumulator()
    for piece in _pieces(forces):
        acc.add(piece)
    gathered = acc.result()["slider_joint"]
    for part in ("all", "well_conditioned"):
        a, b = whole[part], gathered[part]
        for key in ("samples", "peak_abs_N", "t_peak_s", "peak_power_W", "t_peak_power_s"):
            assert a[key] == b[key], (part, key)
        assert a["time_to_nearest_parallel_instant_s"] == b["time_to_nearest_parallel_instant_s"]
        work_scale = len(forces) * EPS * a["peak_power_W"] * float(forces.t[-1] - forces.t[0])
        for key in ("positive_work_J", "net_work_J"):
            assert abs(a[key] - b[key]) <= work_scale, (part, key)
        assert abs(a["rms_N"] - b["rms_N"]) <= len(forces) * EPS * a["rms_N"]


def test_the_ranges_gathered_chunk_by_chunk_are_the_ranges_of_the_whole_table(forces):
    whole = table_ranges(table_columns(forces), ["P"])
    running = RunningRanges(["P"])
    for piece in _pieces(forces):
        running.add(table_columns(piece))
    assert running.result() == whole


def test_the_decimated_figures_keep_every_buckets_smallest_and_largest_value(forces):
    """50 buckets of 9 samples (401 / 50 rounded up) per piece: in every bucket, the values kept of each curve
    reach its smallest and largest value there."""
    full = figure_series(forces)
    dec = DecimatedSeries(len(forces), buckets=50)
    dec.add(forces)
    kept = dec.series()
    assert kept.t.size < 0.7 * full.t.size
    curves = [(full.u[:, 0], kept.u[:, 0]), (full.cond, kept.cond), (full.cut_force["P"], kept.cut_force["P"])]
    for lo in range(0, full.t.size, 9):
        inside = (kept.t >= full.t[lo]) & (kept.t <= full.t[min(lo + 8, full.t.size - 1)])
        for values, decimated in curves:
            bucket = values[lo : lo + 9]
            assert np.nanmax(decimated[inside]) == np.nanmax(bucket)
            assert np.nanmin(decimated[inside]) == np.nanmin(bucket)


def test_the_decimated_figures_keep_a_gap_where_a_sample_has_no_force(forces):
    dec = DecimatedSeries(len(forces), buckets=20)
    dec.add(forces)
    kept = dec.series()
    assert np.isnan(kept.u[kept.t == forces.t[200], 0]).all() and (kept.t == forces.t[200]).any()


def test_the_decimated_figures_hold_a_bounded_number_of_points(forces):
    """At most first, last, and per curve its smallest, largest and first gap per bucket: 2 + 3 x 3 per bucket."""
    dec = DecimatedSeries(len(forces), buckets=10)
    for piece in _pieces(forces):
        dec.add(piece)
    buckets = sum(-(-len(p) // dec.size) for p in _pieces(forces))
    assert dec.series().t.size <= buckets * (2 + 3 * 3)


def test_a_csv_written_chunk_by_chunk_is_the_csv_written_at_once(tmp_path, forces):
    cols = table_columns(forces)
    path = tmp_path / "t.csv"
    with TableWriter(path, "csv") as writer:
        for piece in _pieces(forces):
            writer.write(table_columns(piece), {})
    assert path.read_bytes() == csv_bytes(cols)


def test_a_parquet_table_written_chunk_by_chunk_holds_the_whole_tables_values(tmp_path, forces):
    import pyarrow.parquet as pq

    cols = table_columns(forces)
    path = tmp_path / "t.parquet"
    with TableWriter(path, "parquet") as writer:
        for piece in _pieces(forces):
            writer.write(table_columns(piece), {name: ("u", "f", "m") for name in cols})
    table = pq.read_table(path)
    assert table.num_rows == len(forces) and table.column_names == list(cols)
    for name, values in cols.items():
        back = table.column(name).to_numpy(zero_copy_only=False)
        if values.dtype.kind == "f":
            back = np.array([np.nan if x is None else x for x in back], dtype=float)
            assert np.array_equal(back, values, equal_nan=True), name
        else:
            assert back.tolist() == values.tolist(), name


def test_a_chunk_with_other_columns_is_refused(tmp_path, forces):
    cols = table_columns(forces)
    with TableWriter(tmp_path / "t.csv", "csv") as writer:
        writer.write(cols, {})
        with pytest.raises(Pus3spError, match="columns"):
            writer.write({"t_s": cols["t_s"]}, {})
