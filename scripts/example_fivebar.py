"""Example: a planar five-bar (two actuated cranks) from parameters, and a motion into its parallel singularity.

python scripts/example_fivebar.py
"""

from __future__ import annotations

import math
import sys

import numpy as np

from pus3sp.closedchain import JointMotion, trajectory_inverse_dynamics
from pus3sp.library import FiveBarParams, build_fivebar


def main() -> int:
    params = FiveBarParams()
    chain = build_fivebar(params)
    t = np.linspace(0.0, 1.0, 501)
    w = 2 * math.pi

    def cranks(tt):
        tt = np.asarray(tt, dtype=float)[:, None]
        A = np.array([0.35, -0.3])
        return A * np.sin(w * tt), A * w * np.cos(w * tt), -A * w**2 * np.sin(w * tt)

    forces = trajectory_inverse_dynamics(chain, JointMotion.from_function(["crank1", "crank2"], t, cranks))
    print(f"five-bar, both cranks oscillating: torques {forces.u.min():+.3f} .. {forces.u.max():+.3f} N m")
    print(f"valid: {forces.is_valid()}, undetermined: {list(forces.undetermined)}")

    # Crank 1 held, the first distal link turned: the distal links align (a parallel singularity).
    wide = FiveBarParams(ground=0.3, crank_angles=(math.radians(140.0), math.radians(40.0)))
    chain = build_fivebar(wide)
    t = np.linspace(0.0, 0.7, 701)

    def distal(tt):
        tt = np.asarray(tt, dtype=float)[:, None]
        z = 0 * tt
        return np.hstack([z, -0.4 * tt]), np.hstack([z, z - 0.4]), np.hstack([z, z])

    forces = trajectory_inverse_dynamics(chain, JointMotion.from_function(["crank1", "distal1"], t, distal))
    for s in forces.singularities:
        print(f"singular instant at t = {s.t_s:.9f} s: {s.kind.value}, flagged samples {s.band_s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
