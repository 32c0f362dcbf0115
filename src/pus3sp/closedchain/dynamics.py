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

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.kinematics import Workspace, constraint_drift, constraint_jacobian, cut_points, loop_residual
from pus3sp.closedchain.model import ClosedChain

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
        return bool(self.unique and self.dynamics_residual <= force_tol and self.loop_position <= loop_tol
                    and self.loop_velocity <= loop_tol and self.loop_acceleration <= loop_tol)


def external_forces(chain: ClosedChain, data: pin.Data,
                    wrenches: Mapping[str, ExternalWrench] | None) -> pin.StdVec_Force:
    """Pinocchio's per-joint external forces (joint-local frames) from wrenches on named frames.

    ``data`` must hold the placements of the current configuration (after forwardKinematics).
    """
    model = chain.model
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    for name, w in (wrenches or {}).items():
        if not model.existFrame(name):
            raise KeyError(f"external wrench on unknown frame {name!r}")
        frame = model.frames[model.getFrameId(name)]
        _add_point_force(fext, data, frame.parentJoint,
                         (data.oMi[frame.parentJoint] * frame.placement).translation,
                         np.asarray(w.force, float), np.asarray(w.moment, float))
    return fext


def _add_point_force(fext: pin.StdVec_Force, data: pin.Data, joint: int, point_world: np.ndarray,
                     force_world: np.ndarray, moment_world: np.ndarray | None = None) -> None:
    oMj = data.oMi[joint]
    f_local = oMj.rotation.T @ force_world
    r_local = oMj.actInv(point_world)
    n_local = np.cross(r_local, f_local)
    if moment_world is not None:
        n_local = n_local + oMj.rotation.T @ moment_world
    fext[joint] = fext[joint] + pin.Force(f_local, n_local)


def selection_matrix(nv: int, idx: np.ndarray) -> np.ndarray:
    """S with S[k, idx[k]] = 1, shape (len(idx), nv)."""
    S = np.zeros((len(idx), nv))
    S[np.arange(len(idx)), idx] = 1.0
    return S


def solve_rank_revealing(A: np.ndarray, b: np.ndarray, rcond: float = DEFAULT_RCOND
                         ) -> tuple[np.ndarray, np.ndarray, int]:
    """Minimum-norm least-squares x of A x = b by SVD; returns (x, singular values, rank)."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    rank = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
    x = Vt[:rank].T @ ((U[:, :rank].T @ b) / s[:rank])
    return x, s, rank


def inverse_dynamics(chain: ClosedChain, ws: Workspace, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                     unknown_idx: np.ndarray, *, wrenches: Mapping[str, ExternalWrench] | None = None,
                     tau_known: np.ndarray | None = None, rcond: float = DEFAULT_RCOND
                     ) -> InverseDynamicsSolution:
    """Generalized forces of the coordinates ``unknown_idx`` and the cut forces for a motion (q, v, a).

    Args:
        q, v, a: a state of the tree on the constraint manifold, shapes (nq,), (nv,), (nv,).
        unknown_idx: indices in v whose generalized force is unknown, shape (na,).
        wrenches: external wrenches on named frames (world axes).
        tau_known: known generalized forces acting on the tree (e.g. springs), shape (nv,).
        rcond: relative singular-value threshold for the rank.
    """
    model, data = chain.model, ws.data
    pin.forwardKinematics(model, data, q)
    fext = external_forces(chain, data, wrenches)
    tau_tree = pin.rnea(model, data, q, v, a, fext).copy()
    J = constraint_jacobian(chain, ws, q)
    gamma = constraint_drift(chain, ws, q, v)
    rhs = tau_tree if tau_known is None else tau_tree - tau_known
    A = np.hstack([selection_matrix(model.nv, unknown_idx).T, J.T])
    x, s, rank = solve_rank_revealing(A, rhs, rcond)
    na = len(unknown_idx)
    return InverseDynamicsSolution(
        u=x[:na], lam=x[na:], tau_tree=tau_tree, singular_values=s, rank=rank,
        dynamics_residual=float(np.max(np.abs(A @ x - rhs))),
        loop_position=float(np.max(np.abs(loop_residual(chain, ws, q)))),
        loop_velocity=float(np.max(np.abs(J @ v))),
        loop_acceleration=float(np.max(np.abs(J @ a + gamma))),
        A=A, rhs=rhs,
    )


def joint_wrenches(chain: ClosedChain, ws: Workspace, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                   lam: np.ndarray, *, wrenches: Mapping[str, ExternalWrench] | None = None) -> np.ndarray:
    """Wrench transmitted through every tree joint, with the cut forces applied.

    Returns:
        shape (njoints, 6): row j = [force, moment] [N, N m] that the parent body exerts on the
        subtree of joint j, in joint j's local frame, moment about the joint origin. Row 0 (universe)
        is zero. The joint's own generalized force is its projection on the motion subspace.
    """
    model, data = chain.model, ws.data
    pin.forwardKinematics(model, data, q)
    fext = external_forces(chain, data, wrenches)
    p1, p2 = cut_points(chain, data)
    for k, c in enumerate(chain.constraints):
        f = np.asarray(lam[3 * k: 3 * k + 3], dtype=float)
        _add_point_force(fext, data, c.joint1_id, p1[k], f)
        _add_point_force(fext, data, c.joint2_id, p2[k], -f)
    pin.rnea(model, data, q, v, a, fext)
    out = np.zeros((model.njoints, 6))
    for j in range(1, model.njoints):
        out[j, :3] = data.f[j].linear
        out[j, 3:] = data.f[j].angular
    return out
