"""The package's numerical thresholds, in one place.

Every classification of a sample (exactly singular, in a flagged band, well-conditioned) and every
acceptance check (closure, consistency, validity of a result) reads its threshold from a
:class:`Tolerances`; both dynamics engines use the same one, so they classify every sample alike.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    """Thresholds of the force problem and of the checks on its results.

    Attributes:
        singular_cond: 1-norm condition number of the platform's 6 x 6 wrench matrix above which a
            sample is treated as exactly singular (rank-deficient): its forces are a continuous limit
            or do not exist. Both engines use the wrench matrix, so they classify alike.
        band_cond: wrench-matrix condition number above which a sample next to a parallel
            singularity belongs to its flagged band (forces there are unbounded at the instant).
        well_conditioned_cond: condition number below which a sample counts as well-conditioned:
            force ranges and sizing numbers over these samples do not depend on how close a sample
            falls to a singularity.
        rcond: relative singular-value threshold of every rank-revealing solve and null space.
        consistency: |M^T b| / |b| below which a singular system is consistent (a removable
            singularity: a finite limit exists), above which it is a parallel singularity.
        loop: largest accepted closure residual of a state [m, m/s, m/s^2].
        force: largest accepted dynamics residual |A x - b| of a regular sample [N, N m].
        fd_step_s: time step of the finite differences d(A, b)/dt at a removable singularity [s].
        instant_s: precision to which singular instants are located in time [s].
        redundancy: relative size (to the largest) below which a singular value of the loop Jacobian, or
            an actuator's coupling to a cut force that no motion determines (relative to the whole loop
            Jacobian), is taken as zero: the model's data are rounded (a loop planar to 5.6e-8 rad in a
            file is planar), so such rows are redundant; the closure is met on the other rows and what
            those rows leave is reported as the data's closure defect.
    """

    singular_cond: float = 1e9
    band_cond: float = 3e3
    well_conditioned_cond: float = 300.0
    rcond: float = 1e-10
    consistency: float = 1e-8
    loop: float = 1e-9
    force: float = 1e-8
    fd_step_s: float = 1e-5
    instant_s: float = 1e-12
    redundancy: float = 1e-6


DEFAULT_TOLERANCES = Tolerances()
