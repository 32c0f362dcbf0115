"""Cut kinematics, batched over samples: cut points, closure residuals phi, loop Jacobians J, drifts gamma.

Conventions (all arrays in {world} axes, SI units):
  * cut point p_k of side k of a loop (link1: side 1, link2: side 2); residual phi = p1 - p2, and for
    a ``fixed`` (weld) loop also the rotation vector log(R1 R2^T), shape (nc,);
  * J = d phi / dq, shape (nc, nv): velocity of side 1 relative to side 2 (linear rows, then
    angular rows for a weld);
  * gamma: J a + gamma is the relative (classical) acceleration of the cut, shape (nc,).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.layout import Layout, Placements, rotations
from pus3sp.closedchain.linalg import log3
from pus3sp.vectors import cross_c


@dataclass
class CutKinematics:
    """Cut kinematics of M configurations (see the module docstring)."""

    p: np.ndarray  # (M, 2K, 3) world position of every cut point (sides 2k: link1, 2k + 1: link2)
    phi: np.ndarray  # (M, nc)
    J: np.ndarray  # (M, nc, nv)
    Jw: np.ndarray  # (M, 6, nv) the joint Jacobians (``data.J``: world frame, [linear; angular])

    def subset(self, keep: np.ndarray) -> CutKinematics:
        return CutKinematics(self.p[keep], self.phi[keep], self.J[keep], self.Jw[keep])


def samples_first(x: np.ndarray) -> np.ndarray:
    """x (..., M) as a contiguous (M, ...) array."""
    return np.ascontiguousarray(x.transpose(x.ndim - 1, *range(x.ndim - 1)))


def cut_kinematics(L: Layout, Jw: np.ndarray, P: Placements) -> CutKinematics:
    """Cut points, residuals and the loop Jacobian from the joint Jacobians Jw (M, 6, nv) and placements P.

    A side's point Jacobian is J_side = (Jw_lin - p x Jw_ang) on the columns of the joints supporting its
    body (evaluated on those (side, column) pairs only, samples on the last axis); loop k's rows are
    J_side(2k) - J_side(2k + 1). Temporaries are few and reused: fresh memory costs page faults.
    """
    M = Jw.shape[0]
    Wp = Jw.transpose(1, 2, 0)[:, L.pair_col]  # (6, Np, M)
    Ps = P.transpose(1, 2, 0)[L.side_slot]  # (S, 12, M)
    t = L.side_t[:, :, None, None]
    p = Ps[:, 0:3] * t[:, 0]  # (S, 3, M)
    p += Ps[:, 3:6] * t[:, 1]
    p += Ps[:, 6:9] * t[:, 2]
    p += Ps[:, 9:]
    pp = p[L.pair_side]  # (Np, 3, M)
    Jp = np.empty((L.pair_side.size, 3, M))
    tmp = np.empty((L.pair_side.size, M))
    for i, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):  # Jp_i = W_i - p_a w_b + p_b w_a
        np.multiply(pp[:, b], Wp[3 + a], out=Jp[:, i])
        Jp[:, i] -= np.multiply(pp[:, a], Wp[3 + b], out=tmp)
        Jp[:, i] += Wp[i]
    n1 = L.n_link1
    J = np.zeros((M, L.nc, L.nv))
    col = L.pair_col[:, None]
    # within each group (link1 sides, link2 sides) every (row, column) is distinct
    J[:, L.pair_lin_rows[:n1], col[:n1]] = Jp[:n1].transpose(2, 0, 1)
    J[:, L.pair_lin_rows[n1:], col[n1:]] -= Jp[n1:].transpose(2, 0, 1)
    phi = np.empty((M, L.nc))
    phi[:, L.lin_rows] = (p[0::2] - p[1::2]).transpose(2, 0, 1)
    if L.ang_loops.size:
        weld = L.pair_ang_rows[:, 0] >= 0
        w1, w2 = np.flatnonzero(weld[:n1]), n1 + np.flatnonzero(weld[n1:])
        Wa = Wp[3:].transpose(2, 1, 0)  # (M, Np, 3)
        J[:, L.pair_ang_rows[w1], col[w1]] = Wa[:, w1]
        J[:, L.pair_ang_rows[w2], col[w2]] -= Wa[:, w2]
        s1, s2 = 2 * L.ang_loops, 2 * L.ang_loops + 1
        R = rotations(P[:, L.side_slot])
        R1 = R[:, s1] @ L.side_R[s1]
        R2 = R[:, s2] @ L.side_R[s2]
        phi[:, L.ang_rows] = log3(R1 @ np.swapaxes(R2, -1, -2))
    return CutKinematics(samples_first(p), phi, J, Jw)


def cut_drift(L: Layout, kin: CutKinematics, dJw: np.ndarray, v: np.ndarray) -> np.ndarray:
    """gamma (M, nc) from the cut kinematics, the time variation dJw (M, 6, nv) of the joint Jacobians and
    the velocities v (M, nv). With each side's body's spatial velocity (v_O, omega) at the world origin
    (the joint Jacobian times v on the side's columns), the classical acceleration of its cut point at zero
    joint acceleration is (dJ v)_lin - p x (dJ v)_ang + omega x p_dot, p_dot = v_O + omega x p; the angular
    one is (dJ v)_ang."""
    M = v.shape[0]
    cols = L.pair_col
    WW = np.concatenate([kin.Jw.transpose(1, 2, 0)[:, cols], dJw.transpose(1, 2, 0)[:, cols]])  # (12, Np, M)
    WW *= v.T[cols]
    tw = (WW.transpose(0, 2, 1) @ L.seg).transpose(0, 2, 1)  # (12, S, M): [v_O, omega, (dJ v)_lin, (dJ v)_ang]
    p = kin.p.transpose(2, 1, 0)  # (3, S, M)
    w, d_ang = tw[3:6], tw[9:12]
    pdot = tw[0:3] + cross_c(w, p)
    d_lin = tw[6:9] - cross_c(p, d_ang) + cross_c(w, pdot)
    gammaT = np.empty((L.nc, M))
    gammaT[L.lin_rows] = np.swapaxes(d_lin[:, 0::2] - d_lin[:, 1::2], 0, 1)
    if L.ang_loops.size:
        gammaT[L.ang_rows] = np.swapaxes(d_ang[:, 2 * L.ang_loops] - d_ang[:, 2 * L.ang_loops + 1], 0, 1)
    return samples_first(gammaT)


@dataclass(frozen=True)
class FramePoint:
    """Where a frame sits for its kinematics: its parent joint, its origin t (3,) [m] in the joint's frame,
    and the mask (nv,) of the columns of the joints supporting its body (1.0 there, else 0.0)."""

    joint: int
    t: np.ndarray
    mask: np.ndarray


def frame_points(model: pin.Model, frames: tuple[int, ...]) -> dict[int, FramePoint]:
    """frame id -> its :class:`FramePoint` for each of ``frames`` (Pinocchio frame ids)."""
    out = {}
    for f in frames:
        frame = model.frames[f]
        j = int(frame.parentJoint)
        mask = np.zeros(model.nv)
        for s in list(model.supports[j])[1:]:
            mask[model.idx_vs[s] : model.idx_vs[s] + model.nvs[s]] = 1.0
        out[f] = FramePoint(j, np.array(frame.placement.translation), mask)
    return out


def point_positions(point: FramePoint, P: Placements, lo: int) -> np.ndarray:
    """World positions (M, 3) [m] of a frame's origin from the placements P (M, n, 12) of joints lo, lo + 1, ..."""
    Pj = P[:, point.joint - lo]
    return Pj[:, 9:] + rotations(Pj) @ point.t


def point_jacobians(point: FramePoint, Jw: np.ndarray, p: np.ndarray) -> np.ndarray:
    """LOCAL_WORLD_ALIGNED Jacobians (M, 6, nv) [linear; angular] of the frame with origin p (M, 3), from the
    joint Jacobians Jw (M, 6, nv): linear rows Jw_lin - p x Jw_ang, angular rows Jw_ang, on its body's columns."""
    W = Jw * point.mask
    lin = W[:, :3] - np.cross(p[:, :, None], W[:, 3:], axisa=1, axisb=1, axisc=1)
    return np.concatenate([lin, W[:, 3:]], axis=1)


def point_drifts(point: FramePoint, Jw: np.ndarray, dJw: np.ndarray, v: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Classical accelerations (M, 6) [linear; angular] of the frame at zero joint acceleration, {world} axes,
    from the joint Jacobians Jw, their time variation dJw (M, 6, nv), the velocities v (M, nv) and the
    origin p (M, 3): with the body's spatial velocity (v_O, omega) at the world origin, linear
    (dJ v)_lin - p x (dJ v)_ang + omega x (v_O + omega x p), angular (dJ v)_ang (as :func:`cut_drift`)."""
    tw = np.einsum("mij,mj->mi", Jw * point.mask, v)
    dtw = np.einsum("mij,mj->mi", dJw * point.mask, v)
    w = tw[:, 3:]
    pdot = tw[:, :3] + np.cross(w, p)
    lin = dtw[:, :3] - np.cross(p, dtw[:, 3:]) + np.cross(w, pdot)
    return np.concatenate([lin, dtw[:, 3:]], axis=1)
