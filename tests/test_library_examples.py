"""The example scripts of the library run and write what they say."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


@pytest.mark.parametrize(
    ("script", "extra"),
    [("example_fourbar.py", ["--out", "{tmp}"]), ("example_fivebar.py", []), ("example_delta.py", ["--out", "{tmp}"])],
)
def test_example_runs(tmp_path, monkeypatch, capsys, script, extra):
    argv = [str(SCRIPTS / script)] + [a.format(tmp=tmp_path) for a in extra]
    monkeypatch.setattr(sys, "argv", argv)
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(SCRIPTS / script), run_name="__main__")
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert "valid: True" in out or "singular instant" in out
    if extra:
        assert (tmp_path / "result" / "inverse_dynamics.csv").is_file()
