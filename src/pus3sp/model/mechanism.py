"""The 3PUS-S(P) as a :class:`~pus3sp.closedchain.chain.ClosedChain`, with its joint indices."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.errors import URDFError
from pus3sp.model.geometry import LEGS
from pus3sp.model.slide_law import SlideLaw
from pus3sp.model.urdf import mechanism_urdf
from pus3sp.params import MechanismParams

MIDDLE_JOINTS = ("S_rx", "S_ry", "S_rz")
SLIDE_JOINT = "slide"
PRISMATIC_JOINTS = tuple(f"P{i}" for i in LEGS)
U_JOINTS = tuple(name for i in LEGS for name in (f"U{i}_a", f"U{i}_b"))
PLATFORM_FRAME = "platform"


@dataclass(frozen=True)
class Mechanism:
    """Parameters, the closed-chain model built from them, and where each coordinate sits in v.

    Index arrays (into v; equal to indices into q, every joint being 1-dof):
        i_mid (3,): S_rx, S_ry, S_rz;  i_slide: the slide;  i_p (3,): P1..P3;
        i_u (3, 2): U{i}_a, U{i}_b;  i_unknown (4,): P1..P3 then the slide, the coordinates whose
        generalized force the inverse dynamics solves for.
    """

    params: MechanismParams
    chain: ClosedChain
    i_mid: np.ndarray
    i_slide: int
    i_p: np.ndarray
    i_u: np.ndarray
    platform_frame: int

    @property
    def i_unknown(self) -> np.ndarray:
        return np.concatenate([self.i_p, [self.i_slide]])

    @property
    def slide_law(self) -> SlideLaw:
        """The middle slide's spring and end-stop law (paper Fig. 2)."""
        return SlideLaw.from_params(self.params)

    @property
    def slide_joint_id(self) -> int:
        """Pinocchio joint id of the slide (its transmitted wrench is the middle leg's force on the platform)."""
        return self.chain.joint_id(SLIDE_JOINT)

    @property
    def i_platform_pose(self) -> np.ndarray:
        """The four coordinates of the middle leg (S_rx, S_ry, S_rz, slide): they fix the platform."""
        return np.concatenate([self.i_mid, [self.i_slide]])


def _check_matches(chain: ClosedChain, expected: ClosedChain, source: str, tol: float = 1e-12) -> None:
    """The URDF must describe the mechanism of the parameters: same joints, placements and inertias."""
    m, e = chain.model, expected.model
    if list(m.names) != list(e.names):
        raise URDFError(f"{source}: joints {list(m.names)} differ from the mechanism's {list(e.names)}")
    for j in range(1, m.njoints):
        gap = np.max(np.abs(m.jointPlacements[j].homogeneous - e.jointPlacements[j].homogeneous))
        dm = np.max(np.abs(m.inertias[j].toDynamicParameters() - e.inertias[j].toDynamicParameters()))
        if gap > tol or dm > tol:
            raise URDFError(
                f"{source}: joint {m.names[j]!r} does not match the parameters (placement differs "
                f"by {gap:.3e}, inertia parameters by {dm:.3e}): regenerate the URDF from them"
            )


def build_mechanism(params: MechanismParams | None = None, urdf: str | Path | None = None) -> Mechanism:
    """Build the model from parameters (the URDF is generated in memory) or from a URDF file.

    When ``urdf`` is given it must describe the same mechanism as ``params`` (e.g. the committed
    ``urdf/pus3sp.urdf`` with the default parameters).
    """
    params = params or MechanismParams()
    chain = load_closed_chain(mechanism_urdf(params) if urdf is None else urdf)
    if urdf is not None:
        _check_matches(chain, load_closed_chain(mechanism_urdf(params)), str(urdf))
    # URDF carries no gravity: Pinocchio's default is (0, 0, -9.81); use the parameter.
    chain.model.gravity = pin.Motion(np.array([0.0, 0.0, -params.g]), np.zeros(3))
    if chain.actuated != PRISMATIC_JOINTS:
        raise URDFError(f"the URDF actuates {chain.actuated}, expected {PRISMATIC_JOINTS}")
    return Mechanism(
        params=params,
        chain=chain,
        i_mid=chain.v_indices(MIDDLE_JOINTS),
        i_slide=chain.v_index(SLIDE_JOINT),
        i_p=chain.v_indices(PRISMATIC_JOINTS),
        i_u=chain.v_indices(U_JOINTS).reshape(3, 2),
        platform_frame=int(chain.model.getFrameId(PLATFORM_FRAME)),
    )
