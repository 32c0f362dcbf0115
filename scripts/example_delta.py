"""Example: a Delta robot from parameters; arm torques for a platform path, and its files for the command.

python scripts/example_delta.py
python scripts/example_delta.py --out out/delta   # writes delta.urdf, platform.csv and runs
                                                  # `pus3sp closed-chain --independent px,py,pz`
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from pus3sp.closedchain import JointMotion, trajectory_inverse_dynamics
from pus3sp.library import DeltaParams, build_delta, delta_urdf


def platform_law(t: np.ndarray):
    """A horizontal circle of 6 cm radius, once per second, rising by 2 cm [m from the home pose]."""
    w = 2 * math.pi
    t = np.asarray(t, dtype=float)[:, None]
    r = 0.06
    q = np.hstack([r * np.cos(w * t) - r, r * np.sin(w * t), 0.02 * t])
    v = np.hstack([-r * w * np.sin(w * t), r * w * np.cos(w * t), 0.02 + 0 * t])
    a = np.hstack([-r * w**2 * np.cos(w * t), -r * w**2 * np.sin(w * t), 0 * t])
    return q, v, a


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, help="folder for the URDF, the motion CSV and the command's output")
    args = parser.parse_args()
    params = DeltaParams()
    chain = build_delta(params)
    t = np.linspace(0.0, 1.0, 201)
    motion = JointMotion.from_function(["px", "py", "pz"], t, platform_law)
    forces = trajectory_inverse_dynamics(chain, motion)
    print(f"Delta robot: {chain.model.nv} tree joints, {chain.nc} closure rows, arms {list(forces.unknown)}")
    for i, arm in enumerate(forces.unknown):
        print(f"  {arm}: torque {forces.u[:, i].min():+.4f} .. {forces.u[:, i].max():+.4f} N m")
    print(
        f"  platform rotation stays {np.max(np.abs(forces.states.q[:, chain.v_indices(('rx', 'ry', 'rz'))])):.1e} rad"
    )
    print(f"  valid: {forces.is_valid()}, singular instants: {len(forces.singularities)}")
    if args.out is not None:
        from pus3sp.cli import main as pus3sp

        args.out.mkdir(parents=True, exist_ok=True)
        urdf = args.out / "delta.urdf"
        urdf.write_text(delta_urdf(params), encoding="utf-8")
        q, v, a = platform_law(t)
        names = [f"{c}_{j}" for j in ("px", "py", "pz") for c in ("q", "v", "a")]
        cols = [q[:, 0], v[:, 0], a[:, 0], q[:, 1], v[:, 1], a[:, 1], q[:, 2], v[:, 2], a[:, 2]]
        rows = [",".join(["t_s", *names])] + [
            ",".join(repr(float(x)) for x in (t[k], *(c[k] for c in cols))) for k in range(t.size)
        ]
        (args.out / "platform.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
        return pus3sp(
            [
                "closed-chain",
                "--urdf",
                str(urdf),
                "--motion",
                str(args.out / "platform.csv"),
                "--independent",
                "px,py,pz",
                "--out",
                str(args.out / "result"),
            ]
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
