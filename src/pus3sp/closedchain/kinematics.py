"""Loop-closure kinematics of a :class:`~pus3sp.closedchain.model.ClosedChain`.

Conventions (all arrays in {world} axes, SI):
  * residual  phi(q) = p1(q) - p2(q), shape (nc,) [m], p_k the cut point on side k;
  * Jacobian  J(q) = d phi / dq (in the tangent space of q), shape (nc, nv);
  * drift     gamma(q, v) = a1 - a2 at zero joint acceleration, shape (nc,) [m/s^2],
    a_k the classical acceleration of the cut point k, so that the closure at acceleration level
    reads J a + gamma = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.model import ClosedChain

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ClosureError(RuntimeError):
    """The loop closure could not be satisfied (no assembly, or Newton did not converge)."""


@dataclass(frozen=True)
class Workspace:
    """Reusable Pinocchio data objects for one chain (not thread-safe; one per process/thread)."""

    data: pin.Data
    cdatas: list

    @classmethod
    def for_chain(cls, chain: ClosedChain) -> Workspace:
        return cls(chain.model.createData(), chain.create_constraint_datas())


def cut_points(chain: ClosedChain, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
    """World positions of the two sides of every cut, each shape (n_loops, 3) [m]; ``data`` must hold the
    joint placements of the configuration (after forwardKinematics)."""
    p1 = np.array([(data.oMi[c.joint1_id] * c.joint1_placement).translation for c in chain.constraints])
    p2 = np.array([(data.oMi[c.joint2_id] * c.joint2_placement).translation for c in chain.constraints])
    return p1, p2


def loop_residual(chain: ClosedChain, ws: Workspace, q: np.ndarray) -> np.ndarray:
    """phi(q) = p1 - p2 for every cut, stacked, shape (nc,) [m]."""
    pin.forwardKinematics(chain.model, ws.data, q)
    p1, p2 = cut_points(chain, ws.data)
    return (p1 - p2).reshape(-1)


def constraint_jacobian(chain: ClosedChain, ws: Workspace, q: np.ndarray) -> np.ndarray:
    """J(q) = d(p1 - p2)/dq, shape (nc, nv). Also leaves ``ws.data`` at the kinematics of q."""
    model, data = chain.model, ws.data
    pin.computeJointJacobians(model, data, q)
    cms = chain.constraint_list()
    for cm, cd in zip(cms, ws.cdatas):
        cm.calc(model, data, cd)  # required: getConstraintsJacobian does not call calc
    return pin.getConstraintsJacobian(model, data, cms, ws.cdatas).copy()


def constraint_drift(chain: ClosedChain, ws: Workspace, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """gamma(q, v): relative classical acceleration of the cut points at a = 0, shape (nc,) [m/s^2]."""
    model, data = chain.model, ws.data
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    out = np.empty(chain.nc)
    for k, c in enumerate(chain.constraints):
        a1 = pin.getFrameClassicalAcceleration(model, data, c.joint1_id, c.joint1_placement, LWA).linear
        a2 = pin.getFrameClassicalAcceleration(model, data, c.joint2_id, c.joint2_placement, LWA).linear
        out[3 * k: 3 * k + 3] = a1 - a2
    return out


def complete_velocity(chain: ClosedChain, ws: Workspace, q: np.ndarray, v_given: np.ndarray,
                      given_idx: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
    """Full v satisfying J v = 0, from the velocities of the coordinates ``given_idx``.

    Args:
        v_given: values of v[given_idx], shape (len(given_idx),).
        given_idx: indices in v of the independent coordinates.
        J: the constraint Jacobian at q, if already computed (shape (nc, nv)).

    Raises:
        ClosureError: the remaining (dependent) columns of J are singular: the given coordinates do
            not determine the motion (a serial singularity of the loops).
    """
    J = constraint_jacobian(chain, ws, q) if J is None else J
    dep = np.setdiff1d(np.arange(chain.model.nv), given_idx)
    v = np.zeros(chain.model.nv)
    v[given_idx] = v_given
    v[dep] = _solve_dependent(J[:, dep], -J[:, given_idx] @ v_given, "velocity")
    return v


def complete_acceleration(chain: ClosedChain, ws: Workspace, q: np.ndarray, v: np.ndarray,
                          a_given: np.ndarray, given_idx: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
    """Full a satisfying J a + gamma = 0, from the accelerations of the coordinates ``given_idx``
    (``J``: the constraint Jacobian at q, if already computed)."""
    gamma = constraint_drift(chain, ws, q, v)
    J = constraint_jacobian(chain, ws, q) if J is None else J
    dep = np.setdiff1d(np.arange(chain.model.nv), given_idx)
    a = np.zeros(chain.model.nv)
    a[given_idx] = a_given
    a[dep] = _solve_dependent(J[:, dep], -J[:, given_idx] @ a_given - gamma, "acceleration")
    return a


def _solve_dependent(Jd: np.ndarray, rhs: np.ndarray, what: str) -> np.ndarray:
    if Jd.shape[0] != Jd.shape[1]:
        x, *_ = np.linalg.lstsq(Jd, rhs, rcond=None)
        return x
    cond = np.linalg.cond(Jd)
    if not np.isfinite(cond) or cond > 1e12:
        raise ClosureError(f"dependent {what}s are not determined: cond(J_dependent) = {cond:.3e}")
    return np.linalg.solve(Jd, rhs)


def solve_closure(chain: ClosedChain, ws: Workspace, q0: np.ndarray, fixed_idx: np.ndarray, *,
                  tol: float = 1e-13, max_iter: int = 50) -> np.ndarray:
    """Newton-Raphson on the closure: adjust the coordinates not in ``fixed_idx`` until phi(q) = 0.

    Args:
        q0: initial guess, shape (nq,).
        fixed_idx: indices in v of the coordinates held fixed (e.g. the actuators).
        tol: stop when max |phi| <= tol [m].

    Returns:
        q on the constraint manifold, shape (nq,).

    Raises:
        ClosureError: no convergence within ``max_iter`` iterations (unreachable actuator values or a
            singular configuration), with the last residual.
    """
    model = chain.model
    free = np.setdiff1d(np.arange(model.nv), fixed_idx)
    q = np.array(q0, dtype=float)
    res = np.inf
    for _ in range(max_iter):
        J = constraint_jacobian(chain, ws, q)
        p1, p2 = cut_points(chain, ws.data)
        phi = (p1 - p2).reshape(-1)
        res = float(np.max(np.abs(phi)))
        if res <= tol:
            return q
        dq = np.zeros(model.nv)
        dq[free], *_ = np.linalg.lstsq(J[:, free], -phi, rcond=None)
        # Backtracking on |phi|: a full step from far away (or near a singularity) may overshoot.
        step = 1.0
        while True:
            q_try = pin.integrate(model, q, step * dq)
            if np.max(np.abs(loop_residual(chain, ws, q_try))) < res:
                break
            step *= 0.5
            if step < 1e-4:
                raise ClosureError(f"loop closure stagnates at max |p1 - p2| = {res:.3e} m: no Newton step "
                                   "reduces it (unreachable, or a singular configuration)")
        q = q_try
    raise ClosureError(
        f"loop closure did not converge in {max_iter} Newton iterations: max |p1 - p2| = {res:.3e} m"
    )
