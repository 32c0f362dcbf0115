"""Where everything of a chain sits, for batched evaluation: coordinates, cut sides, loop rows.

A chain's joint coordinates x (nv,) are its joint values (angles [rad], positions [m]; continuous joints
as unwrapped angles); :func:`to_q` and :func:`from_q` convert them to and from Pinocchio's q (nq,).
Sides of the cuts are numbered 2 k (link1 of loop k) and 2 k + 1 (link2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.linalg import Blocks
from pus3sp.errors import ModelError

#: Placements read per sample: (M, n, 12), slot i the joint ``read[0] + i``: its world rotation in
#: column-major order (9), then its world origin (3) [m]: Pinocchio's own storage of ``data.oMi``.
Placements = np.ndarray


SE3_DOUBLES = 12


def rotations(P: np.ndarray) -> np.ndarray:
    """World rotations (..., 3, 3) from placements (..., 12) (a view): Pinocchio stores R column-major."""
    return np.swapaxes(P[..., :9].reshape(*P.shape[:-1], 3, 3), -1, -2)


@dataclass(frozen=True)
class Layout:
    """Where everything sits, for batched evaluation of the cut kinematics.

    Sides are numbered 2 k (link1 of loop k) and 2 k + 1 (link2). The placements of the joints
    ``read[0] <= j < read[1]`` are read per sample (slot j - read[0]; ``side_slot`` is each side's).
    """

    nq: int
    nv: int
    nc: int
    K: int
    six: np.ndarray  # (K,) bool: weld loops
    lin_rows: np.ndarray  # (K, 3) rows of the linear residual of each loop
    ang_rows: np.ndarray  # (K6, 3) rows of the angular residual of each weld loop
    ang_loops: np.ndarray  # (K6,) the weld loops
    read: tuple[int, int]  # the range of joint ids whose placements are read per sample
    side_slot: np.ndarray  # (2K,) slot of each side's joint in the placements read
    side_t: np.ndarray  # (2K, 3) cut point in its joint's frame [m]
    side_R: np.ndarray  # (2K, 3, 3) cut frame's rotation in its joint's frame
    side_mask: np.ndarray  # (2K, nv) 1.0 on the columns of the joints supporting the side's body
    # The (side, column) pairs where a side's Jacobian can be nonzero: link1 sides first (n_link1 pairs),
    # then link2 sides; each pair's loop, its loop's rows (linear (Np, 3); angular (Np, 3), -1 unless a
    # weld), and seg (Np, 2K): 1.0 where the pair belongs to the side.
    pair_side: np.ndarray
    pair_col: np.ndarray
    pair_lin_rows: np.ndarray
    pair_ang_rows: np.ndarray
    n_link1: int
    seg: np.ndarray
    q_of_v: np.ndarray  # (nv,) index in q of each coordinate
    rub: np.ndarray  # (nv,) bool: continuous joint stored as (cos, sin) in q
    scale: float  # a length of the mechanism [m] (for round-off floors)


def build_layout(chain: ClosedChain) -> Layout:
    model = chain.model
    q_of_v = np.zeros(model.nv, dtype=int)
    rub = np.zeros(model.nv, dtype=bool)
    for j in range(1, model.njoints):
        if model.nvs[j] != 1:
            raise ModelError(
                f"joint {model.names[j]!r} ({model.joints[j].shortname()}) has {model.nvs[j]} degrees of "
                "freedom: the trajectory engine supports one-dof joints (revolute, continuous, prismatic); "
                "model a free body by a chain of such joints"
            )
        q_of_v[model.idx_vs[j]] = model.idx_qs[j]
        rub[model.idx_vs[j]] = model.nqs[j] == 2
    K = len(chain.constraints)
    six = np.array([int(c.residualSize()) == 6 for c in chain.constraints], dtype=bool)
    sizes = np.where(six, 6, 3)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
    lin_rows = offsets[:, None] + np.arange(3)
    ang_loops = np.flatnonzero(six)
    ang_rows = offsets[ang_loops][:, None] + 3 + np.arange(3)
    side_joint = np.empty(2 * K, dtype=int)
    side_M = np.empty((2 * K, 4, 4))
    for k, c in enumerate(chain.constraints):
        for s, (j, M) in enumerate(((c.joint1_id, c.joint1_placement), (c.joint2_id, c.joint2_placement))):
            side_joint[2 * k + s] = int(j)
            side_M[2 * k + s] = M.homogeneous
    read = (int(side_joint.min()), int(side_joint.max()) + 1)
    mask = np.zeros((2 * K, model.nv))
    for i, j in enumerate(side_joint.tolist()):
        for s in list(model.supports[j])[1:]:
            mask[i, model.idx_vs[s]] = 1.0
    pairs = [(side, int(c)) for first in (0, 1) for side in range(first, 2 * K, 2) for c in np.flatnonzero(mask[side])]
    pair_side = np.array([p[0] for p in pairs], dtype=int)
    pair_col = np.array([p[1] for p in pairs], dtype=int)
    ang_of_loop = np.full((K, 3), -1, dtype=int)
    ang_of_loop[ang_loops] = ang_rows
    seg = np.zeros((len(pairs), 2 * K))
    seg[np.arange(len(pairs)), pair_side] = 1.0
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    scale = 1.0 + max(float(np.linalg.norm(data.oMi[j].translation)) for j in range(model.njoints))
    return Layout(
        nq=model.nq,
        nv=model.nv,
        nc=int(sizes.sum()),
        K=K,
        six=six,
        lin_rows=lin_rows,
        ang_rows=ang_rows,
        ang_loops=ang_loops,
        read=read,
        side_slot=side_joint - read[0],
        side_t=np.ascontiguousarray(side_M[:, :3, 3]),
        side_R=np.ascontiguousarray(side_M[:, :3, :3]),
        side_mask=mask,
        pair_side=pair_side,
        pair_col=pair_col,
        pair_lin_rows=lin_rows[pair_side // 2],
        pair_ang_rows=ang_of_loop[pair_side // 2],
        n_link1=int(np.count_nonzero(pair_side % 2 == 0)),
        seg=seg,
        q_of_v=q_of_v,
        rub=rub,
        scale=scale,
    )


def to_q(L: Layout, x: np.ndarray) -> np.ndarray:
    """Configurations q (M, nq) from joint coordinates x (M, nv) (angles, positions)."""
    if L.nq == L.nv and not np.any(L.rub) and np.array_equal(L.q_of_v, np.arange(L.nv)):
        return x
    q = np.empty((x.shape[0], L.nq))
    plain = ~L.rub
    q[:, L.q_of_v[plain]] = x[:, plain]
    q[:, L.q_of_v[L.rub]] = np.cos(x[:, L.rub])
    q[:, L.q_of_v[L.rub] + 1] = np.sin(x[:, L.rub])
    return q


def from_q(L: Layout, q: np.ndarray) -> np.ndarray:
    """Joint coordinates x (M, nv) from configurations q (M, nq) (continuous joints unwrapped in time)."""
    q = np.atleast_2d(q)
    x = np.array(q[:, L.q_of_v], dtype=float)
    if np.any(L.rub):
        x[:, L.rub] = np.unwrap(np.arctan2(q[:, L.q_of_v[L.rub] + 1], q[:, L.q_of_v[L.rub]]), axis=0)
    return x


def coordinate_indices(chain: ClosedChain, joints: Sequence[str], what: str = "independent") -> np.ndarray:
    idx = []
    for name in joints:
        try:
            idx.append(chain.v_index(name))
        except ModelError as exc:
            raise ModelError(f"{what} joint: {exc}") from None
    if len(set(idx)) != len(idx):
        raise ModelError(f"{what} joints {list(joints)} name a joint twice")
    return np.array(idx, dtype=int)


def dependent_blocks(L: Layout, dep: np.ndarray) -> Blocks | None:
    """The blocks of the loop Jacobian of the dependent joints (nc, n_dep) (columns indexed in dep): a
    loop's rows involve the dependent joints supporting either of its sides, and loops that share such a
    joint form one block. None unless there are several blocks, all square (then the linear algebra runs
    on the blocks: LAPACK's cost per matrix grows quickly with its size)."""
    position = {int(c): i for i, c in enumerate(dep)}
    loop_cols = [
        {position[int(c)] for c in np.flatnonzero(L.side_mask[2 * k] + L.side_mask[2 * k + 1]) if int(c) in position}
        for k in range(L.K)
    ]
    parent = list(range(L.K))

    def root(k: int) -> int:
        while parent[k] != k:
            k = parent[k]
        return k

    owner: dict[int, int] = {}
    for k, cols in enumerate(loop_cols):
        for c in cols:
            if c in owner:
                parent[root(k)] = root(owner[c])
            else:
                owner[c] = k
    members: dict[int, list[int]] = {}
    for k in range(L.K):
        members.setdefault(root(k), []).append(k)
    if len(members) < 2 or L.nc != dep.size:
        return None
    ang_of = {int(k): L.ang_rows[i] for i, k in enumerate(L.ang_loops)}
    by_size: dict[int, tuple[list[list[int]], list[list[int]]]] = {}
    for loops in members.values():
        rows = sorted(int(r) for k in loops for r in (*L.lin_rows[k], *ang_of.get(k, ())))
        block_cols = sorted(set().union(*(loop_cols[k] for k in loops)))
        if len(rows) != len(block_cols):
            return None
        by_size.setdefault(len(rows), ([], []))[0].append(rows)
        by_size[len(rows)][1].append(block_cols)
    return Blocks(tuple((np.array(r), np.array(c)) for r, c in by_size.values()))
