"""How far the prototype's parallel-singular surface is from zero torsion (docs/design.md).

    PYTHONPATH=src python scripts/singular_surface_torsion.py     # about 20 s of one core

For a tilt theta and a tilt azimuth psi of the platform (``pus3sp.studies.workspace``: R = Rz(psi) Ry(theta)
Rz(tau - psi)), the surface's torsion tau*(psi, theta) is the root in tau of the workspace map's singularity
measure (``evaluate_poses(...)["singularity"]``, det W over the product of W's column norms), found by
scipy's brentq in [-0.05, 0.05] rad to 1e-15 rad. Printed: the largest |tau*| over the azimuths (every
degree) and where it is largest and zero, per tilt, for the locked slide (d = d0) and the end stop; and, at
the case study's parallel instants, the motion's torsion beside tau* at the motion's own azimuth and tilt.
"""

from __future__ import annotations

import sys

import numpy as np
from scipy.optimize import brentq

import pus3sp
from pus3sp.motion.euler import rotation_zyz
from pus3sp.studies.workspace import evaluate_poses, orientation_angles

BRACKET = 0.05  # rad: the surface is within this of zero torsion for tilts up to 0.6 rad
TILTS = (0.1, 0.2, 0.3, 0.4, 0.5)
AZIMUTHS = np.radians(np.arange(0.0, 360.0, 1.0))


def surface_torsion(mech: pus3sp.Mechanism, azimuth: float, tilt: float, d: float, config: int) -> float:
    """tau* [rad]: the torsion at which the pose (azimuth, tilt, d) is parallel-singular (module docstring)."""

    def measure(tau: float) -> float:
        fields = evaluate_poses(
            mech, np.array([azimuth]), np.array([tilt]), np.array([tau]), np.array([d]), np.array([config])
        )
        return float(fields["singularity"][0])

    return float(brentq(measure, -BRACKET, BRACKET, xtol=1e-15))


def torsion_over_azimuths(mech: pus3sp.Mechanism, tilt: float, d: float, config: int) -> np.ndarray:
    """tau* at every degree of azimuth, shape (360,) [rad]."""
    return np.array([surface_torsion(mech, float(a), tilt, d, config) for a in AZIMUTHS])


def main() -> int:
    mech = pus3sp.build_mechanism(pus3sp.MechanismParams())
    law = mech.slide_law
    for d, config in ((law.d0, 1), (law.d_end_stop, 2)):
        print(f"configuration {config}, d = {d:.4g} m:")
        for tilt in TILTS:
            tau = torsion_over_azimuths(mech, tilt, d, config)
            top = np.round(np.degrees(AZIMUTHS[np.abs(tau) >= 0.999 * np.abs(tau).max()])).astype(int)
            zero = np.round(np.degrees(AZIMUTHS[np.abs(tau) <= 1e-12])).astype(int)
            print(
                f"  tilt {tilt:.1f} rad: max |tau*| = {np.abs(tau).max():.3g} rad at azimuths {top.tolist()} deg, "
                f"tau* = 0 at {zero.tolist()} deg"
            )
    study = pus3sp.CaseStudy()
    motion_law = pus3sp.CaseStudyLaw(study, mech.params)
    forces = pus3sp.inverse_dynamics(mech, motion_law, engine="fast")
    print("the case study's parallel instants:")
    for s in forces.singularities:
        if s.kind != "parallel":
            continue
        m = motion_law(np.array([s.t_s]))
        azimuth, tilt, torsion = orientation_angles(rotation_zyz(m.phi))[0]
        d, config = float(m.d[0]), int(m.config[0])
        there = surface_torsion(mech, azimuth, tilt, d, config)
        print(
            f"  t = {s.t_s:.6f} s (configuration {config}, d = {d:.4g} m): azimuth {np.degrees(azimuth):.2f} deg, "
            f"tilt {tilt:.4f} rad, torsion {torsion:.4g} rad; tau* there {there:.4g} rad"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
