"""``pus3sp view``: the case study in meshcat, live (loopback server) or as an offline HTML page."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

from pus3sp.errors import InputError, OutputError, ServerError
from pus3sp.model.mechanism import Mechanism
from pus3sp.params import RunConfig, load_config
from pus3sp.viewer.html_export import recording_visualizer, write_html
from pus3sp.viewer.scene import SceneOptions, ViewTrajectory, build_scene, case_study_trajectory
from pus3sp.viewer.server import LOOPBACK, MeshcatServer


def _check_writable(path: Path) -> str | None:
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        return f"--html {str(path)!r} is a directory"
    if not parent.is_dir():
        return f"--html {str(path)!r}: directory {str(parent)!r} does not exist"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"--html {str(path)!r}: directory {str(parent)!r} is not writable"
    return None


def run_view(args: argparse.Namespace) -> int:
    """Run ``pus3sp view`` (the URL on stdout, messages on stderr); errors are raised."""
    if getattr(args, "urdf", None) is not None or getattr(args, "motion", None) is not None:
        return _run_chain_view(args)
    server = _server_options(args)
    config = load_config(args.config) if args.config is not None else RunConfig()
    options = SceneOptions(forces=args.forces, speed=args.speed)
    if args.html is not None:
        problem = _check_writable(args.html)
        if problem:
            raise OutputError(problem)
    mech, traj = case_study_trajectory(config, dt=args.dt, forces=args.forces)
    if args.html is not None:
        return _export(args.html, mech, traj, options)
    return _serve(mech, traj, options, server)


def _server_options(args: argparse.Namespace) -> MeshcatServer:
    """The (not yet started) server of the live viewer, checked before any work; refuses server options
    with --html."""
    host, port, remote = getattr(args, "host", None), getattr(args, "port", None), getattr(args, "allow_remote", False)
    if args.html is not None:
        given = [name for name, v in (("--host", host), ("--port", port), ("--allow-remote", remote)) if v]
        if given:
            raise InputError(f"{', '.join(given)} apply to the live viewer, not to --html (an offline page)")
    return MeshcatServer(host=LOOPBACK if host is None else host, port=port or 0, allow_remote=remote)


def _export(path: Path, mech: Mechanism, traj: ViewTrajectory, options: SceneOptions) -> int:
    vis, window = recording_visualizer()
    info = build_scene(vis, mech, traj, options)
    write_html(path, window, title="pus3sp: 3PUS-S(P) case study")
    print(info.arrow_report(), file=sys.stderr)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB); open it in a browser (works offline)")
    return 0


def _serve(mech: Mechanism, traj: ViewTrajectory, options: SceneOptions, server: MeshcatServer) -> int:
    try:
        with server:  # SIGTERM arrives as KeyboardInterrupt (pus3sp.cli.main)
            info = build_scene(server.visualizer(), mech, traj, options)
            print(info.arrow_report(), file=sys.stderr)
            if server.warning:
                print(f"warning: {server.warning}", file=sys.stderr, flush=True)
            reach = f"listening on {server.listen_address}" if server.warning else "this machine only"
            print(f"meshcat viewer ({reach}): {server.web_url}", flush=True)
            print("serving; press Ctrl-C to stop", file=sys.stderr, flush=True)
            code = server.wait()
        raise ServerError(f"the meshcat server exited unexpectedly (code {code})")
    except KeyboardInterrupt:  # the server has been stopped by the context manager: a normal end
        print("stopped", file=sys.stderr)
        return 0


def _run_chain_view(args: argparse.Namespace) -> int:
    """``pus3sp view --urdf FILE --motion FILE``: any closed chain along a joint motion
    (:mod:`pus3sp.viewer.generic`)."""
    from pus3sp.closedchain.formats import load_closed_chain
    from pus3sp.errors import InputError
    from pus3sp.viewer.generic import build_chain_scene, chain_view_states

    if args.urdf is None or args.motion is None:
        raise InputError(
            "--urdf and --motion go together (--model is --urdf): the closed chain and its joint-space motion"
        )
    if args.html is not None:
        problem = _check_writable(args.html)
        if problem:
            raise OutputError(problem)
    with warnings.catch_warnings():  # a missing mesh is this command's error, not a warning
        warnings.simplefilter("ignore")
        chain = load_closed_chain(args.urdf, assemble=True, loops=getattr(args, "loops", None))
    if chain.missing_meshes:
        raise InputError(
            f"{str(args.urdf)!r}: cannot draw it: its mesh(es) {list(chain.missing_meshes)} are not found (beside the "
            "file, in its folder's ancestors, or in PUS3SP_MODEL_PATH)"
        )
    states = chain_view_states(chain, args.motion, args.dt)
    if args.html is not None:
        vis, window = recording_visualizer()
        build_chain_scene(vis, chain, states, args.speed)
        write_html(args.html, window, title=f"pus3sp: {args.urdf}")
        print(f"wrote {args.html} ({args.html.stat().st_size / 1e6:.1f} MB); open it in a browser (works offline)")
        return 0
    try:
        with MeshcatServer() as server:
            build_chain_scene(server.visualizer(), chain, states, args.speed)
            print(f"meshcat viewer (this machine only): {server.web_url}", flush=True)
            print("serving; press Ctrl-C to stop", file=sys.stderr, flush=True)
            code = server.wait()
        raise ServerError(f"the meshcat server exited unexpectedly (code {code})")
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
        return 0
