"""The platform's wrench matrix: how the rod forces and the middle leg's force act on the platform.

Columns (world axes, moments about Q scaled by 1/a to make the matrix dimensionless):
  rod i:          [e_i; (A_i - Q) x e_i / a]            (unit compression f_i = 1)
  middle leg u:   [u; (S - Q) x u / a],  v: [v; (S - Q) x v / a]
  along w:        [w; 0]   (the middle leg's Fw through S, or F_ext at Q: the same line)
The rank of this matrix is the rank of the force problem: it is singular exactly where the inverse
dynamics is (the sliders' equations are always solvable), so its condition number is the package's
conditioning diagnostic, the same in every engine.
"""

from __future__ import annotations

import numpy as np

from pus3sp.dynamics.kinematics import LegKinematics, PlatformKinematics
from pus3sp.params import MechanismParams
from pus3sp.vectors import cross


def wrench_matrix(p: MechanismParams, pk: PlatformKinematics, legs: LegKinematics) -> np.ndarray:
    """W with W x = platform wrench for x = (f1, f2, f3, Fu, Fv, F_w-line), shape (N, 6, 6)."""
    n = pk.R.shape[0]
    W = np.zeros((n, 6, 6))
    r = legs.A - pk.Q[:, None, :]
    W[:, :3, :3] = np.transpose(legs.e, (0, 2, 1))
    W[:, 3:, :3] = np.transpose(cross(r, legs.e), (0, 2, 1)) / p.a
    sq = -(pk.Q - np.array([0.0, 0.0, p.l0]))  # S - Q
    for k in range(2):
        axis = pk.R[:, :, k]
        W[:, :3, 3 + k] = axis
        W[:, 3:, 3 + k] = cross(sq, axis) / p.a
    W[:, :3, 5] = pk.R[:, :, 2]
    return W


def wrench_inverse(W: np.ndarray) -> np.ndarray:
    """Batched inverse of W, shape (N, 6, 6); exactly singular samples get NaN."""
    try:
        return np.linalg.inv(W)
    except np.linalg.LinAlgError:  # one exactly singular sample fails the whole batch: redo one by one
        out = np.full_like(W, np.nan)
        for n, Wn in enumerate(W):
            try:
                out[n] = np.linalg.inv(Wn)
            except np.linalg.LinAlgError:
                pass
        return out


def wrench_condition(W: np.ndarray, W_inv: np.ndarray | None = None) -> np.ndarray:
    """1-norm condition numbers ||W||_1 ||W^-1||_1, shape (N,) (inf where exactly singular).

    The 1-norm rather than the 2-norm: it comes from the inverse the batched engine forms anyway,
    at a fifth of the cost of a batched SVD, and it is within a factor 6 of the 2-norm value.
    """
    W_inv = wrench_inverse(W) if W_inv is None else W_inv
    norm_w = np.max(np.sum(np.abs(W), axis=1), axis=1)
    norm_inv = np.max(np.sum(np.abs(W_inv), axis=1), axis=1)
    return np.where(np.isfinite(norm_inv), norm_w * norm_inv, np.inf)
