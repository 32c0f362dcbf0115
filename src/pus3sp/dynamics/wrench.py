"""The platform's wrench matrix: how the rod forces and the middle leg's force act on the platform.

Columns (world axes, moments about Q scaled by 1/a to make the matrix dimensionless):
  rod i:          [e_i; (A_i - Q) x e_i / a]            (unit compression f_i = 1)
  middle leg u:   [u; (S - Q) x u / a],  v: [v; (S - Q) x v / a]
  along w:        [w; 0]   (the middle leg's Fw through S, or F_ext at Q: the same line)
The rank of this matrix is the rank of the force problem: it is singular exactly where the inverse
dynamics is (the sliders' equations are always solvable), so its condition number is the package's
conditioning diagnostic, the same in every engine.

Solving it. In blocks W = [[E, R], [M, D]] (E: the rod directions, R = [u v w] the platform's
rotation, M: the rods' moments, D: the middle leg's moments), R is a rotation, so with T = R^T and
G = D T the system W (f, y) = (b1, b2) reduces to the 3 x 3 system of the moments about S

    S f = b2 - G b1,   S = M - G E   (column i: ((A_i - S) x e_i) / a),   y = T (b1 - E f),

and det W = -det R det S = -det S. One factorisation (the adjugate of S and its determinant) gives
the solution, the determinant and the inverse

    W^-1 = [[-S^-1 G, S^-1], [T + H G, -H]],   H = T E S^-1,

in closed form, batched over samples in the component-major layout of :mod:`pus3sp.vectors`
(every entry of every sample's matrix a contiguous row): about 500 floating-point operations a
sample, a tenth of the cost of ``np.linalg.inv`` on a stack of 6 x 6 matrices, which also needed a
second factorisation for ``det``. The formulas hold for any W whose upper-right block is a rotation,
which :func:`wrench_matrix` guarantees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pus3sp.dynamics.kinematics import LegKinematics, PlatformKinematics
from pus3sp.params import MechanismParams
from pus3sp.vectors import cross_c


def wrench_blocks(p: MechanismParams, R: np.ndarray, Q: np.ndarray, r: np.ndarray, e: np.ndarray) -> np.ndarray:
    """W component-major, shape (6, 6, N) (entry (i, j) of every sample a contiguous row).

    Args: R (3, 3, N) and Q (3, N) of the platform, r = A_i - Q and e_i (leg, axis, N): everything
    the matrix depends on is position level.
    """
    n = Q.shape[-1]
    W = np.empty((6, 6, n))
    W[:3, :3] = e.transpose(1, 0, 2)
    inv_a = 1.0 / p.a
    for i in range(3):
        W[3:, i] = cross_c(r[i], e[i])
    W[3:, :3] *= inv_a
    W[:3, 3:] = R
    sq = -Q  # S - Q
    sq[2] += p.l0
    W[3:, 3] = cross_c(sq, R[:, 0])
    W[3:, 4] = cross_c(sq, R[:, 1])
    W[3:, 3:5] *= inv_a
    W[3:, 5] = 0.0
    return W


def wrench_matrix(p: MechanismParams, pk: PlatformKinematics, legs: LegKinematics) -> np.ndarray:
    """W with W x = platform wrench for x = (f1, f2, f3, Fu, Fv, F_w-line), shape (N, 6, 6).

    (A view of the component-major :func:`wrench_blocks`.)
    """
    Q = pk.Q.T
    A = legs.A.transpose(1, 2, 0)
    e = legs.e.transpose(1, 2, 0)
    return wrench_blocks(p, pk.R.transpose(1, 2, 0), Q, A - Q[None], e).transpose(2, 0, 1)


def _mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of two stacks of 3 x 3 matrices, component-major (3, 3, N)."""
    out = a[:, 0, None] * b[None, 0]
    out += a[:, 1, None] * b[None, 1]
    out += a[:, 2, None] * b[None, 2]
    return out


def _mv(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a x for a stack of 3 x 3 matrices (3, 3, N) and vectors (3, N)."""
    out = a[:, 0] * x[0]
    out += a[:, 1] * x[1]
    out += a[:, 2] * x[2]
    return out


def _col_abs_sums(blocks: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """sum_i |X_ij| over the rows of two stacked 3 x 3 blocks [X1; X2], shape (3, N)."""
    out = np.abs(blocks[0][0])
    for blk, start in ((blocks[0], 1), (blocks[1], 0)):
        for i in range(start, 3):
            out += np.abs(blk[i])
    return out


@dataclass(frozen=True)
class WrenchFactor:
    """The closed-form factorisation of a stack of wrench matrices (see the module docstring).

    Attributes:
        W: the matrices, component-major (6, 6, N).
        G: D R^T, (3, 3, N).
        adj: the adjugate of S = M - G E, (3, 3, N) (S^-1 = adj / det_S).
        det_S: det S, (N,); det W = -det S.
    """

    W: np.ndarray
    G: np.ndarray
    adj: np.ndarray
    det_S: np.ndarray

    @property
    def det(self) -> np.ndarray:
        """det W, shape (N,) (exactly 0 where S is exactly singular)."""
        return -self.det_S

    def solve(self, b: np.ndarray) -> np.ndarray:
        """x with W x = b for b (6, N), shape (6, N) (non-finite where det W = 0)."""
        W = self.W
        b1, b2 = b[:3], b[3:]
        c = b2 - _mv(self.G, b1)
        x = np.empty_like(b)
        f = x[:3]
        f[...] = _mv(self.adj, c)
        with np.errstate(divide="ignore", invalid="ignore"):
            f /= self.det_S
        # y = R^T (b1 - E f)
        rhs = b1 - _mv(W[:3, :3], f)
        x[3:] = _mv(W[:3, 3:].transpose(1, 0, 2), rhs)
        return x

    def inverse(self) -> np.ndarray:
        """W^-1 component-major, shape (6, 6, N) (non-finite where det W = 0)."""
        K11, K12, K21, K22 = self._scaled_inverse_blocks()
        out = np.empty_like(self.W)
        out[:3, :3], out[:3, 3:], out[3:, :3], out[3:, 3:] = -K11, K12, K21, -K22
        with np.errstate(divide="ignore", invalid="ignore"):
            out /= self.det_S
        return out

    def _scaled_inverse_blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """det_S W^-1 in blocks, up to the signs of the diagonal blocks: (adj G, adj, det_S T + P G, P),
        with P = T E adj."""
        W = self.W
        T = W[:3, 3:].transpose(1, 0, 2)
        P = _mm(_mm(T, W[:3, :3]), self.adj)
        K21 = _mm(P, self.G)
        K21 += T * self.det_S
        return _mm(self.adj, self.G), self.adj, K21, P

    def condition(self) -> np.ndarray:
        """1-norm condition numbers ||W||_1 ||W^-1||_1, shape (N,) (inf where exactly singular)."""
        W = self.W
        norm_w = np.max(np.concatenate([_col_abs_sums((W[:3, j : j + 3], W[3:, j : j + 3])) for j in (0, 3)]), axis=0)
        K11, K12, K21, K22 = self._scaled_inverse_blocks()
        sums = np.concatenate([_col_abs_sums((K11, K21)), _col_abs_sums((K12, K22))])
        norm_inv = np.max(sums, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            norm_inv /= np.abs(self.det_S)
            cond = norm_w * norm_inv
        return np.where(np.isfinite(norm_inv), cond, np.inf)


def wrench_factor(W: np.ndarray, *, major: bool = False) -> WrenchFactor:
    """Factorise a stack of wrench matrices: W (N, 6, 6), or component-major (6, 6, N) with ``major``."""
    Wc = W if major else W.transpose(1, 2, 0)
    E, R, M, D = Wc[:3, :3], Wc[:3, 3:], Wc[3:, :3], Wc[3:, 3:]
    G = _mm(D, R.transpose(1, 0, 2))
    S = M - _mm(G, E)
    adj = np.empty_like(S)
    for i in range(3):  # adj(S)[:, i] = row_{i+1} x row_{i+2}
        adj[:, i] = cross_c(S[(i + 1) % 3], S[(i + 2) % 3])
    det = S[0, 0] * adj[0, 0]
    det += S[0, 1] * adj[1, 0]
    det += S[0, 2] * adj[2, 0]
    return WrenchFactor(Wc, G, adj, det)


def wrench_inverse(W: np.ndarray) -> np.ndarray:
    """Batched inverse of W (N, 6, 6), shape (N, 6, 6); exactly singular samples get non-finite values."""
    return wrench_factor(W).inverse().transpose(2, 0, 1)


def wrench_condition(W: np.ndarray, W_inv: np.ndarray | None = None) -> np.ndarray:
    """1-norm condition numbers ||W||_1 ||W^-1||_1 of W (N, 6, 6), shape (N,) (inf where exactly singular).

    The 1-norm rather than the 2-norm: it comes from the closed-form inverse the batched engine forms
    anyway, and it is within a factor 6 of the 2-norm value. ``W_inv``, when given, is used instead of
    the closed form (``np.linalg.inv`` or any other inverse).
    """
    if W_inv is None:
        return wrench_factor(W).condition()
    norm_w = np.max(np.sum(np.abs(W), axis=1), axis=1)
    norm_inv = np.max(np.sum(np.abs(W_inv), axis=1), axis=1)
    return np.where(np.isfinite(norm_inv), norm_w * norm_inv, np.inf)


def platform_demand(p: MechanismParams, pk: PlatformKinematics, config: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The wrench the motion demands of the platform's supports, b with W x = b, shape (N, 6).

    b = [m (Q'' + g z_O) - F_spring w (configuration 2); (I_O alpha + omega x I_O omega) / a], I_O = R I_Q R^T,
    world axes, moments about Q scaled by 1/a like the wrench matrix's. Both engines measure the
    inconsistency of a singular sample, |M^T b| / |b| with M the left null space of W, on this system: one
    definition, one number per pole.
    """
    from pus3sp.model.slide_law import SlideLaw

    I_O = pk.R @ p.inertia_matrix @ np.transpose(pk.R, (0, 2, 1))
    Iw = np.einsum("nij,nj->ni", I_O, pk.omega)
    b = np.empty((pk.R.shape[0], 6))
    b[:, :3] = p.m * pk.ddQ
    b[:, 2] += p.m * p.g
    b[:, 3:] = (np.einsum("nij,nj->ni", I_O, pk.alpha) + np.cross(pk.omega, Iw)) / p.a
    cfg2 = np.asarray(config) == 2
    F_spring = np.asarray(SlideLaw.from_params(p).spring_force(np.asarray(d, dtype=float)), dtype=float)
    b[cfg2, :3] -= F_spring[cfg2, None] * pk.R[cfg2, :, 2]
    return b
