"""What the subcommands share: reading the run configuration, the progress bar."""

from __future__ import annotations

import sys
from pathlib import Path

from pus3sp.params import RunConfig, load_config


def run_config(path: str | Path | None) -> RunConfig:
    """The configuration of a TOML file, or the paper's defaults."""
    return load_config(path) if path else RunConfig()


def progress_bar(done: int, total: int) -> None:
    """A one-line progress bar on a terminal (silent otherwise)."""
    if not sys.stderr.isatty():
        return
    width = 40
    k = int(width * done / total)
    sys.stderr.write(f"\r  inverse dynamics [{'#' * k}{'.' * (width - k)}] {done}/{total}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()
