"""Interrupt requests (Ctrl-C, SIGTERM) that a swallowed exception cannot lose.

``pus3sp.cli`` turns both signals into :class:`KeyboardInterrupt` and records the request here. The
exception can land where Python ignores it (e.g. inside the fork hooks ``os.fork`` runs when the
figures are drawn in worker processes: "Exception ignored in: <function _releaseLock ...>"), and the
run would then go on and replace the output folder as if nothing had happened. So the point of no
return, the swap of a staging folder into the output folder
(:class:`~pus3sp.output.atomic.OutputFolder`), calls :func:`check` first.
"""

from __future__ import annotations

_requested = False


def request() -> None:
    """Record an interrupt request (called by the signal handler, before it raises)."""
    global _requested
    _requested = True


def clear() -> None:
    """Forget earlier requests (at the start of a command)."""
    global _requested
    _requested = False


def requested() -> bool:
    """True when an interrupt was requested since the last :func:`clear`."""
    return _requested


def check() -> None:
    """Raise KeyboardInterrupt if an interrupt was requested (even if its first exception was lost)."""
    if _requested:
        raise KeyboardInterrupt
