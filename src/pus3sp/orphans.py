"""Worker processes end with the process that started them.

A worker process (a figure drawn in a forked process, see :func:`pus3sp.output.figures.render_all`)
blocks on its task queue, or on the pipe its results go back through, until its parent reads or
closes it. When the parent is killed outright (``kill -9``: no handler runs, nothing is closed), the
other workers still hold the pipes open, so no read ever ends: without a watch they would stay
blocked for good, re-parented to PID 1. :func:`end_with_parent` starts a daemon thread that polls
``os.getppid()`` (portable: POSIX re-parents an orphan, so its parent id changes when the parent dies)
and ends the process at once when the parent is gone. (Dask's worker processes have their own watch:
a pipe from the parent whose end-of-file ends them.)
"""

from __future__ import annotations

import os
import signal
import threading
import time

#: Seconds between two looks at the parent (a worker outlives its parent by at most this long).
POLL_S = 0.2
#: Exit status of a worker that ended because its parent died.
ORPHAN_EXIT = 1


def end_with_parent(parent_pid: int, poll_s: float = POLL_S) -> None:
    """In a worker process: end it (``os._exit``) as soon as ``parent_pid`` is no longer its parent.

    Ends it at once if that is already so (the parent died before the worker got here)."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(ORPHAN_EXIT)

    if os.getppid() != parent_pid:
        os._exit(ORPHAN_EXIT)
    threading.Thread(target=watch, name="pus3sp-parent-watch", daemon=True).start()


def init_worker(parent_pid: int) -> None:
    """Initializer of a pool's worker process: end with ``parent_pid``, and leave Ctrl-C and SIGTERM to the
    parent (a Ctrl-C at the terminal reaches the whole process group; the parent stops its pool)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    end_with_parent(parent_pid)
