"""Regenerate the committed prototype URDF, urdf/pus3sp.urdf, from the default parameters.

    python scripts/generate_urdf.py            # rewrite urdf/pus3sp.urdf
    python scripts/generate_urdf.py --check    # exit 1 if the committed file is stale

For another parameter set use the command line: ``pus3sp urdf --config my.toml -o my.urdf``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pus3sp.model.urdf import mechanism_urdf
from pus3sp.output.atomic import write_text_atomic
from pus3sp.params import MechanismParams

TARGET = Path(__file__).resolve().parent.parent / "urdf" / "pus3sp.urdf"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="only check that the committed file is current")
    args = parser.parse_args()
    text = mechanism_urdf(MechanismParams())
    if args.check:
        current = TARGET.read_text(encoding="utf-8") if TARGET.exists() else ""
        if current != text:
            print(f"{TARGET} is stale: run python scripts/generate_urdf.py", file=sys.stderr)
            return 1
        print(f"{TARGET} is current")
        return 0
    write_text_atomic(TARGET, text)
    print(f"wrote {TARGET}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
