"""Closed-chain inverse dynamics on the spanning tree: RNEA, then the loop and actuator forces.

Equation of motion of the tree with the cut forces put back (all generalized forces in v's space):

    tau_tree(q, v, a) = RNEA(q, v, a, f_ext) = S^T u + J^T lambda + tau_known

* S (na x nv) selects the coordinates whose generalized force u is unknown (actuators, locks);
* J (nc x nv) is the constraint Jacobian d(p1 - p2)/dq, lambda the cut forces [N] in {world}
  axes, acting on side 1 (side 2 receives -lambda);
* tau_known are known generalized forces (springs), f_ext external wrenches on named frames.

The linear system A x = tau_tree - tau_known, A = [S^T J^T], is solved by SVD, which reveals its
rank: the result carries the singular values, the conditioning and whether it is unique.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.model import ClosedChain
from pus3sp.closedchain.state import ChainState, Workspace, chain_state
from pus3sp.errors import ModelError, Pus3spError

DEFAULT_RCOND = 1e-10


@dataclass(frozen=True)
class ExternalWrench:
    """A wrench applied to the body carrying a frame: force [N] and moment [N m] about the frame's
    origin, both in {world} axes."""

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class InverseDynamicsSolution:
    """Result of one closed-chain inverse-dynamics solve, with its own checks.

    Attributes:
        u: generalized forces of the unknown coordinates, shape (na,) [N or N m].
        lam: cut forces on side 1 in {world} axes, shape (nc,) [N].
        tau_tree: RNEA(q, v, a, f_ext), shape (nv,).
        singular_values: of A = [S^T J^T], descending, shape (min(nv, na + nc),).
        rank: numerical rank of A at ``rcond``.
        dynamics_residual: max |A x - (tau_tree - tau_known)| [N or N m].
        loop_position: max |phi(q)| [m]; loop_velocity: max |J v| [m/s];
        loop_acceleration: max |J a + gamma| [m/s^2].
        A, rhs: the solved system A x = rhs, A = [S^T J^T] (nv, na + nc), rhs = tau_tree - tau_known (nv,).
    """

    u: np.ndarray
    lam: np.ndarray
    tau_tree: np.ndarray
    singular_values: np.ndarray
    rank: int
    dynamics_residual: float
    loop_position: float
    loop_velocity: float
    loop_acceleration: float
    A: np.ndarray
    rhs: np.ndarray

    @property
    def n_unknowns(self) -> int:
        return self.u.size + self.lam.size

    @property
    def unique(self) -> bool:
        """True when A has full column rank: the forces are determined by the motion."""
        return self.rank == self.n_unknowns

    @property
    def cond(self) -> float:
        """2-norm condition number of A (inf when rank-deficient to machine precision)."""
        s = self.singular_values
        if s.size < self.n_unknowns or s[-1] == 0.0:
            return float("inf")
        return float(s[0] / s[-1])

    def is_valid(self, force_tol: float = 1e-8, loop_tol: float = 1e-9) -> bool:
        """True when the solution is unique and every residual is below its tolerance."""
        return bool(
            self.unique
            and self.dynamics_residual <= force_tol
            and self.loop_position <= loop_tol
            and self.loop_velocity <= loop_tol
            and self.loop_acceleration <= loop_tol
        )


def external_forces(state: ChainState, wrenches: Mapping[str, ExternalWrench] | None) -> pin.StdVec_Force:
    """Pinocchio's per-joint external forces (joint-local frames) from wrenches on named frames, placed
    with the joint placements of ``state``."""
    model = state.chain.model
    data = state.data()
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    for name, w in (wrenches or {}).items():
        if not model.existFrame(name):
            raise ModelError(f"external wrench on unknown frame {name!r}")
        frame = model.frames[model.getFrameId(name)]
        j = frame.parentJoint
        oMj = data.oMi[j]
        f_local = oMj.rotation.T @ np.asarray(w.force, float)
        n_local = np.cross(oMj.actInv((oMj * frame.placement).translation), f_local)
        n_local = n_local + oMj.rotation.T @ np.asarray(w.moment, float)
        fext[j] = fext[j] + pin.Force(f_local, n_local)
    return fext


def selection_matrix(nv: int, idx: np.ndarray) -> np.ndarray:
    """S with S[k, idx[k]] = 1, shape (len(idx), nv)."""
    S = np.zeros((len(idx), nv))
    S[np.arange(len(idx)), idx] = 1.0
    return S


def solve_rank_revealing(
    A: np.ndarray, b: np.ndarray, rcond: float = DEFAULT_RCOND
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-norm least-squares x of A x = b by SVD, batched over leading axes.

    Args:
        A: shape (..., m, n); b: shape (..., m).

    Returns:
        (x (..., n), singular values (..., min(m, n)) descending, rank (...,) int), the rank counting
        singular values above ``rcond`` times the largest.
    """
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s > rcond * s[..., :1]
    rank = np.sum(keep, axis=-1)
    coef = np.where(keep, np.einsum("...ji,...j->...i", U, b) / np.where(keep, s, 1.0), 0.0)
    x = np.einsum("...ji,...j->...i", Vt, coef)
    return x, s, rank


@dataclass(frozen=True)
class ForceSystem:
    """The closed-chain force balance of one sample, A x = b, x = (u, lambda).

    Attributes:
        A: [S^T J^T], shape (nv, na + nc); b: RNEA(q, v, a, f_ext) - tau_known, shape (nv,).
        tau_tree: RNEA(q, v, a, f_ext), shape (nv,).
        wrench_base, wrench_cut: for each requested joint j, the wrench transmitted through j (parent
            on subtree, joint-local frame, [force; moment about the joint origin]) is
            ``wrench_base[j] - wrench_cut[j] @ lam``: shapes (6,) and (6, nc).
    """

    A: np.ndarray
    b: np.ndarray
    tau_tree: np.ndarray
    wrench_base: Mapping[int, np.ndarray]
    wrench_cut: Mapping[int, np.ndarray]


def force_system(
    state: ChainState,
    a: np.ndarray,
    unknown_idx: np.ndarray,
    *,
    wrenches: Mapping[str, ExternalWrench] | None = None,
    tau_known: np.ndarray | None = None,
    wrench_joints: Sequence[int] = (),
) -> ForceSystem:
    """The force balance at ``state`` with acceleration a (one RNEA pass).

    Args:
        state: a :class:`ChainState` with its velocity.
        a: joint accelerations, shape (nv,), consistent with the closure (J a + gamma = 0).
        unknown_idx: indices in v whose generalized force is unknown (actuators, locks), shape (na,).
        wrenches: known external wrenches on named frames (world axes).
        tau_known: known generalized forces (springs), shape (nv,).
        wrench_joints: tree joints whose transmitted wrench is wanted.
    """
    chain = state.chain
    model = chain.model
    if state.v is None:
        raise Pus3spError("force_system needs a state with its velocity (ChainState.with_velocity)")
    fext = external_forces(state, wrenches)
    data = state.data()
    tau_tree = pin.rnea(model, data, state.q, state.v, np.asarray(a, dtype=float), fext).copy()
    rhs = tau_tree if tau_known is None else tau_tree - tau_known
    A = np.hstack([selection_matrix(model.nv, unknown_idx).T, state.J.T])
    base, cut = {}, {}
    for j in wrench_joints:
        base[j] = np.concatenate([data.f[j].linear, data.f[j].angular])
        cut[j] = _cut_force_map(state, data, j)
    return ForceSystem(A, rhs, tau_tree, base, cut)


def _cut_force_map(state: ChainState, data: pin.Data, joint: int) -> np.ndarray:
    """C (6, nc) with C lam = the wrench of the cut forces on the subtree of ``joint``, in its local frame.

    Side 1 of loop k receives +lam_k at p1_k, side 2 receives -lam_k at p2_k (world axes).
    """
    chain = state.chain
    model = chain.model
    oMj = data.oMi[joint]
    Rt, o = oMj.rotation.T, oMj.translation
    C = np.zeros((6, chain.nc))
    for k, c in enumerate(chain.constraints):
        for body, point, sign in ((c.joint1_id, state.p1[k], 1.0), (c.joint2_id, state.p2[k], -1.0)):
            if body != 0 and joint in model.supports[body]:
                r = point - o
                skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
                C[:3, 3 * k : 3 * k + 3] += sign * Rt
                C[3:, 3 * k : 3 * k + 3] += sign * Rt @ skew
    return C


def inverse_dynamics(
    chain: ClosedChain,
    ws: Workspace,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    unknown_idx: np.ndarray,
    *,
    wrenches: Mapping[str, ExternalWrench] | None = None,
    tau_known: np.ndarray | None = None,
    rcond: float = DEFAULT_RCOND,
) -> InverseDynamicsSolution:
    """Generalized forces of the coordinates ``unknown_idx`` and the cut forces for a motion (q, v, a).

    Args:
        q, v, a: a state of the tree on the constraint manifold, shapes (nq,), (nv,), (nv,).
        unknown_idx: indices in v whose generalized force is unknown, shape (na,).
        wrenches: external wrenches on named frames (world axes).
        tau_known: known generalized forces acting on the tree (e.g. springs), shape (nv,).
        rcond: relative singular-value threshold for the rank.
    """
    state = chain_state(chain, ws, q, v)
    return solve_at(state, a, unknown_idx, wrenches=wrenches, tau_known=tau_known, rcond=rcond)


def solve_at(
    state: ChainState,
    a: np.ndarray,
    unknown_idx: np.ndarray,
    *,
    wrenches: Mapping[str, ExternalWrench] | None = None,
    tau_known: np.ndarray | None = None,
    rcond: float = DEFAULT_RCOND,
) -> InverseDynamicsSolution:
    """:func:`inverse_dynamics` at a computed state (with its velocity) and an acceleration a (nv,)."""
    system = force_system(state, a, unknown_idx, wrenches=wrenches, tau_known=tau_known)
    A, rhs = system.A, system.b
    x, s, rank = solve_rank_revealing(A, rhs, rcond)
    na = len(unknown_idx)
    assert state.v is not None and state.gamma is not None
    return InverseDynamicsSolution(
        u=x[:na],
        lam=x[na:],
        tau_tree=system.tau_tree,
        singular_values=s,
        rank=int(rank),
        dynamics_residual=float(np.max(np.abs(A @ x - rhs))),
        loop_position=float(np.max(np.abs(state.loop_residual))),
        loop_velocity=float(np.max(np.abs(state.J @ state.v))),
        loop_acceleration=float(np.max(np.abs(state.J @ a + state.gamma))),
        A=A,
        rhs=rhs,
    )


def joint_wrenches(
    chain: ClosedChain,
    ws: Workspace,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    lam: np.ndarray,
    *,
    wrenches: Mapping[str, ExternalWrench] | None = None,
) -> np.ndarray:
    """Wrench transmitted through every tree joint, with the cut forces ``lam`` (nc,) applied.

    Returns:
        shape (njoints, 6): row j = [force, moment] [N, N m] that the parent body exerts on the
        subtree of joint j, in joint j's local frame, moment about the joint origin. Row 0 (universe)
        is zero. The joint's own generalized force is its projection on the motion subspace.
    """
    state = chain_state(chain, ws, q, v)
    joints = range(1, chain.model.njoints)
    system = force_system(state, a, np.zeros(0, dtype=int), wrenches=wrenches, wrench_joints=joints)
    out = np.zeros((chain.model.njoints, 6))
    for j in joints:
        out[j] = system.wrench_base[j] - system.wrench_cut[j] @ np.asarray(lam, dtype=float)
    return out
