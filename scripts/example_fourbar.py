"""Example: a planar four-bar from parameters, its crank torque along a full turn, and its files.

python scripts/example_fourbar.py                  # prints the torque range and the checks
python scripts/example_fourbar.py --out out/fourbar   # also writes fourbar.urdf and crank.csv, then
                                                      # runs `pus3sp closed-chain` on them
python scripts/example_fourbar.py --html fourbar.html # and an offline animation (pus3sp view)
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from pus3sp.closedchain import JointMotion, trajectory_inverse_dynamics
from pus3sp.library import FourBarParams, build_fourbar, fourbar_urdf


def crank_law(t: np.ndarray):
    """One turn per second with a wobble: q = 2 pi t + 0.5 sin(2 pi t) [rad]."""
    w = 2 * math.pi
    t = np.asarray(t, dtype=float)[:, None]
    return w * t + 0.5 * np.sin(w * t), w + 0.5 * w * np.cos(w * t), -0.5 * w**2 * np.sin(w * t)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, help="folder for the URDF, the motion CSV and the command's output")
    parser.add_argument("--html", type=Path, help="write an offline animation page")
    args = parser.parse_args()

    params = FourBarParams()
    chain = build_fourbar(params)
    t = np.linspace(0.0, 1.0, 501)
    forces = trajectory_inverse_dynamics(chain, JointMotion.from_function(["crank"], t, crank_law))
    tau = forces.u[:, 0]
    print(
        f"four-bar: crank {params.crank.length} m, coupler {params.coupler.length} m, rocker {params.rocker.length} m"
    )
    print(f"crank torque over one turn: {tau.min():+.4f} .. {tau.max():+.4f} N m (valid: {forces.is_valid()})")
    print(f"pin force at C, in-plane, on the rocker: max {np.nanmax(np.abs(forces.loop_wrench('C')[:, [0, 2]])):.3f} N")
    print(f"not determined by any motion: {list(forces.undetermined)}; singular instants: {len(forces.singularities)}")
    if args.out is not None:
        from pus3sp.cli import main as pus3sp

        args.out.mkdir(parents=True, exist_ok=True)
        urdf = args.out / "fourbar.urdf"
        urdf.write_text(fourbar_urdf(params), encoding="utf-8")
        q, v, a = (x[:, 0] for x in crank_law(t))
        rows = ["t_s,q_crank,v_crank,a_crank"] + [
            ",".join(repr(float(x)) for x in (t[k], q[k], v[k], a[k])) for k in range(t.size)
        ]
        (args.out / "crank.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
        code = pus3sp(
            [
                "closed-chain",
                "--urdf",
                str(urdf),
                "--motion",
                str(args.out / "crank.csv"),
                "--out",
                str(args.out / "result"),
            ]
        )
        if code:
            return code
        if args.html is not None:
            return pus3sp(
                ["view", "--urdf", str(urdf), "--motion", str(args.out / "crank.csv"), "--html", str(args.html)]
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
