"""``pus3sp sweep`` from the command line: the issue's example, a real kill and --resume, and every bad input
exits 2 with the reason."""

from __future__ import annotations

import io
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pus3sp import cli
from pus3sp.output.sweep_dataset import COLUMNS, DATASET, read_sweep

SRC = Path(__file__).resolve().parents[1] / "src"


def test_the_issues_example_writes_a_dataset_with_the_listed_columns(tmp_path, capsys):
    out = tmp_path / "DIR"
    argv = ["sweep", "--grid", "a=0.18:0.20:2", "--grid", "l1=0.30:0.32:2", "--workers", "2", "--out", str(out)]
    assert cli.main(argv) == 0
    table = pq.read_table(out / DATASET)
    assert set(COLUMNS) | {"a", "l1"} == set(table.column_names)
    rows = table.sort_by("design").to_pylist()
    assert [(r["a"], r["l1"]) for r in rows] == [(0.18, 0.30), (0.18, 0.32), (0.20, 0.30), (0.20, 0.32)]
    assert all(r["feasible"] and r["n_samples"] == 4001 for r in rows)
    assert "running on 2 local worker processes" in capsys.readouterr().err
    assert {"summary.json", "sweep_spec.json", "sweep_pareto.png"} <= {p.name for p in out.iterdir()}


def _sweep_argv(out: Path) -> list[str]:
    return ["sweep", "--grid", "a=0.17:0.23:12", "--batch", "1", "--workers", "1", "--out", str(out)]


def test_a_sigkilled_sweep_resumes_to_the_dataset_of_an_uninterrupted_one(tmp_path):
    """The sweep runs in its own process, killed with SIGKILL once two partitions are on disk (no cleanup runs);
    --resume then computes only the missing designs."""
    killed, whole = tmp_path / "killed", tmp_path / "whole"
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "pus3sp.cli", *_sweep_argv(killed)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list((killed / DATASET).glob("part-*.parquet"))) < 2:
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    done = len(list((killed / DATASET).glob("part-*.parquet")))
    assert 2 <= done < 12, "the sweep finished before it was killed: give it more designs"
    assert not (killed / "summary.json").exists()
    assert cli.main([*_sweep_argv(killed), "--resume"]) == 0
    assert cli.main(_sweep_argv(whole)) == 0
    assert read_sweep(killed).equals(read_sweep(whole))
    assert (killed / "summary.json").read_text() == (whole / "summary.json").read_text()


def test_resume_of_a_finished_sweep_computes_nothing(tmp_path, capsys):
    argv = ["sweep", "--config", str(_fast_config(tmp_path)), "--grid", "a=0.18:0.20:2", "--workers", "1"]
    assert cli.main([*argv, "--out", str(tmp_path / "s")]) == 0
    capsys.readouterr()
    assert cli.main([*argv, "--out", str(tmp_path / "s"), "--resume"]) == 0
    assert "2 from the partitions of an earlier run, 0 computed now" in capsys.readouterr().out


def test_a_second_run_into_a_sweeps_folder_without_resume_is_refused(tmp_path, capsys):
    argv = ["sweep", "--config", str(_fast_config(tmp_path)), "--grid", "a=0.18:0.20:2", "--workers", "1"]
    assert cli.main([*argv, "--out", str(tmp_path / "s")]) == 0
    assert cli.main([*argv, "--out", str(tmp_path / "s")]) == 3
    assert "pass --resume" in capsys.readouterr().err


def _fast_config(tmp_path: Path) -> Path:
    path = tmp_path / "fast.toml"
    path.write_text("[case_study]\ndt = 0.02\n")
    return path


@pytest.mark.parametrize(
    ("options", "reason"),
    [
        (["--grid", "a0.18:0.2:2"], r"--grid 'a0.18:0.2:2': expected NAME=START:STOP:COUNT"),
        (["--grid", "a=0.18:0.2"], "expected NAME=START:STOP:COUNT"),
        (["--grid", "a=0.18:x:2"], "STOP 'x' is not a finite number"),
        (["--grid", "a=0.18:0.2:2.5"], "COUNT '2.5' is not a whole number"),
        (["--grid", "a=0.18:0.2:0"], "COUNT = 0 must be >= 1"),
        (["--grid", "a=0.18:0.2:-3"], "COUNT = -3 must be >= 1"),
        (["--grid", "a=0.18:0.2:1"], "COUNT = 1 needs START = STOP"),
        (["--grid", "radius=0.1:0.2:2"], "unknown parameter 'radius'; valid parameters are a, b, l1, l0, d0"),
        (["--grid", "inertia=0.1:0.2:2"], "unknown parameter 'inertia'"),
        (["--grid", "a=0.18:0.2:2", "--grid", "a=0.1:0.2:2"], r"parameter\(s\) \['a'\] given more than once"),
        (["--grid", "a=0.18:0.2:2", "--random", "0"], "--random 0: the number of designs must be >= 1"),
        (["--grid", "a=0.18:0.2:2", "--workers", "0"], "--workers 0: must be >= 1"),
        (["--grid", "a=0.18:0.2:2", "--axes", "a", "b"], "figure axis 'b' is not a swept parameter"),
    ],
)
def test_bad_sweep_input_exits_2_with_the_reason(tmp_path, capsys, options, reason):
    out = tmp_path / "out"
    assert cli.main(["sweep", *options, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert pytest.importorskip("re").search(reason, err), err
    assert not (out / DATASET).exists() or not list((out / DATASET).iterdir())


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_an_input_error_within_the_timeout(tmp_path, capsys):
    address = f"tcp://127.0.0.1:{_closed_port()}"
    t0 = time.monotonic()
    code = cli.main(
        ["sweep", "--grid", "a=0.18:0.2:2", "--scheduler", address, "--timeout", "1", "--out", str(tmp_path)]
    )
    elapsed = time.monotonic() - t0
    assert code == 2
    assert f"no Dask scheduler answered at '{address}' within 1 s" in capsys.readouterr().err
    assert elapsed < 15


def test_a_malformed_scheduler_address_is_an_input_error(tmp_path, capsys):
    code = cli.main(
        ["sweep", "--grid", "a=0.18:0.2:2", "--scheduler", "nowhere://x", "--timeout", "1", "--out", str(tmp_path)]
    )
    assert code == 2
    assert "nowhere://x" in capsys.readouterr().err


def test_workers_and_scheduler_together_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["sweep", "--grid", "a=0.18:0.2:2", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_jobs_beyond_the_cores_are_capped_with_a_message(tmp_path, capsys):
    argv = ["case-study", "--engine", "fast", "--dt", "0.02", "--jobs", "1000", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    assert f"--jobs 1000 capped at {len(os.sched_getaffinity(0))}" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["sweep", "optimize"])
def test_every_option_has_help(command):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    for action in sub._actions:
        assert action.help, f"{command} {action.option_strings} has no help"
    assert sub.description


def test_a_sweep_on_an_existing_scheduler_equals_the_one_in_this_process(tmp_path):
    """A cluster started outside pus3sp (as `dask scheduler` and `dask worker` would), reached by its address."""
    from distributed import LocalCluster

    argv = ["sweep", "--config", str(_fast_config(tmp_path)), "--grid", "a=0.18:0.20:3", "--batch", "1"]
    with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
        assert cli.main([*argv, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "remote")]) == 0
    assert cli.main([*argv, "--workers", "1", "--out", str(tmp_path / "here")]) == 0
    assert read_sweep(tmp_path / "remote").equals(read_sweep(tmp_path / "here"))


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_progress_bar_counts_designs_on_a_terminal_and_is_silent_elsewhere(monkeypatch):
    from pus3sp.commands.sweep import design_progress

    for stream, expect_bar in ((_Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        with design_progress() as progress:
            for done in (0, 3, 7, 10):
                progress(done, 10)
        text = stream.getvalue()
        assert ("10/10" in text and "design" in text) == expect_bar, text
        assert expect_bar or text == ""
