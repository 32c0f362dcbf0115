"""Binary tables: Parquet files hold the CSV's values and the column dictionary (the CSV's own format:
tests/test_csv_format.py)."""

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
from pus3sp.output.tables import COLUMNS, columns_json, render_case_study_table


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
    # floats as the shortest text of the same double (0.0 -> 0), booleans as true/false
    assert tables.table_bytes(cols, "csv") == "t_s,regime,ok\n0,locked,true\n0.5,spring,false\n"


@pytest.mark.parametrize("distinct", [1, 3, 40])
def test_text_columns_of_few_or_many_distinct_values_are_written_as_the_same_strings(distinct):
    """Few distinct values are encoded by comparisons (a fast path), more than 32 converted directly: the
    file holds plain strings either way (not a dictionary type), in order."""
    words = np.array([f"w{i % distinct}" if i % 7 else "" for i in range(500)])
    table = pq.read_table(io.BytesIO(tables.table_bytes({"text": words}, "parquet")))
    assert str(table.schema.field("text").type) == "string"
    assert table.column("text").to_pylist() == words.tolist()
