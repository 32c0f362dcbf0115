"""``pus3sp urdf``: the URDF of a parameter set."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pus3sp.commands.common import run_config
from pus3sp.model.urdf import mechanism_urdf
from pus3sp.output.atomic import write_text_atomic


def run_urdf_command(args: argparse.Namespace) -> int:
    text = mechanism_urdf(run_config(args.config).mechanism)
    if args.output == "-":
        sys.stdout.write(text)
    else:
        print(f"wrote {write_text_atomic(Path(args.output), text)}")
    return 0
