"""A meshcat server bound to the loopback interface only, run as a child process.

The stock ``meshcat.servers.zmqserver`` listens for HTTP/websockets on all interfaces and leaks
its process when the parent is killed. :class:`MeshcatServer` instead starts this module as a
child (``python -m pus3sp.viewer.server``) that

* binds ZMQ and HTTP to 127.0.0.1 on free ports chosen by the kernel (no 6000/7000 collisions),
* asks the kernel to SIGKILL it when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``),
* sends a late-connecting browser the scene with every animation *after* the objects, so tracks
  bound to ``<object>`` nodes (colour switches) find their targets.

Use it as a context manager; the child is terminated (then killed) and reaped on exit.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import io
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import meshcat

from pus3sp.errors import ServerError

LOOPBACK = "127.0.0.1"
PR_SET_PDEATHSIG = 1
START_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 5.0


class MeshcatServer:
    """A loopback-only meshcat server in a child process; a context manager.

    Attributes (valid while running): ``zmq_url`` (``tcp://127.0.0.1:<port>``), ``web_url``
    (``http://127.0.0.1:<port>/static/``), ``pid``.
    """

    def __init__(self, host: str = LOOPBACK, start_timeout_s: float = START_TIMEOUT_S) -> None:
        self.host = host
        self.start_timeout_s = start_timeout_s
        self.zmq_url = ""
        self.web_url = ""
        self._proc: subprocess.Popen[bytes] | None = None
        self._log: io.BufferedRandom | None = None

    @property
    def pid(self) -> int:
        if self._proc is None:
            raise ServerError("the server is not running")
        return self._proc.pid

    def __enter__(self) -> MeshcatServer:
        self.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    def start(self) -> None:
        """Start the child and wait (at most ``start_timeout_s``) for its two URLs."""
        if self._proc is not None:
            raise ServerError("the server is already running")
        self._log = tempfile.TemporaryFile()
        cmd = [
            sys.executable,
            "-u",
            "-m",
            "pus3sp.viewer.server",
            "--host",
            self.host,
            "--parent-pid",
            str(os.getpid()),
        ]
        try:
            self._proc = subprocess.Popen(
                cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=self._log, env=_child_env()
            )
        except BaseException:
            self._log.close()
            self._log = None
            raise
        try:
            lines = self._read_urls()
        except BaseException:
            self.stop()
            raise
        self.zmq_url, self.web_url = lines["zmq_url"], lines["web_url"]

    def _read_urls(self) -> dict[str, str]:
        assert self._proc is not None and self._proc.stdout is not None
        found: dict[str, str] = {}
        deadline = time.monotonic() + self.start_timeout_s
        buf = b""
        with selectors.DefaultSelector() as sel:
            sel.register(self._proc.stdout, selectors.EVENT_READ)
            while len(found) < 2:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise ServerError(
                        f"the meshcat server did not start within {self.start_timeout_s} s{self._stderr_tail()}"
                    )
                if not sel.select(timeout=left):
                    continue
                chunk = os.read(self._proc.stdout.fileno(), 4096)
                if not chunk:
                    code = self._proc.wait(timeout=STOP_TIMEOUT_S)
                    raise ServerError(
                        f"the meshcat server exited with code {code} before it was ready{self._stderr_tail()}"
                    )
                buf += chunk
                *done, buf = buf.split(b"\n")
                for line in done:
                    key, sep, value = line.decode("utf-8", "replace").strip().partition("=")
                    if sep and key in ("zmq_url", "web_url"):
                        found[key] = value
        return found

    def _stderr_tail(self) -> str:
        if self._log is None:
            return ""
        self._log.seek(0)
        text = self._log.read().decode("utf-8", "replace").strip()
        return f":\n{text[-2000:]}" if text else ""

    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def wait(self) -> int:
        """Block until the server exits (e.g. killed from outside); its exit code."""
        if self._proc is None:
            raise ServerError("the server is not running")
        return self._proc.wait()

    def visualizer(self) -> meshcat.Visualizer:
        """A new ``meshcat.Visualizer`` connected to this server (its greeting is not printed)."""
        if not self.alive():
            raise ServerError("the server is not running")
        with contextlib.redirect_stdout(io.StringIO()):
            return meshcat.Visualizer(zmq_url=self.zmq_url)

    def stop(self) -> None:
        """Terminate the child (SIGTERM, then SIGKILL after STOP_TIMEOUT_S) and reap it. Idempotent."""
        proc, self._proc = self._proc, None
        if proc is not None:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=STOP_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            if proc.stdout is not None:
                proc.stdout.close()
        if self._log is not None:
            self._log.close()
            self._log = None


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[2])  # make the package importable in the child
    env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH", "")) if p)
    return env


# --- child side -------------------------------------------------------------------------------


def _die_with_parent(parent_pid: int) -> None:
    """SIGKILL this process when its parent dies (Linux); exit now if it already has."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
            err = ctypes.get_errno()
            raise OSError(err, f"prctl(PR_SET_PDEATHSIG) failed: {os.strerror(err)}")
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _make_bridge(host: str):  # -> ZMQWebSocketBridge subclass instance
    import tornado.httpserver
    import tornado.ioloop
    import tornado.netutil
    import zmq
    from meshcat.servers.tree import SceneTree, walk
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    class LoopbackBridge(ZMQWebSocketBridge):
        """The stock bridge with both sockets on ``host`` and animations sent last."""

        def __init__(self) -> None:  # the parent's __init__ would listen on all interfaces
            self.host = host
            self.websocket_pool: set[Any] = set()
            self.app = self.make_app()
            self.ioloop = tornado.ioloop.IOLoop.current()
            self.zmq_socket, self.zmq_stream, _ = self.setup_zmq(f"tcp://{host}:*")
            self.zmq_url = self.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
            sockets = tornado.netutil.bind_sockets(0, address=host)
            self.http_server = tornado.httpserver.HTTPServer(self.app)
            self.http_server.add_sockets(sockets)
            self.fileserver_port = sockets[0].getsockname()[1]
            self.web_url = f"http://{host}:{self.fileserver_port}/static/"
            self.tree = SceneTree()

        def send_scene(self, websocket) -> None:
            animations = []
            for node in walk(self.tree):
                if node.object is not None:
                    websocket.write_message(node.object, binary=True)
                for p in node.properties:
                    websocket.write_message(p, binary=True)
                if node.transform is not None:
                    websocket.write_message(node.transform, binary=True)
                if node.animation is not None:
                    animations.append(node.animation)
            for a in animations:
                websocket.write_message(a, binary=True)

    return LoopbackBridge()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="meshcat server bound to one address (child process)")
    parser.add_argument("--host", default=LOOPBACK)
    parser.add_argument("--parent-pid", type=int, required=True)
    args = parser.parse_args(argv)
    _die_with_parent(args.parent_pid)
    signal.signal(signal.SIGTERM, lambda *_: os._exit(0))
    bridge = _make_bridge(args.host)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


if __name__ == "__main__":
    main()
