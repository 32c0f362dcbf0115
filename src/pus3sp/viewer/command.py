"""The ``pus3sp view`` subcommand: the case study in meshcat, live (loopback server) or as HTML."""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pus3sp.params import Config, ParameterError, load_config
from pus3sp.viewer.html_export import recording_visualizer, write_html
from pus3sp.viewer.scene import SceneOptions, ViewTrajectory, build_scene, case_study_trajectory
from pus3sp.viewer.server import MeshcatServer, ServerError

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_OUTPUT = 0, 1, 2, 3  # as the rest of the pus3sp command


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive finite number")
    return value


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``view`` to an argparse subparsers object; it dispatches to :func:`run_view`."""
    p = subparsers.add_parser(
        "view", help="show the case-study motion in meshcat (browser) or export it to HTML",
        description="Animate the case study in meshcat: both configurations, force arrows, cut joints. "
                    "Without --html: serve on 127.0.0.1 until Ctrl-C. With --html: write an offline page.")
    p.add_argument("--html", type=Path, metavar="FILE", help="write a self-contained HTML page and exit")
    p.add_argument("--config", type=Path, metavar="FILE", help="TOML configuration (default: the paper's values)")
    p.add_argument("--forces", action=argparse.BooleanOptionalAction, default=True,
                   help="draw the driving and middle-leg force arrows (default: yes)")
    p.add_argument("--speed", type=_positive_float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--dt", type=_positive_float, default=0.01,
                   help="time step of the animation samples [s] (default 0.01)")
    p.set_defaults(func=run_view)
    return p


def _check_writable(path: Path) -> str | None:
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        return f"--html {str(path)!r} is a directory"
    if not parent.is_dir():
        return f"--html {str(path)!r}: directory {str(parent)!r} does not exist"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"--html {str(path)!r}: directory {str(parent)!r} is not writable"
    return None


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Treat SIGTERM like Ctrl-C while serving, so the server is cleaned up either way."""
    def handler(signum, frame):
        raise KeyboardInterrupt
    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def run_view(args: argparse.Namespace) -> int:
    """Run ``pus3sp view``; returns the exit code (messages on stderr, the URL on stdout)."""
    try:
        config = load_config(args.config) if args.config is not None else Config()
        options = SceneOptions(forces=args.forces, speed=args.speed)
    except (ParameterError, ValueError) as exc:
        print(f"pus3sp view: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.html is not None:
        problem = _check_writable(args.html)
        if problem:
            print(f"pus3sp view: error: {problem}", file=sys.stderr)
            return EXIT_OUTPUT
    try:
        mech, traj = case_study_trajectory(config, dt=args.dt, forces=args.forces)
    except (ParameterError, ValueError) as exc:  # unreachable pose, singular sample, bad motion
        print(f"pus3sp view: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if args.html is not None:
        return _export(args.html, mech, traj, options)
    return _serve(mech, traj, options)


def _export(path: Path, mech, traj: ViewTrajectory, options: SceneOptions) -> int:
    vis, window = recording_visualizer()
    build_scene(vis, mech, traj, options)
    try:
        write_html(path, window, title="pus3sp: 3PUS-S(P) case study")
    except OSError as exc:
        print(f"pus3sp view: error: cannot write {str(path)!r}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_OUTPUT
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB); open it in a browser (works offline)")
    return EXIT_OK


def _serve(mech, traj: ViewTrajectory, options: SceneOptions) -> int:
    try:
        with _sigterm_as_interrupt(), MeshcatServer() as server:
            build_scene(server.visualizer(), mech, traj, options)
            print(f"meshcat viewer (this machine only): {server.web_url}", flush=True)
            print("serving; press Ctrl-C to stop", file=sys.stderr, flush=True)
            code = server.wait()
        print(f"pus3sp view: error: the meshcat server exited unexpectedly (code {code})", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:  # the server has been stopped by the context manager
        print("stopped", file=sys.stderr)
        return EXIT_OK
    except ServerError as exc:
        print(f"pus3sp view: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
