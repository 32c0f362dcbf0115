"""Output failures and interrupts: one line and exit 3 (or 130), never a traceback, and the previous
complete output folder left exactly as it was."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pus3sp import cli

RUN = ["case-study", "--dt", "0.05"]


def _snapshot(folder: Path) -> dict[str, bytes | None]:
    """Every entry of a folder with its bytes (None for a directory)."""
    return {p.name: None if p.is_dir() else p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def previous(tmp_path_factory) -> Path:
    """A complete output folder of an earlier run (its files are the reference for 'untouched')."""
    out = tmp_path_factory.mktemp("prev") / "out"
    assert cli.main([*RUN, "--out", str(out)]) == 0
    return out


def _copy(previous: Path, where: Path) -> dict[str, bytes | None]:
    shutil.copytree(previous, where)
    return _snapshot(where)


def _one_line_no_traceback(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture()
def tiny_fs(tmp_path):
    """A 700 kB tmpfs: room for one case-study output set (about 420 kB), not for a second beside it."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root and mount(8)")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=700k", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_full_disk_is_exit_3_naming_the_folder_and_keeps_the_previous_set(previous, tiny_fs, capsys):
    before = _copy(previous, tiny_fs / "out")
    capsys.readouterr()
    assert cli.main([*RUN, "--out", str(tiny_fs / "out")]) == 3
    line = _one_line_no_traceback(capsys.readouterr().err)
    assert str(tiny_fs / "out") in line and "No space left on device" in line
    assert _snapshot(tiny_fs / "out") == before
    assert sorted(p.name for p in tiny_fs.iterdir()) == ["out"]  # no staging folder left behind


def test_a_directory_in_place_of_a_figure_is_exit_3_and_touches_nothing(previous, tmp_path, capsys):
    out = tmp_path / "out"
    _copy(previous, out)
    (out / "fig3_driving_forces_config1.png").unlink()
    (out / "fig3_driving_forces_config1.png").mkdir()
    before = _snapshot(out)
    capsys.readouterr()
    assert cli.main([*RUN, "--out", str(out)]) == 3
    line = _one_line_no_traceback(capsys.readouterr().err)
    assert "fig3_driving_forces_config1.png" in line
    assert _snapshot(out) == before


def test_a_folder_of_the_users_own_files_is_never_replaced(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    assert cli.main([*RUN, "--out", str(out)]) == 3
    assert "notes.txt" in _one_line_no_traceback(capsys.readouterr().err)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_urdf_onto_a_directory_is_exit_3(tmp_path, capsys):
    assert cli.main(["urdf", "-o", str(tmp_path)]) == 3
    assert "is a directory" in _one_line_no_traceback(capsys.readouterr().err)


def test_a_rerun_replaces_the_whole_set(previous, tmp_path):
    """A streamed run (three files) into a folder of a full run leaves no figure of the older run."""
    out = tmp_path / "out"
    _copy(previous, out)
    assert cli.main([*RUN, "--engine", "fast", "--stream", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["case_study.csv", "case_study_columns.json", "summary.json"]


def test_a_failed_run_into_new_nested_folders_leaves_none_of_them(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[mechanism]\nl1 = 0.07\n")  # unreachable at the home pose: refused (exit 2)
    target = tmp_path / "new1" / "new2" / "new3"
    assert cli.main([*RUN, "--config", str(bad), "--out", str(target)]) == 2
    assert not (tmp_path / "new1").exists()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_exits_130_and_keeps_the_previous_set(previous, tmp_path, sig):
    """Ctrl-C or SIGTERM while the command computes (sent once its staging folder exists, i.e. once the run
    has begun writing: waiting on that state, not on the clock, since interpreter start-up and the imports
    take from 0.3 s to several seconds on a loaded machine, and before pus3sp.cli.main runs Python's own
    default actions apply): exit 130 with 'interrupted', the previous output folder exactly as it was, no
    staging folder left.

    Run as the installed ``pus3sp`` script, as users run it: under ``python -m`` CPython exits through
    SIGINT (returncode -2, still 130 to a shell) once a KeyboardInterrupt has passed through an exec()
    of a string anywhere, e.g. a dataclass being created by the imports (pymain_run_module, bpo-41602),
    even though pus3sp.cli.main caught it and returned 130."""
    out = tmp_path / "out"
    before = _copy(previous, out)
    script = Path(sys.executable).parent / "pus3sp"
    assert script.is_file(), "the package's console script (pip install . puts it beside the interpreter)"
    proc = subprocess.Popen(
        [sys.executable, str(script), "case-study", "--dt", "0.001", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 240.0  # a failure bound only: the test waits on the folder, not the clock
    while not any(p.name.startswith(".out.pus3sp-staging-") for p in tmp_path.iterdir()):
        assert proc.poll() is None, "the run ended before its staging folder was seen"
        assert time.monotonic() < deadline, "no staging folder appeared"
        time.sleep(0.005)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 130, err
    assert _one_line_no_traceback(err) == "pus3sp: interrupted"
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_version_matches_the_package_metadata(capsys):
    import pus3sp

    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"pus3sp {pus3sp.__version__}"


def test_a_sample_spacing_that_divides_the_switch_and_the_end_gives_clean_grid_times(tmp_path):
    """dt = 0.8 ms divides 2 s and 4 s: the samples are the grid k dt, without float noise (the spacings that
    divide neither are in test_sample_times.py)."""
    import csv

    assert cli.main(["case-study", "--dt", "0.0008", "--out", str(tmp_path / "o")]) == 0
    with open(tmp_path / "o" / "case_study.csv", newline="") as fh:
        times = [r["t_s"] for r in csv.DictReader(fh)]
    values = [float(x) for x in times]  # the CSV's numbers (its text: the shortest that reads back)
    assert 2.0 in values and values[-1] == 4.0 and 2.0000000000000004 not in values
    assert all(len(x) <= 8 for x in times)  # no float noise such as 2.0999999999999996


def test_an_output_path_with_a_name_too_long_is_exit_3(tmp_path, capsys):
    assert cli.main([*RUN, "--out", str(tmp_path / ("x" * 300))]) == 3
    assert "File name too long" in _one_line_no_traceback(capsys.readouterr().err)


def test_a_killed_runs_staging_folder_is_removed_by_the_next_run(tmp_path):
    """SIGKILL cannot be handled: the dead run's hidden staging folder (named with its process id) stays
    until the next run into the same place removes it."""
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pus3sp.cli", "case-study", "--dt", "0.001", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".out.pus3sp-staging-*")) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    assert list(tmp_path.glob(".out.pus3sp-staging-*")), "the run never started staging"
    assert cli.main([*RUN, "--out", str(out)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_temporary_files_of_an_earlier_version_do_not_block_the_folder(previous, tmp_path):
    out = tmp_path / "out"
    _copy(previous, out)
    (out / ".case_study.csv.k3j2h1.tmp").write_text("half a table")
    assert cli.main([*RUN, "--out", str(out)]) == 0
    assert not list(out.glob(".*"))


@pytest.mark.parametrize(
    "argv",
    [["case-study", "--dt", "1e-9"], ["view", "--dt", "1e-7"], ["simulate", "--dt", "1e-9"]],
    ids=["case-study", "view", "simulate"],
)
def test_a_run_too_large_for_memory_is_refused_up_front_saying_what_to_do(tmp_path, capsys, argv):
    """The estimate (samples x measured bytes per sample) is checked before anything is allocated."""
    out = ["--html", str(tmp_path / "v.html")] if argv[0] == "view" else ["--out", str(tmp_path / "o")]
    assert cli.main([*argv, *out]) == 2
    line = _one_line_no_traceback(capsys.readouterr().err)
    assert "of memory, more than this machine can give" in line and ("larger --dt" in line)
    assert list(tmp_path.iterdir()) == []


def test_an_interrupt_whose_exception_was_swallowed_still_keeps_the_previous_set(tmp_path):
    """The signal handler records the request before it raises: where Python swallows the exception (in
    the fork hooks the figures' worker processes run: 'Exception ignored in: <function _releaseLock>'),
    the run goes on, but the swap of its staging folder refuses, and the previous set stays."""
    from pus3sp import interrupts
    from pus3sp.output.atomic import OutputFolder

    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("previous")
    interrupts.clear()
    try:
        with pytest.raises(KeyboardInterrupt), OutputFolder(out, ["summary.json"]) as stage:
            (stage / "summary.json").write_text("new")
            interrupts.request()  # what the handler does; its KeyboardInterrupt is lost
    finally:
        interrupts.clear()
    assert (out / "summary.json").read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_a_recorded_interrupt_does_not_outlive_the_command(tmp_path):
    """After an interrupted command in this process, the library writes as usual (a notebook, a script
    that calls cli.main and then the library)."""
    from pus3sp import interrupts
    from pus3sp.output.atomic import OutputFolder

    with pytest.raises(KeyboardInterrupt), cli._terminate_as_interrupt():
        interrupts.request()
        raise KeyboardInterrupt
    assert not interrupts.requested()
    with OutputFolder(tmp_path / "later", ["a.txt"]) as stage:
        (stage / "a.txt").write_text("x")
    assert (tmp_path / "later" / "a.txt").read_text() == "x"


def test_a_sigint_the_parent_ignores_stays_ignored_while_the_command_runs():
    """A background job of a shell script inherits SIGINT ignored: a Ctrl-C meant for the foreground must
    not stop it. SIGTERM is handled either way, and both are restored afterwards."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with cli._terminate_as_interrupt():
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) not in (signal.SIG_DFL, signal.SIG_IGN)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


def test_an_interrupt_python_cannot_propagate_is_recorded_not_printed(capsys, monkeypatch):
    """A SIGTERM landing in an import-lock or weakref callback raises KeyboardInterrupt where Python can only
    report it: once the request is recorded (the output folder's swap acts on it), the command's hook prints
    no traceback; any other unraisable exception still goes to Python's own hook."""
    import types

    from pus3sp import interrupts

    passed_on: list = []
    monkeypatch.setattr(sys, "__unraisablehook__", passed_on.append)
    interrupts.clear()
    try:
        interrupts.request()
        stop = types.SimpleNamespace(exc_type=KeyboardInterrupt, exc_value=KeyboardInterrupt())
        interrupts.unraisable_hook(stop)
        other = types.SimpleNamespace(exc_type=ValueError, exc_value=ValueError("boom"))
        interrupts.unraisable_hook(other)
    finally:
        interrupts.clear()
    assert passed_on == [other] and capsys.readouterr().err == ""
