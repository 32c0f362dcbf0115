"""The ``pus3sp`` command: ``case-study | urdf | view | simulate | closed-chain``.

Building the parser imports nothing heavy: each subcommand's module (Pinocchio, matplotlib, meshcat)
is imported only when that subcommand runs, so ``pus3sp --help`` and ``--version`` answer at once
and Ctrl-C works from the first instant. Subcommands raise; :func:`main` alone turns an error into
an exit code, from :data:`pus3sp.errors.EXIT_CODES`:

====  ===========================================================================
code  meaning
====  ===========================================================================
0     success
1     a simulation or the viewer's server failed
2     bad input: configuration, URDF, motion, option, unreachable pose, singularity
3     an output file or folder cannot be written
130   interrupted (Ctrl-C or SIGTERM); the previous output is left as it was
====  ===========================================================================
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from pus3sp import __version__
from pus3sp.errors import EXIT_INTERRUPTED, Pus3spError, exit_code


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive finite number")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number")
    return value


def _handler(target: str) -> Callable[[argparse.Namespace], int]:
    """A subcommand's handler ``"module:function"``, imported when it runs."""
    module, _, name = target.partition(":")

    def run(args: argparse.Namespace) -> int:
        return int(getattr(importlib.import_module(module), name)(args))

    return run


def _add_case_study(sub: argparse._SubParsersAction) -> None:
    cs = sub.add_parser(
        "case-study",
        help="the paper's case study: forces in both configurations",
        description="Inverse dynamics along the paper's case-study motion (configuration 1 "
        "before t_switch = 2 s, configuration 2 after). Writes case_study.csv, "
        "case_study_columns.json, summary.json and the Figs. 3-7 PNGs.",
    )
    cs.add_argument("--config", metavar="FILE", help="TOML file with [mechanism] and [case_study] tables")
    cs.add_argument("--out", metavar="DIR", default="out/case_study", help="output folder (default: %(default)s)")
    cs.add_argument(
        "--dt",
        type=_positive_float,
        default=None,
        help="sample spacing [s]; must divide t_switch and t_end (default 1e-3, or the config's)",
    )
    cs.add_argument(
        "--engine",
        choices=("reference", "fast"),
        default="reference",
        help="reference: Pinocchio RNEA + loop closures (any rod mass); fast: batched numpy "
        "Newton-Euler of the platform, massless rods, same results (default: %(default)s)",
    )
    cs.add_argument("--jobs", type=int, default=1, help="worker processes for --engine fast (default: 1)")
    cs.add_argument(
        "--stream",
        action="store_true",
        help="long runs: stream the CSV chunk by chunk with bounded memory (no figures; "
        "summary.json lists the singular instants only)",
    )
    cs.set_defaults(func=_handler("pus3sp.commands.case_study:run_case_study_command"))


def _add_urdf(sub: argparse._SubParsersAction) -> None:
    ur = sub.add_parser(
        "urdf",
        help="write the URDF of a parameter set",
        description="Write the mechanism of a parameter set as a URDF tree with <loop_joint> cuts "
        "and <transmission> actuators (the file the model is built from).",
    )
    ur.add_argument(
        "--config",
        metavar="FILE",
        help="TOML file whose [mechanism] table sets the parameters (default: the paper's prototype)",
    )
    ur.add_argument(
        "-o",
        "--output",
        default="-",
        metavar="FILE",
        help="the URDF file to write, or - for standard output (default: -)",
    )
    ur.set_defaults(func=_handler("pus3sp.commands.urdf:run_urdf_command"))


def _add_view(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="show the case-study motion in meshcat (browser) or export it to HTML",
        description="Animate the case study in meshcat: both configurations, force arrows, cut joints. "
        "Without --html: serve on 127.0.0.1 until Ctrl-C. With --html: write an offline page.",
    )
    p.add_argument("--html", type=Path, metavar="FILE", help="write a self-contained HTML page and exit")
    p.add_argument("--config", type=Path, metavar="FILE", help="TOML configuration (default: the paper's values)")
    p.add_argument(
        "--forces",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="draw the driving and middle-leg force arrows (default: yes)",
    )
    p.add_argument("--speed", type=_positive_float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument(
        "--dt", type=_positive_float, default=0.01, help="time step of the animation samples [s] (default 0.01)"
    )
    p.add_argument("--urdf", type=Path, metavar="FILE", help="animate this closed chain instead (needs --motion)")
    p.add_argument("--motion", type=Path, metavar="FILE", help="joint-space motion CSV for --urdf (as closed-chain)")
    p.set_defaults(func=_handler("pus3sp.commands.view:run_view"))


SIMULATE_DESCRIPTION = """Forward simulation of the 3PUS-S(P) with the force-triggered middle slide (paper Fig. 2).

replay (default, window 1.9-2.5 s): the case study's inverse-dynamics loads replayed open
loop. It writes simulation.csv, events.json, loads.csv (the replayed profile),
law_check.csv (the joint-law regime and consistency of every inverse-dynamics sample),
tracking.png and regime.png.
shock: a force pulse on the held platform, with the switchable slide and with the slide
permanently locked. It writes simulation.csv and events.json (switchable slide),
simulation_locked.csv, shock_comparison.csv, shock.png, tracking.png and regime.png.

--loads replaces the replayed profile with a CSV of columns t_s, Fd1_N, Fd2_N, Fd3_N,
F_ext_N (a repeated t_s marks a jump). --start-state gives a JSON {"q": [...], "v": [...]}
start state (13 entries each).

Impacts at the stops (relock at d0, the end stop) are rigid and perfectly plastic: the slide's
velocity jumps to zero with the momentum-consistent impulse; the kinetic energy lost is reported.
"""


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="forward simulation with the force-triggered slide",
        description=SIMULATE_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=Path("out/simulation"), help="output folder (default: %(default)s)")
    p.add_argument("--config", type=Path, default=None, help="TOML configuration (mechanism, case study)")
    p.add_argument("--scenario", choices=("replay", "shock"), default="replay", help="default: %(default)s")
    p.add_argument("--t0", type=_finite_float, default=None, help="start time [s] (replay: 1.9; shock: 0)")
    p.add_argument("--t1", type=_finite_float, default=None, help="end time [s] (replay: 2.5; shock: 0.6)")
    p.add_argument(
        "--dt", type=_positive_float, default=1e-3, help="rk4 step / largest adaptive step [s] (default: %(default)s)"
    )
    p.add_argument(
        "--integrator",
        choices=("rk4", "adaptive"),
        default=None,
        help="rk4: fixed step --dt; adaptive: Dormand-Prince 5(4) with error control, largest step "
        "--dt (default: rk4 for replay, adaptive for shock, whose stiff servos and impacts "
        "need step control)",
    )
    p.add_argument("--loads", type=Path, default=None, help="replay: CSV load profile to apply instead")
    p.add_argument("--start-state", type=Path, default=None, help="replay: JSON start state {q, v}")
    p.set_defaults(func=_handler("pus3sp.commands.simulate:run_simulate"))


CLOSED_CHAIN_DESCRIPTION = """Inverse dynamics of any closed chain described by a URDF (docs/closedchain.md).

The URDF is a tree whose loops are cut by <loop_joint> elements (type spherical, or fixed for a
weld) and whose actuated joints are named by <transmission> elements; its zero configuration must
be assembled. The motion CSV has t_s [s] and, for each independent joint J (the actuated ones, or
--independent), q_J [rad or m] and optionally v_J and a_J (a quintic spline supplies missing
derivatives). Writes DIR/inverse_dynamics.csv (t_s, tau_<actuated joint>, q_<tree joint>, cond,
singular, loop_residual_m, <loop>_fx_N, _fy_N, _fz_N: the force on link2's body from link1's in
world axes; empty cells where no number is determined) and DIR/summary.json (singular instants,
undetermined cut forces, residuals).
"""


def _add_closed_chain(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "closed-chain",
        help="inverse dynamics of any closed chain given as a URDF",
        description=CLOSED_CHAIN_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--urdf", required=True, metavar="FILE", help="URDF with <loop_joint> and <transmission>")
    p.add_argument("--motion", required=True, metavar="FILE", help="joint-space motion CSV")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--independent",
        metavar="J1,J2,...",
        default=None,
        help="the joints the motion gives (default: the actuated joints)",
    )
    p.add_argument(
        "--gravity",
        type=_finite_float,
        nargs=3,
        metavar=("GX", "GY", "GZ"),
        default=[0.0, 0.0, -9.81],
        help="gravity in world axes [m/s^2] (default: 0 0 -9.81)",
    )
    p.set_defaults(func=_handler("pus3sp.commands.closed_chain:run_closed_chain"))


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser (imports nothing heavy)."""
    parser = argparse.ArgumentParser(
        prog="pus3sp",
        description="Closed-chain inverse dynamics of the 3PUS-S(P) metamorphic parallel mechanism.",
        epilog="exit codes: 0 success, 1 simulation or server failure, 2 bad input, 3 output not writable, "
        "130 interrupted",
    )
    parser.add_argument("--version", action="version", version=f"pus3sp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in (_add_case_study, _add_urdf, _add_view, _add_simulate, _add_closed_chain):
        add(sub)
    return parser


@contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt, as Ctrl-C does, so both unwind and clean up alike."""

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (e.g. called from a test runner's worker): leave it
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit code (see the module docstring)."""
    try:
        with _terminate_as_interrupt():
            args = build_parser().parse_args(argv)
            return int(args.func(args))
    except KeyboardInterrupt:
        print("pus3sp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Pus3spError as exc:
        print(f"pus3sp: error: {exc}", file=sys.stderr)
        return exit_code(exc)
    except BrokenPipeError:  # output piped into e.g. `head`: stop quietly, as Unix tools do
        sys.stdout = open(os.devnull, "w")
        return 0


if __name__ == "__main__":
    sys.exit(main())
