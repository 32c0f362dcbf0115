"""Loop-closure kinematics of a :class:`~pus3sp.closedchain.model.ClosedChain`.

Conventions (all arrays in {world} axes, SI):
  * residual  phi(q) = p1(q) - p2(q), shape (nc,) [m], p_k the cut point on side k;
  * Jacobian  J(q) = d phi / dq (in the tangent space of q), shape (nc, nv);
  * drift     gamma(q, v) = a1 - a2 at zero joint acceleration, shape (nc,) [m/s^2],
    a_k the classical acceleration of the cut point k, so that the closure at acceleration level
    reads J a + gamma = 0.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.model import ClosedChain
from pus3sp.closedchain.state import Workspace, chain_state, cut_points
from pus3sp.errors import ClosureError


def loop_residual(chain: ClosedChain, ws: Workspace, q: np.ndarray) -> np.ndarray:
    """phi(q) = p1 - p2 for every cut, stacked, shape (nc,) [m] (one forward-kinematics pass)."""
    pin.forwardKinematics(chain.model, ws.data, q)
    ws.stamp += 1
    p1, p2 = cut_points(chain, ws.data)
    return (p1 - p2).reshape(-1)


def constraint_jacobian(chain: ClosedChain, ws: Workspace, q: np.ndarray) -> np.ndarray:
    """J(q) = d(p1 - p2)/dq, shape (nc, nv)."""
    return chain_state(chain, ws, q).J


def constraint_drift(chain: ClosedChain, ws: Workspace, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """gamma(q, v): relative classical acceleration of the cut points at a = 0, shape (nc,) [m/s^2]."""
    gamma = chain_state(chain, ws, q, v).gamma
    assert gamma is not None
    return gamma


def dependent_velocity(J: np.ndarray, v_given: np.ndarray, given_idx: np.ndarray) -> np.ndarray:
    """Full v with J v = 0 from v[given_idx] = v_given, shape (nv,) (J: loop Jacobian, (nc, nv)).

    Raises:
        ClosureError: the dependent columns of J are singular: the given coordinates do not determine
            the motion (a serial singularity of the loops).
    """
    nv = J.shape[1]
    dep = np.setdiff1d(np.arange(nv), given_idx)
    v = np.zeros(nv)
    v[given_idx] = v_given
    v[dep] = _solve_dependent(J[:, dep], -J[:, given_idx] @ v_given, "velocity")
    return v


def dependent_acceleration(J: np.ndarray, gamma: np.ndarray, a_given: np.ndarray, given_idx: np.ndarray) -> np.ndarray:
    """Full a with J a + gamma = 0 from a[given_idx] = a_given, shape (nv,) (gamma: the drift at (q, v)).

    Raises:
        ClosureError: as :func:`dependent_velocity`.
    """
    nv = J.shape[1]
    dep = np.setdiff1d(np.arange(nv), given_idx)
    a = np.zeros(nv)
    a[given_idx] = a_given
    a[dep] = _solve_dependent(J[:, dep], -J[:, given_idx] @ a_given - gamma, "acceleration")
    return a


def complete_velocity(
    chain: ClosedChain,
    ws: Workspace,
    q: np.ndarray,
    v_given: np.ndarray,
    given_idx: np.ndarray,
    J: np.ndarray | None = None,
) -> np.ndarray:
    """Full v satisfying J v = 0 at q, from the velocities of the coordinates ``given_idx``.

    Args:
        v_given: values of v[given_idx], shape (len(given_idx),).
        given_idx: indices in v of the independent coordinates.
        J: the constraint Jacobian at q, if already computed (shape (nc, nv)).
    """
    J = constraint_jacobian(chain, ws, q) if J is None else J
    return dependent_velocity(J, v_given, given_idx)


def complete_acceleration(
    chain: ClosedChain, ws: Workspace, q: np.ndarray, v: np.ndarray, a_given: np.ndarray, given_idx: np.ndarray
) -> np.ndarray:
    """Full a satisfying J a + gamma = 0 at (q, v), from the accelerations of the coordinates ``given_idx``."""
    state = chain_state(chain, ws, q, v)
    assert state.gamma is not None
    return dependent_acceleration(state.J, state.gamma, a_given, given_idx)


def _solve_dependent(Jd: np.ndarray, rhs: np.ndarray, what: str) -> np.ndarray:
    if Jd.shape[0] != Jd.shape[1]:
        x, *_ = np.linalg.lstsq(Jd, rhs, rcond=None)
        return x
    cond = np.linalg.cond(Jd)
    if not np.isfinite(cond) or cond > 1e12:
        raise ClosureError(f"dependent {what}s are not determined: cond(J_dependent) = {cond:.3e}")
    return np.linalg.solve(Jd, rhs)


def solve_closure(
    chain: ClosedChain, ws: Workspace, q0: np.ndarray, fixed_idx: np.ndarray, *, tol: float = 1e-13, max_iter: int = 50
) -> np.ndarray:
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
        state = chain_state(chain, ws, q)
        J, phi = state.J, state.loop_residual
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
                raise ClosureError(
                    f"loop closure stagnates at max |p1 - p2| = {res:.3e} m: no Newton step "
                    "reduces it (unreachable, or a singular configuration)"
                )
        q = q_try
    raise ClosureError(f"loop closure did not converge in {max_iter} Newton iterations: max |p1 - p2| = {res:.3e} m")
