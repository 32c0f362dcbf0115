"""Shared pieces of the viewer tests."""

from __future__ import annotations

import dataclasses
import os
import signal
import time
from pathlib import Path

import numpy as np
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


def listening_sockets(pid: int) -> set[tuple[str, int]]:
    """(address, port) of the TCP sockets in LISTEN state owned by process ``pid`` (from /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    return {s for s, inode in all_listening() if inode in inodes}


def all_listening() -> list[tuple[tuple[str, int], str]]:
    out = []
    for table, v6 in (("/proc/net/tcp", False), ("/proc/net/tcp6", True)):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] != "0A":  # LISTEN
                continue
            addr_hex, port_hex = f[1].split(":")
            if v6:
                raw = bytes.fromhex(addr_hex)
                words = [raw[i : i + 4][::-1] for i in range(0, 16, 4)]
                addr = ":".join(b"".join(words)[i : i + 2].hex() for i in range(0, 16, 2))
            else:
                addr = ".".join(str(b) for b in bytes.fromhex(addr_hex)[::-1])
            out.append(((addr, int(port_hex, 16)), f[9]))
    return out


def ports_listening() -> set[int]:
    return {port for (_, port), _ in all_listening()}


def wait_until(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.02)


def gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


def http_status(port: int, host_header: str, path: str = "/", origin: str | None = None, upgrade: bool = True) -> str:
    """The status line the server at 127.0.0.1:``port`` answers to a raw request carrying exactly the
    given Host (and Origin) headers: a websocket handshake (``upgrade``) or a plain GET."""
    import base64
    import socket

    lines = [f"GET {path} HTTP/1.1", f"Host: {host_header}"]
    if upgrade:
        key = base64.b64encode(os.urandom(16)).decode()
        lines += ["Upgrade: websocket", "Connection: Upgrade", f"Sec-WebSocket-Key: {key}", "Sec-WebSocket-Version: 13"]
    else:
        lines.append("Connection: close")
    if origin is not None:
        lines.append(f"Origin: {origin}")
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode("ascii"))
        data = b""
        while b"\r\n" not in data:
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
    return data.split(b"\r\n", 1)[0].decode("latin-1")


def with_gaps(traj, nan_at: slice, tiny_at: slice, tiny_key: str = "F4"):
    """The trajectory with no force at ``nan_at`` (flagged 'parallel', as at a parallel instant) and
    the ``tiny_key`` force scaled down to 1e-9 of itself at ``tiny_at``."""
    singular = traj.singular.copy()
    singular[nan_at] = "parallel"
    forces = []
    for s in traj.forces:
        v = s.vector.copy()
        v[nan_at] = np.nan
        if s.key == tiny_key:
            v[tiny_at] *= 1e-9
        forces.append(dataclasses.replace(s, vector=v))
    return dataclasses.replace(traj, singular=singular, forces=tuple(forces))


def track(info, node: str, prop: str) -> tuple[np.ndarray, np.ndarray]:
    """(key times in page seconds, values) of one animation track of ``node`` (path below /meshcat)."""
    from meshcat.path import Path as MPath

    clip = info.animation.clips[MPath(("meshcat", *node.split("/")))]
    tr = clip.tracks[prop]
    return np.array(tr.frames) / clip.fps, np.array(tr.values)
