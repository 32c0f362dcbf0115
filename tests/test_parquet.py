"""Binary tables: Parquet files hold the CSV's values and the column dictionary; the CSV keeps its bytes."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from pus3sp import cli
from pus3sp.commands import case_study as cs_command
from pus3sp.output import tables
from pus3sp.output.tables import COLUMNS, case_study_rows, columns_json, render_case_study_table


@pytest.fixture(scope="module")
def both(case_study):
    return render_case_study_table(case_study, "csv"), render_case_study_table(case_study, "parquet")


def _csv_rows(text: str) -> tuple[list[str], list[dict[str, str]]]:
    reader = csv.DictReader(io.StringIO(text))
    rows = list(reader)
    return list(reader.fieldnames or []), rows


def test_parquet_round_trips_to_the_values_of_the_csv(both):
    """Every cell: a float equal to the CSV's repr (exactly: repr round-trips), null where the CSV cell is
    empty, the same configurations, kinds, regimes and true/false."""
    (csv_files, pq_files) = both
    header, rows = _csv_rows(csv_files["case_study.csv"])
    table = pq.read_table(io.BytesIO(pq_files["case_study.parquet"]))
    assert table.column_names == header == list(COLUMNS)
    assert table.num_rows == len(rows)
    for name in header:
        col = table.column(name).to_pylist()
        cells = [r[name] for r in rows]
        if name == "law_consistent":
            assert ["true" if v else "false" for v in col] == cells
        elif name in ("singular", "regime"):
            assert col == cells
        elif name == "config":
            assert [str(v) for v in col] == cells
        else:
            assert [None if c == "" else float(c) for c in cells] == col, name


def test_parquet_fields_carry_unit_frame_and_meaning(both):
    schema = pq.read_schema(io.BytesIO(both[1]["case_study.parquet"]))
    for name, (unit, frame, desc) in COLUMNS.items():
        meta = schema.field(name).metadata
        assert (meta[b"unit"].decode(), meta[b"frame"].decode(), meta[b"description"].decode()) == (unit, frame, desc)
    assert json.loads(schema.metadata[b"pus3sp.columns"]) == json.loads(columns_json())


def test_the_column_dictionary_is_written_beside_either_format(both):
    assert both[0]["case_study_columns.json"] == both[1]["case_study_columns.json"] == columns_json()


def _old_cells(values: np.ndarray) -> list[str]:
    """The CSV cell formatter before the column-at-a-time version (the specification of the bytes)."""
    if values.dtype.kind == "f":
        return [repr(x) if x == x and abs(x) != float("inf") else "" for x in values.tolist()]
    if values.dtype.kind == "b":
        return ["true" if x else "false" for x in values.tolist()]
    cells = [str(x) for x in values.tolist()]
    if values.dtype.kind in "OUS":
        cells = [f'"{c.replace(chr(34), chr(34) * 2)}"' if ("," in c or '"' in c or "\n" in c) else c for c in cells]
    return cells


def test_csv_cells_are_byte_identical_to_the_previous_formatter(rng):
    specials = [np.nan, np.inf, -np.inf, -0.0, 0.0, 1e16, 1e-5, 5e-324, 1.7976931348623157e308, 0.1, 2.0999999999999996]
    values = np.concatenate([rng.standard_normal(5000) * 10.0 ** rng.integers(-300, 300, 5000), specials])
    assert tables._cells(values) == _old_cells(values)
    assert tables._cells(values[:0]) == _old_cells(values[:0])
    for arr in (np.array(["a,b", 'x"y', "plain", "two\nlines"]), np.array([True, False]), np.array([1, 2])):
        assert tables._cells(arr) == _old_cells(arr)


def test_the_case_study_csv_is_byte_identical_to_the_previous_formatter(case_study, both):
    cols = case_study_rows(case_study)
    lines = [",".join(cols)] + [",".join(row) for row in zip(*(_old_cells(np.asarray(v)) for v in cols.values()))]
    assert both[0]["case_study.csv"] == "\n".join(lines) + "\n"


def test_streamed_parquet_has_a_row_group_per_chunk_and_the_in_memory_values(tmp_path, monkeypatch):
    from pus3sp.studies import long_run

    monkeypatch.setitem(long_run.iter_case_study.__kwdefaults__, "chunk", 150)
    out = tmp_path / "s"
    args = ["case-study", "--engine", "fast", "--dt", "0.01", "--format", "parquet"]
    assert cli.main([*args, "--stream", "--out", str(out)]) == 0
    streamed = pq.ParquetFile(out / "case_study.parquet")
    whole = tmp_path / "w"
    assert cli.main([*args, "--out", str(whole)]) == 0
    a, b = streamed.read(), pq.read_table(whole / "case_study.parquet")
    assert a.column_names == b.column_names and a.num_rows == b.num_rows == 401
    for name in a.column_names:
        assert a.column(name).to_pylist() == b.column(name).to_pylist(), name
    assert streamed.metadata.num_row_groups == 3  # 401 samples in chunks of 150
    assert json.loads((out / "summary.json").read_text())["table_format"] == "parquet"


def test_a_long_streamed_csv_run_suggests_parquet(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cs_command, "SUGGEST_PARQUET_SAMPLES", 100)
    assert cli.main(["case-study", "--engine", "fast", "--dt", "0.01", "--stream", "--out", str(tmp_path / "o")]) == 0
    assert "--format parquet" in capsys.readouterr().err


def test_any_table_can_be_written_as_parquet():
    cols = {"t_s": np.array([0.0, 0.5]), "regime": np.array(["locked", "spring"]), "ok": np.array([True, False])}
    table = pq.read_table(io.BytesIO(tables.table_bytes(cols, "parquet")))
    assert table.to_pydict() == {"t_s": [0.0, 0.5], "regime": ["locked", "spring"], "ok": [True, False]}
    assert tables.table_bytes(cols, "csv") == "t_s,regime,ok\n0.0,locked,true\n0.5,spring,false\n"


@pytest.mark.parametrize("distinct", [1, 3, 40])
def test_text_columns_of_few_or_many_distinct_values_are_written_as_the_same_strings(distinct):
    """Few distinct values are encoded by comparisons (a fast path), more than 32 converted directly: the
    file holds plain strings either way (not a dictionary type), in order."""
    words = np.array([f"w{i % distinct}" if i % 7 else "" for i in range(500)])
    table = pq.read_table(io.BytesIO(tables.table_bytes({"text": words}, "parquet")))
    assert str(table.schema.field("text").type) == "string"
    assert table.column("text").to_pylist() == words.tolist()
