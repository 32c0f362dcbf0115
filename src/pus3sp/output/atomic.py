"""Atomic file output: write to a temporary file in the target folder, then rename over the target.

A reader never sees a half-written file, and a failure leaves no partial file behind.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


class OutputError(OSError):
    """An output folder or file cannot be written."""


def prepare_output_dir(path: str | Path) -> Path:
    """Create ``path`` if needed and check that files can be created in it."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".pus3sp-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"output folder {str(path)!r} cannot be written: {exc.strerror or exc}") from None
    return path


def write_atomic(path: str | Path, writer: Callable[[Path], None]) -> Path:
    """Call ``writer(tmp_path)`` to produce the file, then atomically move it to ``path``."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
    except OSError as exc:
        raise OutputError(f"cannot create {str(path)!r}: {exc.strerror or exc}") from None
    tmp_path = Path(tmp)
    try:
        writer(tmp_path)
        with open(tmp_path, "rb") as fh:  # on disk before the rename, so a crash leaves old or new, never half
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual permissions
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_outputs(out_dir: Path, outputs: dict[str, str | bytes]) -> list[Path]:
    """Write already rendered files (text or bytes) into ``out_dir``, each atomically.

    Rendering everything first means a failure while computing or drawing leaves no new file next to
    an older run's files.
    """
    paths = []
    for name, content in outputs.items():
        if isinstance(content, str):
            paths.append(write_text_atomic(out_dir / name, content))
        else:
            paths.append(write_atomic(out_dir / name, lambda p, c=content: p.write_bytes(c)))
    return paths
