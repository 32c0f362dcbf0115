"""Singular force systems A x = b: classification and the continuous limit.

Generic linear algebra for a one-parameter family A(t) x(t) = b(t) (t: time along a trajectory).
At an instant t_s where A loses rank:

* ``removable`` (consistent): b(t_s) lies in the range of A(t_s) and x(t) has a finite limit.
  The limit is *not* the minimum-norm solution: writing x = x_p + N c (N: right null space),
  the first-order terms of (A + dA s)(x_p + N c + x1 s) = b + db s projected on the left null
  space M give (M^T dA N) c = M^T (db - dA x_p), which selects the limit (L'Hopital's rule).
* ``parallel`` (inconsistent): M^T b(t_s) != 0, the solution grows without bound as t -> t_s
  (a parallel / type II singularity of a mechanism).
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum

import numpy as np

from pus3sp.errors import InputError


class SingularKind(str, Enum):
    """What a singular sample or instant is. The values are the words written in the files.

    * ``REGULAR`` (''): the force system has full rank; the forces are its unique solution.
    * ``REMOVABLE``: a consistent rank loss at an instant; the value given is the continuous limit.
    * ``PARALLEL``: an inconsistent rank loss (a parallel singularity): no finite force exists at
      the instant, and the samples of its flagged band carry no force.
    * ``UNRESOLVED``: a sign change of det A between two samples that could not be located or
      classified (a motion given as samples only, without a law).
    * ``INDETERMINATE``: the system stays singular over an interval (or is not crossed at first
      order): the forces are not determined by the motion; no force is given.
    """

    REGULAR = ""
    REMOVABLE = "removable"
    PARALLEL = "parallel"
    UNRESOLVED = "unresolved"
    INDETERMINATE = "indeterminate"

    def __str__(self) -> str:
        return self.value


#: Kinds whose samples carry no force value (NaN in the arrays, empty cells in the files).
NO_FORCE_KINDS = (SingularKind.PARALLEL, SingularKind.UNRESOLVED, SingularKind.INDETERMINATE)


def inconsistency(A: np.ndarray, b: np.ndarray, rcond: float, min_nullity: int = 1) -> float:
    """|M^T b| / |b| for the left null space M of A (at least ``min_nullity`` smallest directions)."""
    U, s, _ = np.linalg.svd(A)
    rank = min(int(np.sum(s > rcond * s[0])), A.shape[0] - min_nullity)
    nb = np.linalg.norm(b)
    return float(np.linalg.norm(U[:, rank:].T @ b) / nb) if nb > 0 else 0.0


def removable_limit(
    A0: np.ndarray, b0: np.ndarray, dA: np.ndarray, db: np.ndarray, rcond: float, min_nullity: int = 1
) -> np.ndarray:
    """Limit of x(t) = A(t)^-1 b(t) at a removable singularity t_s.

    Args:
        A0, b0: the system at t_s, shapes (m, n), (m,).
        dA, db: their time derivatives at t_s (any consistent scaling of time).
        rcond: relative threshold for the rank of A0.
        min_nullity: treat at least this many smallest singular directions as null (for a sample
            that is only numerically close to t_s).

    Raises:
        np.linalg.LinAlgError: M^T dA N is singular (the crossing is not first-order: a higher-order
            expansion would be needed).
    """
    U, s, Vt = np.linalg.svd(A0)
    rank = min(int(np.sum(s > rcond * s[0])), A0.shape[1] - min_nullity)
    Ur, sr, Vr = U[:, :rank], s[:rank], Vt[:rank].T
    N, M = Vt[rank:].T, U[:, rank:]
    x_p = Vr @ ((Ur.T @ b0) / sr)
    K = M.T @ dA @ N
    if K.shape[0] != K.shape[1]:
        c, *_ = np.linalg.lstsq(K, M.T @ (db - dA @ x_p), rcond=None)
    else:
        if np.linalg.cond(K) > 1e12:
            raise np.linalg.LinAlgError("M^T dA N is singular: the singularity is not crossed at first order")
        c = np.linalg.solve(K, M.T @ (db - dA @ x_p))
    return x_p + N @ c


def refine_sign_change(
    sign_at: Callable[[float], float], t_lo: float, t_hi: float, tol: float = 1e-9, max_iter: int = 100
) -> float:
    """Bisection on a scalar whose sign differs at t_lo and t_hi (e.g. det A(t)); returns the midpoint of
    the final bracket, within tol of the sign change."""
    s_lo = np.sign(sign_at(t_lo))
    if s_lo == np.sign(sign_at(t_hi)):
        raise InputError(f"no sign change between t = {t_lo} and {t_hi}")
    for _ in range(max_iter):
        if t_hi - t_lo <= tol:
            break
        mid = 0.5 * (t_lo + t_hi)
        s_mid = np.sign(sign_at(mid))
        if s_mid == 0.0:
            return mid
        if s_mid == s_lo:
            t_lo = mid
        else:
            t_hi = mid
    return 0.5 * (t_lo + t_hi)
