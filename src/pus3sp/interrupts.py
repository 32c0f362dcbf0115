"""Interrupt requests (Ctrl-C, SIGTERM): what a signal does at each moment of a command.

``pus3sp.cli`` installs :func:`handle_signal` for SIGINT and SIGTERM for the whole life of a command,
its shutdown included. What a signal does depends on where the command is:

* while it computes and stages its files: the request is recorded and raises
  :class:`KeyboardInterrupt`, so the command unwinds, its staging folder is removed, the previous set
  stays, and the exit code is 130;
* inside the swap of the staging folder into place (:func:`deferred`, used by
  :class:`~pus3sp.output.atomic.OutputFolder`): recorded only; the swap runs to its end, so the folder
  holds the old set or the new one, never half of each;
* once the new set is in place (:func:`completed`) or the command has ended (:func:`finish`):
  recorded only; the command finishes (exit 0 when it succeeded) and says that the set is complete.

The exception can land where Python ignores it (e.g. inside the fork hooks ``os.fork`` runs when the
figures are drawn in worker processes: "Exception ignored in: <function _releaseLock ...>"), and the
run would then go on and replace the output folder as if nothing had happened. So the point of no
return, the swap, checks the record first (:func:`requested`).
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

_requested = False
_deferring = 0
_finished = False
_completed: list[Path] = []


def request() -> None:
    """Record an interrupt request (called by the signal handler, before it raises)."""
    global _requested
    _requested = True


def clear() -> None:
    """Forget earlier requests, completed folders and the end of the previous command (at its start)."""
    global _requested, _finished
    _requested = False
    _finished = False
    _completed.clear()


def requested() -> bool:
    """True when an interrupt was requested since the last :func:`clear`."""
    return _requested


def check() -> None:
    """Raise KeyboardInterrupt if an interrupt was requested (even if its first exception was lost)."""
    if _requested:
        raise KeyboardInterrupt


def handle_signal(signum: int, frame: object) -> None:
    """The handler of SIGINT and SIGTERM: record the request; raise KeyboardInterrupt unless the command is
    inside a swap (:func:`deferred`), has its output set in place (:func:`completed`) or has ended
    (:func:`finish`)."""
    request()
    if _deferring or _completed or _finished:
        return
    raise KeyboardInterrupt


@contextmanager
def deferred() -> Iterator[None]:
    """A section a signal does not cut short: a request inside it is recorded only (see :func:`requested`)."""
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1


def completed(folder: Path) -> None:
    """Record that ``folder`` now holds this command's complete set (signals after this are recorded only)."""
    _completed.append(folder)
    del _completed[:-8]  # library use outside a command commits many folders: keep the record bounded


def completed_folders() -> list[Path]:
    """The output folders swapped in whole since the last :func:`clear`."""
    return list(_completed)


def finish() -> None:
    """Record that the command has ended: a later signal is recorded only (the shutdown is not cut short)."""
    global _finished
    _finished = True


def unraisable_hook(unraisable: Any) -> None:
    """``sys.unraisablehook`` while a command runs: a KeyboardInterrupt raised by :func:`handle_signal` where
    Python cannot propagate it (a weakref or import-lock callback, a ``__del__``) is not printed as a
    traceback: the request is recorded, and the output folder's swap acts on it (:func:`check`). Anything
    else goes to Python's own hook."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt) and _requested:
        return
    sys.__unraisablehook__(unraisable)
