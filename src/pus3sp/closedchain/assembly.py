"""The assembly check every reader runs: the two frames of each cut coincide at the reference configuration.

A reader (:mod:`pus3sp.closedchain.formats`) builds a tree, its loops and their constraints, then
calls :func:`check_assembled` at the configuration the file declares assembled. The gap is measured
by :func:`closure_gaps`; the message of a refused loop is the reader's (``describe``), in its
format's words, and defaults to :func:`default_gap_message`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import AXIAL_LOOP_TYPES, LoopJoint
from pus3sp.errors import ModelError


@dataclass(frozen=True)
class ClosureGap:
    """How far apart the two frames of one cut are at a configuration.

    Attributes:
        loop: the cut.
        gap: position of side 1's frame minus side 2's, in world axes [m], shape (3,) (a prismatic cut's: its
            part across the axis, the slide along it being free).
        turn: angle of the rotation between the two frames [rad]; 0.0 for a point (3-D) cut, whose
            frames may turn freely; for a revolute cut the angle between the two sides' axes.
    """

    loop: LoopJoint
    gap: np.ndarray
    turn: float

    @property
    def distance(self) -> float:
        """The length of :attr:`gap` [m]."""
        return float(np.linalg.norm(self.gap))


def closure_gaps(
    model: pin.Model, loops: Sequence[LoopJoint], constraints: Sequence[pin.RigidConstraintModel], q: np.ndarray
) -> tuple[ClosureGap, ...]:
    """The gap of every cut at configuration ``q`` (shape (nq,)), in loop order.

    ``constraints[k]`` is the ``pin.RigidConstraintModel`` of ``loops[k]`` (it carries the cut frames); the
    turn is measured for welds and prismatic cuts (the frames' relative rotation) and revolute cuts (the
    angle between the sides' axes; opposed axes are pi apart, though the hinge's rows vanish there too).
    """
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    out = []
    for lj, cm in zip(loops, constraints):
        oM1 = data.oMi[cm.joint1_id] * cm.joint1_placement
        oM2 = data.oMi[cm.joint2_id] * cm.joint2_placement
        gap = np.asarray(oM1.translation - oM2.translation, dtype=float)
        turn = 0.0
        if lj.type in ("fixed", "prismatic"):
            turn = float(np.linalg.norm(pin.log3(oM1.rotation.T @ oM2.rotation)))
        if lj.type in AXIAL_LOOP_TYPES:
            a = np.asarray(lj.axis, dtype=float)
            a = a / np.linalg.norm(a)
            a1, a2 = oM1.rotation @ a, oM2.rotation @ a
            if lj.type == "revolute":
                turn = float(np.arctan2(np.linalg.norm(np.cross(a1, a2)), float(a1 @ a2)))
            else:
                gap = gap - a1 * float(a1 @ gap)
        out.append(ClosureGap(lj, gap, turn))
    return tuple(out)


def default_gap_message(gap: ClosureGap, tolerance: float) -> str:
    """A format-neutral message for a cut whose frames do not coincide."""
    return (
        f"loop {gap.loop.name!r}: its two frames are {gap.distance:.3e} m (and {gap.turn:.3e} rad) apart at the "
        f"reference configuration (tolerance {tolerance:.1e})"
    )


def check_assembled(
    model: pin.Model,
    loops: Sequence[LoopJoint],
    constraints: Sequence[pin.RigidConstraintModel],
    reference_q: np.ndarray,
    tolerance: float,
    *,
    describe: Callable[[ClosureGap, float], str] = default_gap_message,
) -> None:
    """Check that the two frames of every cut coincide at ``reference_q`` (shape (nq,)).

    A cut is refused when its frames' positions are more than ``tolerance`` [m] apart or, for a weld,
    their orientations more than ``tolerance`` [rad]; the first refused cut, in loop order, is reported.

    Args:
        describe: the message of a refused cut, from its gap and the tolerance (each reader words it in
            its format's terms).

    Raises:
        ModelError: a cut whose frames do not coincide, with ``describe``'s message.
    """
    for gap in closure_gaps(model, loops, constraints, reference_q):
        if gap.distance > tolerance or gap.turn > tolerance:
            raise ModelError(describe(gap, tolerance))
