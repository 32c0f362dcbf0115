"""The viewer's server: listening address and port, and the Host-header check against DNS rebinding.

A DNS-rebinding attack makes a page of another site (``evil.example``, its name now resolving to
127.0.0.1) talk to the viewer: the browser then sends ``Host: evil.example:<port>`` and a matching
``Origin``. The raw requests below forge exactly those headers (no browser involved), so the tests
check what the server answers, byte for byte.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import textwrap
import urllib.request

import pytest

from pus3sp import cli
from pus3sp.errors import InputError, ServerError
from pus3sp.viewer.server import MeshcatServer, check_listen_address, host_header_allowed
from viewer_support import alarm_fixture, http_status, listening_sockets

_timeout = alarm_fixture(60)

SWITCHING = "HTTP/1.1 101 Switching Protocols"


def forbidden(status: str) -> bool:
    return status.startswith("HTTP/1.1 403")


@pytest.fixture(scope="module")
def server():
    with MeshcatServer() as s:
        yield s


def ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as s:
            s.bind(("::1", 0))
    except OSError:
        return False
    return True


def test_websocket_accepts_the_loopback_names_with_the_served_port(server):
    p = server.port
    names = ["127.0.0.1", "localhost", "LocalHost"] + (["[::1]"] if ipv6_loopback() else [])
    for name in names:
        assert http_status(p, f"{name}:{p}", origin=f"http://{name}:{p}") == SWITCHING, name
    assert http_status(p, f"127.0.0.1:{p}") == SWITCHING  # no Origin: a non-browser client


def test_websocket_refuses_a_forged_host_even_with_a_matching_origin(server):
    p = server.port
    for name in ("evil.example", "127.0.0.1.evil.example", "localhost.evil.example", "127.0.0.2"):
        status = http_status(p, f"{name}:{p}", origin=f"http://{name}:{p}")
        assert forbidden(status), (name, status)
    assert forbidden(http_status(p, "", origin=f"http://127.0.0.1:{p}"))  # no Host at all


def test_websocket_refuses_a_loopback_name_with_another_port(server):
    p = server.port
    other = p + 1 if p < 65535 else p - 1
    assert forbidden(http_status(p, f"127.0.0.1:{other}", origin=f"http://127.0.0.1:{other}"))
    assert forbidden(http_status(p, "127.0.0.1", origin="http://127.0.0.1"))  # no port means 80


def test_websocket_refuses_an_origin_other_than_the_host(server):
    p = server.port
    assert forbidden(http_status(p, f"127.0.0.1:{p}", origin=f"http://evil.example:{p}"))


def test_http_pages_refuse_a_forged_host(server):
    p = server.port
    for path in ("/static/", "/static/index.html", "/static/main.min.js"):
        assert forbidden(http_status(p, f"evil.example:{p}", path=path, upgrade=False)), path
        assert http_status(p, f"127.0.0.1:{p}", path=path, upgrade=False) == "HTTP/1.1 200 OK", path


def test_live_page_carries_the_overlay_script(server):
    page = urllib.request.urlopen(server.web_url, timeout=10).read().decode()
    assert "pus3sp-overlay" in page and "viewer.connect()" in page and 'src="main.min.js"' in page


@pytest.mark.parametrize(
    ("header", "served", "allowed"),
    [
        ("127.0.0.1:7000", "127.0.0.1", True),
        ("localhost:7000", "127.0.0.1", True),
        ("[::1]:7000", "127.0.0.1", True),
        ("127.0.0.1:7001", "127.0.0.1", False),
        ("127.0.0.1", "127.0.0.1", False),  # port 80
        ("evil.example:7000", "127.0.0.1", False),
        ("::1:7000", "127.0.0.1", False),  # an unbracketed IPv6 literal
        ("127.0.0.1:70x0", "127.0.0.1", False),
        ("", "127.0.0.1", False),
        ("192.168.1.5:7000", "127.0.0.1", False),
        ("192.168.1.5:7000", "192.168.1.5", True),
        ("myhost.lan:7000", "myhost.lan", True),
        ("MyHost.lan.:7000", "myhost.lan", True),
        ("evil.example:7000", "myhost.lan", False),
        ("192.168.1.5:7000", "0.0.0.0", True),  # every interface: an IP literal cannot be rebound
        ("[fe80::1]:7000", "::", True),
        ("evil.example:7000", "0.0.0.0", False),
        ("ourmachine:7000", "0.0.0.0", True),  # the machine's own name (own_names below)
    ],
)
def test_host_header_rules(header, served, allowed):
    assert host_header_allowed(header, served, 7000, own_names=("ourmachine",)) is allowed


def test_a_host_other_than_loopback_needs_allow_remote():
    for host in ("0.0.0.0", "192.168.1.5", "127.0.0.2", "example.org"):
        with pytest.raises(InputError, match="--allow-remote"):
            MeshcatServer(host=host)
    for host in ("127.0.0.1", "localhost", "::1", "[::1]"):
        check_listen_address(host, 0)


@pytest.mark.parametrize(("host", "port"), [("a b", 0), ("", 0), ("127.0.0.1", -1), ("127.0.0.1", 65536)])
def test_malformed_host_or_port_is_refused(host, port):
    with pytest.raises(InputError):
        check_listen_address(host, port, allow_remote=True)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_given_port_is_served_and_a_taken_one_is_a_clear_error():
    port = free_port()
    with MeshcatServer(port=port) as s:
        assert s.port == port and s.web_url == f"http://127.0.0.1:{port}/static/"
        assert (("127.0.0.1", port)) in listening_sockets(s.pid)
        with pytest.raises(ServerError, match=f"cannot listen on 127.0.0.1:{port}: Address already in use"):
            MeshcatServer(port=port).start()


def test_explicit_remote_host_is_served_with_a_warning_and_zmq_stays_on_loopback():
    # 127.0.0.2 is not one of the loopback names, so it takes the remote path, yet stays on this machine.
    with MeshcatServer(host="127.0.0.2", allow_remote=True) as s:
        p = s.port
        zmq_port = int(s.zmq_url.rsplit(":", 1)[1])
        assert listening_sockets(s.pid) == {("127.0.0.2", p), ("127.0.0.1", zmq_port)}
        assert s.web_url == f"http://127.0.0.2:{p}/static/"
        assert "no authentication" in s.warning and f"127.0.0.2:{p}" in s.warning
        with socket.create_connection(("127.0.0.2", p), timeout=10):
            pass
        assert MeshcatServer().warning is None


def test_view_refuses_a_remote_host_without_the_flag(capsys):
    assert cli.main(["view", "--host", "0.0.0.0", "--no-forces"]) == 2
    err = capsys.readouterr().err
    assert "--allow-remote" in err and "no authentication" in err


def test_view_refuses_server_options_with_html(tmp_path, capsys):
    assert cli.main(["view", "--html", str(tmp_path / "x.html"), "--port", "8000"]) == 2
    assert "--port" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()


@pytest.mark.parametrize("port", ["-1", "65536", "http"])
def test_view_refuses_a_bad_port(port, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.build_parser().parse_args(["view", "--port", port])
    assert exc.value.code == 2


def test_view_prints_the_no_authentication_warning_for_a_remote_host():
    port = free_port()
    code = textwrap.dedent(f"""
        import sys
        from pus3sp import cli
        sys.exit(cli.main(["view", "--no-forces", "--dt", "0.1", "--host", "127.0.0.2", "--allow-remote",
                           "--port", "{port}"]))
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert f"http://127.0.0.2:{port}/static/" in line, line
        proc.send_signal(2)  # SIGINT
        assert proc.wait(timeout=15) == 0
        err = proc.stderr.read()
        assert "warning" in err and "no authentication" in err and f"127.0.0.2:{port}" in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
        proc.stderr.close()
