"""``pus3sp view``: the case study in meshcat, live (loopback server) or as an offline HTML page."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import meshcat

from pus3sp.errors import InputError, ModelError, OutputError, ServerError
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
    if getattr(args, "actuated", None) or getattr(args, "loops", None) or getattr(args, "no_passive", False):
        raise InputError(
            "--actuated, --loops and --no-passive go with --model FILE --motion FILE (a closed chain to animate)"
        )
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
    return _write_page(path, lambda vis: build_scene(vis, mech, traj, options), "pus3sp: 3PUS-S(P) case study")


def _write_page(path: Path, draw: Callable[[meshcat.Visualizer], Any], title: str) -> int:
    """Record the scene ``draw(vis)`` draws (it returns what it drew, with its ``arrow_report()``) into an
    offline page."""
    vis, window = recording_visualizer()
    info = draw(vis)
    write_html(path, window, title=title)
    print(info.arrow_report(), file=sys.stderr)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB); open it in a browser (works offline)")
    return 0


def _serve(mech: Mechanism, traj: ViewTrajectory, options: SceneOptions, server: MeshcatServer) -> int:
    return _serve_scene(server, lambda vis: build_scene(vis, mech, traj, options))


def _serve_scene(server: MeshcatServer, draw: Callable[[meshcat.Visualizer], Any]) -> int:
    """Serve the scene ``draw(vis)`` draws until Ctrl-C (or SIGTERM)."""
    try:
        with server:  # SIGTERM arrives as KeyboardInterrupt (pus3sp.cli.main)
            info = draw(server.visualizer())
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
    """``pus3sp view --model FILE --motion FILE``: any closed chain along a joint motion, with its actuator and
    cut force arrows computed as ``closed-chain`` computes them (:mod:`pus3sp.viewer.generic`)."""
    from pus3sp.closedchain.formats import load_closed_chain
    from pus3sp.closedchain.states import complete_states
    from pus3sp.viewer.generic import build_chain_scene, chain_view_forces, chain_view_motion

    if args.urdf is None or args.motion is None:
        raise InputError(
            "--urdf and --motion go together (--model is --urdf): the closed chain and its joint-space motion"
        )
    server = _server_options(args)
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
    if getattr(args, "actuated", None):
        from dataclasses import replace

        from pus3sp.commands.closed_chain import joint_list

        chain = replace(chain, actuated=joint_list(chain, args.actuated, "--actuated", Path(args.urdf)))
    motion = chain_view_motion(chain, args.motion, args.dt)
    notes: list[str] = []
    forces = None
    if args.forces and chain.actuated:
        try:
            forces = chain_view_forces(chain, motion, passive=not getattr(args, "no_passive", False))
        except ModelError as exc:  # e.g. actuators that do not match the motion: the page could still show it
            raise ModelError(f"{exc} (--no-forces draws the motion without forces)") from None
        states = forces.states
    else:
        if args.forces:
            notes.append(
                f"{args.urdf} declares no actuated joint (no <transmission>, no motor): no force to draw "
                "(--actuated J1,J2,... names them)."
            )
            print(f"note: {notes[-1]}", file=sys.stderr)
        states = complete_states(chain, motion)
    title = f"pus3sp: {Path(args.urdf).name}"

    def draw(vis: meshcat.Visualizer) -> Any:
        return build_chain_scene(vis, chain, states, args.speed, forces=forces, title=title, notes=notes)

    if args.html is not None:
        return _write_page(args.html, draw, f"pus3sp: {args.urdf}")
    return _serve_scene(server, draw)
