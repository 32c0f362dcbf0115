"""A sweep's dataset holds one row per design: only the partitions the sweep writes are read, anything else in
``sweep.parquet/`` is refused by name, and the summary counts design indices."""

from __future__ import annotations

import re
import shutil
from dataclasses import replace

import numpy as np
import pyarrow.parquet as pq
import pytest

from pus3sp import cli
from pus3sp.errors import InputError
from pus3sp.output.sweep_dataset import DATASET, SUMMARY, read_sweep, run_sweep
from pus3sp.params import RunConfig
from pus3sp.studies.sweep import SweepSpec, parse_axis

FAST = replace(RunConfig(), case_study=replace(RunConfig().case_study, dt=0.02))


def _spec():
    """9 designs in batches of 2: partitions part-000000 .. part-000004 (the last holds design 8 alone)."""
    return SweepSpec(FAST, (parse_axis("a=0.18:0.22:3"), parse_axis("l1=0.05:0.32:3")), batch=2)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """An uninterrupted sweep's folder (copied by each test that changes it)."""
    out = tmp_path_factory.mktemp("sweep") / "whole"
    run_sweep(_spec(), out, figures=False)
    return out


def _copy(finished, tmp_path):
    shutil.copytree(finished, tmp_path / "s")
    return tmp_path / "s"


@pytest.mark.parametrize(
    "stray", ["extra.parquet", "part-000000 (copy).parquet", "part-000099.parquet", "part-0.parquet", "notes.txt"]
)
def test_a_file_the_sweep_did_not_write_in_the_dataset_folder_refuses_resume_naming_it(finished, tmp_path, stray):
    out = _copy(finished, tmp_path)
    shutil.copy(out / DATASET / "part-000000.parquet", out / DATASET / stray)
    before = (out / SUMMARY).read_bytes()
    with pytest.raises(InputError, match=re.escape(f"{stray}' is not a partition of this sweep")):
        run_sweep(_spec(), out, resume=True, figures=False)
    assert (out / SUMMARY).read_bytes() == before  # nothing counted, nothing rewritten


def test_read_sweep_refuses_a_stray_parquet_file_naming_it(finished, tmp_path):
    out = _copy(finished, tmp_path)
    shutil.copy(out / DATASET / "part-000001.parquet", out / DATASET / "stray.parquet")
    with pytest.raises(InputError, match=r"stray\.parquet' is not a partition of this sweep"):
        read_sweep(out)


def test_the_command_refuses_a_stray_file_with_exit_2_naming_it(tmp_path, capsys):
    config = tmp_path / "fast.toml"
    config.write_text("[case_study]\ndt = 0.02\n")
    argv = ["sweep", "--config", str(config), "--grid", "a=0.18:0.20:2", "--workers", "1", "--out", str(tmp_path / "s")]
    assert cli.main(argv) == 0
    shutil.copy(tmp_path / "s" / DATASET / "part-000000.parquet", tmp_path / "s" / DATASET / "old-run.parquet")
    capsys.readouterr()
    assert cli.main([*argv, "--resume"]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("pus3sp: error:")]
    assert len(errors) == 1 and "old-run.parquet' is not a partition of this sweep" in errors[0]
    assert "Traceback" not in err


def test_a_partition_holding_other_designs_is_computed_again_not_counted_twice(finished, tmp_path):
    """part-000001 (designs 2, 3) overwritten with part-000000 (designs 0, 1): same name and row count, other
    designs. Resume recomputes it; the dataset and the summary are the uninterrupted sweep's."""
    out = _copy(finished, tmp_path)
    shutil.copy(out / DATASET / "part-000000.parquet", out / DATASET / "part-000001.parquet")
    (out / SUMMARY).unlink()
    outcome = run_sweep(_spec(), out, resume=True, figures=False)
    assert (outcome.reused, outcome.computed) == (7, 2)
    assert read_sweep(out).column("design").to_pylist() == list(range(9))
    assert (out / DATASET / "part-000001.parquet").read_bytes() == (
        finished / DATASET / "part-000001.parquet"
    ).read_bytes()
    assert outcome.summary == run_sweep(_spec(), tmp_path / "again", figures=False).summary


def test_the_summary_counts_designs_by_their_indices(finished):
    """Counted independently from the dataset's rows: the unique design indices with each property."""
    import json

    rows = pq.read_table(finished / DATASET).to_pylist()
    ids = np.array([r["design"] for r in rows])
    assert sorted(ids.tolist()) == list(range(9))

    def designs(keep):
        return np.unique(ids[[bool(keep(r)) for r in rows]]).size

    summary = json.loads((finished / SUMMARY).read_text())
    assert summary["designs"] == 9
    assert summary["feasible"] == designs(lambda r: r["feasible"])
    assert summary["infeasible"] == designs(lambda r: not r["feasible"])
    assert summary["valid"] == designs(lambda r: r["valid"])
    assert summary["singularity_free"] == designs(lambda r: r["feasible"] and r["n_parallel"] == 0)
