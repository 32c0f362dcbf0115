"""What the subcommands share: reading the run configuration, the progress bar."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from pus3sp.params import RunConfig, load_config


def run_config(path: str | Path | None) -> RunConfig:
    """The configuration of a TOML file, or the paper's defaults."""
    return load_config(path) if path else RunConfig()


def _no_progress(done: float, total: float) -> None:
    return None


@contextmanager
def progress_bar(desc: str, unit: str = "sample") -> Iterator[Callable[[float, float], None]]:
    """A tqdm progress bar on stderr, silent when stderr is not a terminal; yields ``update(done, total)``.
    Off a terminal tqdm is not even imported (its import costs a third of a short case study's compute)."""
    if not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty()):
        yield _no_progress
        return
    from tqdm import tqdm

    bar = tqdm(desc=desc, unit=unit, disable=None, leave=False, dynamic_ncols=True)  # None: silent off a terminal

    def update(done: float, total: float) -> None:
        if bar.total != total:
            bar.total = total
        bar.n = done
        bar.refresh()

    try:
        yield update
    finally:
        bar.close()
