"""Shared pieces of the viewer tests."""

from __future__ import annotations

import signal

import pytest


def alarm_fixture(seconds: int):
    """An autouse fixture failing a test (instead of hanging) after ``seconds``: meshcat calls block
    forever on a dead server, a browser wait on a page that never becomes ready."""

    @pytest.fixture(autouse=True)
    def _timeout():
        def expire(signum, frame):
            raise TimeoutError(f"test exceeded {seconds} s")

        old = signal.signal(signal.SIGALRM, expire)
        signal.alarm(seconds)
        yield
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)

    return _timeout
