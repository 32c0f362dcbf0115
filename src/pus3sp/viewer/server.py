"""A meshcat server bound to the loopback interface by default, run as a child process.

The stock ``meshcat.servers.zmqserver`` listens for HTTP/websockets on all interfaces, accepts any
``Host`` header (a page on another site can reach it through DNS rebinding) and leaks its process
when the parent is killed. :class:`MeshcatServer` instead starts this module as a child
(``python -m pus3sp.viewer.server``) that

* binds ZMQ (the control channel) to 127.0.0.1 always, on a free port chosen by the kernel;
* binds HTTP/websockets to ``host`` (127.0.0.1 unless told otherwise: any name other than
  :data:`LOOPBACK_NAMES` needs ``allow_remote=True``, as the viewer has no authentication) on
  ``port`` (0: a free port chosen by the kernel, so no 6000/7000 collisions);
* answers only requests whose ``Host`` header names this server (:func:`host_header_allowed`):
  a loopback name (127.0.0.1, localhost, [::1]) or the explicitly served host, with the served
  port; anything else (a rebound DNS name) gets 403, the websocket included. The websocket also
  keeps tornado's check that ``Origin`` matches ``Host``;
* serves the viewer page with the pus3sp overlay (:mod:`pus3sp.viewer.overlay`) at ``/static/``;
* asks the kernel to SIGKILL it when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``);
* sends a late-connecting browser the scene with every animation *after* the objects, so tracks
  bound to ``<object>`` nodes (colour switches) find their targets.

Use it as a context manager; the child is terminated (then killed) and reaped on exit.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import io
import ipaddress
import os
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import meshcat

from pus3sp.errors import InputError, ServerError

LOOPBACK = "127.0.0.1"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")  # served without --allow-remote
WILDCARD_HOSTS = ("0.0.0.0", "::")  # every interface
NO_AUTH_WARNING = (
    "the viewer has no authentication: anyone who can reach {address} can watch the scene "
    "(serve on 127.0.0.1, the default, unless you need another machine to see it)"
)
PR_SET_PDEATHSIG = 1
START_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 5.0


def _bare(host: str) -> str:
    """``host`` without IPv6 brackets, lower case, no trailing dot."""
    h = host.strip().lower()
    if h.startswith("[") and h.endswith("]"):
        h = h[1:-1]
    return h.rstrip(".") if h != "." else h


def is_loopback_name(host: str) -> bool:
    """True for the names served without ``allow_remote``: 127.0.0.1, localhost, ::1."""
    return _bare(host) in LOOPBACK_NAMES


def check_listen_address(host: str, port: int, allow_remote: bool = False) -> None:
    """Refuse (:class:`InputError`) a malformed host or port, or a non-loopback host without ``allow_remote``."""
    bare = _bare(host)
    if not bare or any(c.isspace() or c in "/?#@" for c in bare):
        raise InputError(f"--host {host!r} is not a host name or IP address")
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise InputError(f"--port {port!r} must be an integer in 0-65535 (0: a free port chosen by the system)")
    if not is_loopback_name(bare) and not allow_remote:
        raise InputError(
            f"--host {host!r} is not a loopback name ({', '.join(LOOPBACK_NAMES)}): the viewer has no "
            "authentication, so serving beyond this machine needs --allow-remote as well"
        )


def url_host(host: str) -> str:
    """``host`` as it appears in a URL (IPv6 literals in brackets)."""
    bare = _bare(host)
    return f"[{bare}]" if ":" in bare else bare


def _is_ip_literal(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def host_header_allowed(header: str, served_host: str, port: int, own_names: tuple[str, ...] = ()) -> bool:
    """Whether a request's ``Host`` header names this server (the DNS-rebinding check).

    Allowed: a loopback name (127.0.0.1, localhost, [::1]) or the served host itself, with the
    served ``port`` (a header without a port means 80). A server on every interface (0.0.0.0 or ::)
    also answers any IP literal (an IP address cannot be rebound, no DNS is involved) and the
    machine's own names ``own_names``. Any other name (e.g. an attacker's domain rebound to
    127.0.0.1) is refused.
    """
    h = header.strip()
    if not h:
        return False
    if h.startswith("["):
        name, sep, rest = h[1:].partition("]")
        if not sep or (rest and not rest.startswith(":")):
            return False
        port_text = rest[1:] if rest else ""
    elif h.count(":") == 1:
        name, _, port_text = h.partition(":")
    elif ":" in h:
        return False  # an unbracketed IPv6 literal is not a valid Host header
    else:
        name, port_text = h, ""
    if port_text:
        if not port_text.isdigit():
            return False
        header_port = int(port_text)
    else:
        header_port = 80
    if header_port != port:
        return False
    name = _bare(name)
    served = _bare(served_host)
    if name in LOOPBACK_NAMES or name == served:
        return True
    if served in WILDCARD_HOSTS:
        return _is_ip_literal(name) or name in {_bare(n) for n in own_names if n}
    return False


class MeshcatServer:
    """A meshcat server in a child process (loopback only by default); a context manager.

    Args:
        host: the HTTP/websocket listening address; a name other than :data:`LOOPBACK_NAMES`
            (e.g. ``0.0.0.0``) is refused unless ``allow_remote`` (:class:`InputError`).
        port: the HTTP/websocket port; 0 lets the system choose a free one.

    Attributes (valid while running): ``zmq_url`` (``tcp://127.0.0.1:<port>``), ``web_url``
    (``http://<host>:<port>/static/``; 127.0.0.1 for a server on every interface), ``port``,
    ``listen_address`` (``<host>:<port>``), ``pid``.
    """

    def __init__(
        self,
        host: str = LOOPBACK,
        port: int = 0,
        allow_remote: bool = False,
        start_timeout_s: float = START_TIMEOUT_S,
    ) -> None:
        check_listen_address(host, port, allow_remote)
        self.host = _bare(host)
        self.requested_port = port
        self.remote = not is_loopback_name(host)
        self.start_timeout_s = start_timeout_s
        self.zmq_url = ""
        self.web_url = ""
        self.port = 0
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
            "--port",
            str(self.requested_port),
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
        self.port = int(lines["port"])

    @property
    def listen_address(self) -> str:
        """``<host>:<port>`` the HTTP/websocket server listens on."""
        return f"{url_host(self.host)}:{self.port}"

    @property
    def warning(self) -> str | None:
        """The no-authentication warning for a server reachable beyond the loopback names, else None."""
        if not self.remote:
            return None
        return NO_AUTH_WARNING.format(address=f"http://{self.listen_address}/")

    def _read_urls(self) -> dict[str, str]:
        assert self._proc is not None and self._proc.stdout is not None
        found: dict[str, str] = {}
        deadline = time.monotonic() + self.start_timeout_s
        buf = b""
        with selectors.DefaultSelector() as sel:
            sel.register(self._proc.stdout, selectors.EVENT_READ)
            while len(found) < 3:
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
                    if sep and key == "error":
                        self._proc.wait(timeout=STOP_TIMEOUT_S)
                        raise ServerError(value)
                    if sep and key in ("zmq_url", "web_url", "port"):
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
            raise ServerError(f"prctl(PR_SET_PDEATHSIG) failed: {os.strerror(err)}")
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _make_bridge(host: str, port: int):  # -> ZMQWebSocketBridge subclass instance
    """The bridge: ZMQ on 127.0.0.1, HTTP/websockets on ``host:port`` behind the Host-header check.

    Raises OSError when ``host:port`` cannot be bound."""
    import tornado.httpserver
    import tornado.ioloop
    import tornado.netutil
    import tornado.web
    import zmq
    from meshcat.servers.tree import SceneTree, walk
    from meshcat.servers.zmqserver import (
        VIEWER_ROOT,
        StaticFileHandlerNoCache,
        WebSocketHandler,
        ZMQWebSocketBridge,
    )

    from pus3sp.viewer.overlay import live_page

    own_names = (socket.gethostname(), socket.getfqdn())
    page = live_page().encode("utf-8")

    def guard(handler: tornado.web.RequestHandler, bridge: GuardedBridge) -> None:
        value = handler.request.headers.get("Host", "")
        if not host_header_allowed(value, host, bridge.fileserver_port, own_names):
            print(f"refused a request with Host {value!r} (not a name of this server)", file=sys.stderr)
            raise tornado.web.HTTPError(403, reason="Host not allowed")

    class GuardedPage(tornado.web.RequestHandler):
        def initialize(self, bridge: GuardedBridge) -> None:
            self.bridge = bridge

        def prepare(self) -> None:
            guard(self, self.bridge)

        def get(self, *_: str) -> None:
            self.set_header("Content-Type", "text/html; charset=utf-8")
            self.set_header("Cache-Control", "no-store, no-cache, must-revalidate, max-age=0")
            self.write(page)

    class GuardedStatic(StaticFileHandlerNoCache):
        def initialize(self, bridge: GuardedBridge, **kwargs: Any) -> None:
            self.bridge = bridge
            super().initialize(**kwargs)

        def prepare(self) -> None:
            guard(self, self.bridge)

    class GuardedSocket(WebSocketHandler):
        def prepare(self) -> None:  # before the upgrade; tornado then checks Origin against Host
            guard(self, self.bridge)

    class GuardedBridge(ZMQWebSocketBridge):
        """The stock bridge with ZMQ on loopback, HTTP on ``host:port``, the Host check, the overlay page
        and animations sent last."""

        def __init__(self) -> None:  # the parent's __init__ would listen on all interfaces
            self.host = host
            self.fileserver_port = port
            self.websocket_pool: set[Any] = set()
            self.app = self.make_app()
            self.ioloop = tornado.ioloop.IOLoop.current()
            self.zmq_socket, self.zmq_stream, _ = self.setup_zmq(f"tcp://{LOOPBACK}:*")
            self.zmq_url = self.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
            sockets = tornado.netutil.bind_sockets(port, address=host)
            self.http_server = tornado.httpserver.HTTPServer(self.app)
            self.http_server.add_sockets(sockets)
            self.fileserver_port = sockets[0].getsockname()[1]
            shown = LOOPBACK if host in WILDCARD_HOSTS else host
            self.web_url = f"http://{url_host(shown)}:{self.fileserver_port}/static/"
            self.tree = SceneTree()

        def make_app(self) -> tornado.web.Application:
            return tornado.web.Application(
                [
                    (r"/static/(|index\.html)", GuardedPage, {"bridge": self}),
                    (r"/static/(.*)", GuardedStatic, {"bridge": self, "path": VIEWER_ROOT}),
                    (r"/", GuardedSocket, {"bridge": self}),
                ]
            )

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

    return GuardedBridge()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="meshcat server bound to one address (child process)")
    parser.add_argument("--host", default=LOOPBACK)
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--parent-pid", type=int, required=True)
    args = parser.parse_args(argv)
    _die_with_parent(args.parent_pid)
    signal.signal(signal.SIGTERM, lambda *_: os._exit(0))
    try:
        bridge = _make_bridge(args.host, args.port)
    except OSError as err:
        reason = err.strerror or str(err)
        print(f"error=cannot listen on {url_host(args.host)}:{args.port}: {reason}", flush=True)
        sys.exit(1)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    print(f"port={bridge.fileserver_port}", flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


if __name__ == "__main__":
    main()
