"""Where everything of a chain sits, for batched evaluation: coordinates, cut sides, loop rows.

A chain's joint coordinates x (nv,) are its joint values (angles [rad], positions [m]; continuous joints
as unwrapped angles); :func:`to_q` and :func:`from_q` convert them to and from Pinocchio's q (nq,).
Sides of the cuts are numbered 2 k (link1 of loop k) and 2 k + 1 (link2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import AXIAL_LOOP_TYPES, LOOP_ROWS, ClosedChain, LoopJoint
from pus3sp.closedchain.lie import (
    quaternion_of,
    retract_rotation,
    rotation_matrix_of,
    rotation_rate,
    rotation_vector_of,
)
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
    six: np.ndarray  # (K,) bool: loops with angular raw rows (welds, revolute and prismatic cuts)
    # Raw rows (nraw of them; the final rows nc when no cut is revolute or prismatic): every loop's point
    # coincidence p1 - p2 (3), then the relative rotation (3) of the loops in ang_loops; for a prismatic cut
    # also link1's angular velocity rows (3, ang1_rows). :func:`pus3sp.closedchain.cuts.cut_kinematics` builds
    # them and, for revolute and prismatic cuts, projects them onto the final rows ``loop_rows``.
    lin_rows: np.ndarray  # (K, 3) raw rows of the linear residual of each loop
    ang_rows: np.ndarray  # (K6, 3) raw rows of the angular residual of each loop in ang_loops
    ang_loops: np.ndarray  # (K6,) the loops with angular raw rows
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
    q_of_v: np.ndarray  # (nv,) index in q of each coordinate of a one-dof joint (-1 for a ball's or free body's)
    rub: np.ndarray  # (nv,) bool: continuous joint stored as (cos, sin) in q
    scale: float  # a length of the mechanism [m] (for round-off floors)
    # balls and free bodies (pus3sp.closedchain.lie): the x columns (nr, 3) of each rotation vector and the q
    # indices (nr, 4) of its quaternion; each free body's position columns in x (nf, 3) and in q (nf, 3),
    # and the rows of rot_x holding its rotation
    # cut types and final rows: types (K,) of the loops; loop_rows[k] the final rows of loop k, in the order
    # spherical (f x 3), fixed (f x 3, m x 3), revolute (f x 3, m_b, m_c), prismatic (f_b, f_c, m_a, m_b, m_c)
    types: tuple[str, ...] = ()
    loop_rows: tuple[np.ndarray, ...] = ()
    nraw: int = 0
    # revolute and prismatic cuts (axial): the loops (Ka,), each one's axis frame (Ka, 3, 3) in its link1
    # side's JOINT frame, columns (a, b, c) right-handed, a the axis; the slot of each in ang_loops
    axial_loops: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    axial_frame: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3, 3)))  # [link1, link2] sides
    axial_ang: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    ang1_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=int))  # (Ka, 3), -1 if revolute
    pair_ang1_rows: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=int))
    # raw rows copied unchanged to final rows (all but the projected ones)
    copy_raw: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    copy_final: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    rot_x: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=int))
    rot_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), dtype=int))
    pos_x: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=int))
    pos_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=int))
    pos_rot: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))

    @property
    def projected(self) -> bool:
        """Whether some cut is revolute or prismatic (its final rows are projections of the raw ones)."""
        return bool(self.axial_loops.size)

    @property
    def lie(self) -> bool:
        """Whether the tree has a ball or a free body (their coordinates are not Pinocchio's q)."""
        return bool(self.rot_x.size)


def build_layout(chain: ClosedChain) -> Layout:
    model = chain.model
    q_of_v = np.full(model.nv, -1, dtype=int)
    rub = np.zeros(model.nv, dtype=bool)
    rot_x, rot_q, pos_x, pos_q, pos_rot = [], [], [], [], []
    for j in range(1, model.njoints):
        iq, iv, kind = int(model.idx_qs[j]), int(model.idx_vs[j]), model.joints[j].shortname()
        if kind == "JointModelSpherical":
            rot_x.append([iv, iv + 1, iv + 2])
            rot_q.append([iq, iq + 1, iq + 2, iq + 3])
            continue
        if kind == "JointModelFreeFlyer":
            pos_x.append([iv, iv + 1, iv + 2])
            pos_q.append([iq, iq + 1, iq + 2])
            pos_rot.append(len(rot_x))
            rot_x.append([iv + 3, iv + 4, iv + 5])
            rot_q.append([iq + 3, iq + 4, iq + 5, iq + 6])
            continue
        if model.nvs[j] != 1:
            raise ModelError(
                f"joint {model.names[j]!r} ({kind}) has {model.nvs[j]} degrees of freedom: the engine takes "
                "one-dof joints (revolute, continuous, prismatic), balls (spherical) and free bodies (free-flyer)"
            )
        q_of_v[iv] = iq
        rub[iv] = model.nqs[j] == 2
    K = len(chain.constraints)
    types = tuple(lj.type for lj in chain.loops)
    six = np.array([t != "spherical" for t in types], dtype=bool)
    sizes = np.where(six, 6, 3)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
    lin_rows = offsets[:, None] + np.arange(3)
    ang_loops = np.flatnonzero(six)
    ang_rows = offsets[ang_loops][:, None] + 3 + np.arange(3)
    axial_loops = np.array([k for k, t in enumerate(types) if t in AXIAL_LOOP_TYPES], dtype=int)
    prismatic = [int(k) for k in axial_loops if types[k] == "prismatic"]
    ang1_rows = np.full((axial_loops.size, 3), -1, dtype=int)
    nraw = int(sizes.sum())
    for i, k in enumerate(axial_loops.tolist()):
        if k in prismatic:
            ang1_rows[i] = nraw + np.arange(3)
            nraw += 3
    final = np.cumsum([0] + [LOOP_ROWS[t] for t in types])
    loop_rows = tuple(np.arange(final[k], final[k + 1]) for k in range(K))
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
            mask[i, model.idx_vs[s] : model.idx_vs[s] + model.nvs[s]] = 1.0
    pairs = [(side, int(c)) for first in (0, 1) for side in range(first, 2 * K, 2) for c in np.flatnonzero(mask[side])]
    pair_side = np.array([p[0] for p in pairs], dtype=int)
    pair_col = np.array([p[1] for p in pairs], dtype=int)
    ang_of_loop = np.full((K, 3), -1, dtype=int)
    ang_of_loop[ang_loops] = ang_rows
    ang1_of_loop = np.full((K, 3), -1, dtype=int)
    ang1_of_loop[axial_loops] = ang1_rows
    link1_pair = (pair_side % 2 == 0)[:, None]
    axial_frame = np.empty((axial_loops.size, 2, 3, 3))
    for i, k in enumerate(axial_loops.tolist()):
        for s in (0, 1):
            axial_frame[i, s] = side_M[2 * k + s, :3, :3] @ axis_frame(chain.loops[k])
    copy_raw, copy_final = [], []
    for k, t in enumerate(types):
        raw = [*lin_rows[k], *ang_of_loop[k]] if six[k] else list(lin_rows[k])
        kept = {"revolute": raw[:3], "prismatic": []}.get(t, raw)
        copy_raw += kept
        copy_final += list(loop_rows[k][: len(kept)])
    seg = np.zeros((len(pairs), 2 * K))
    seg[np.arange(len(pairs)), pair_side] = 1.0
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    scale = 1.0 + max(float(np.linalg.norm(data.oMi[j].translation)) for j in range(model.njoints))
    return Layout(
        nq=model.nq,
        nv=model.nv,
        nc=int(final[-1]),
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
        rot_x=np.array(rot_x, dtype=int).reshape(-1, 3),
        rot_q=np.array(rot_q, dtype=int).reshape(-1, 4),
        pos_x=np.array(pos_x, dtype=int).reshape(-1, 3),
        pos_q=np.array(pos_q, dtype=int).reshape(-1, 3),
        pos_rot=np.array(pos_rot, dtype=int),
        scale=scale,
        types=types,
        loop_rows=loop_rows,
        nraw=nraw,
        axial_loops=axial_loops,
        axial_frame=axial_frame,
        axial_ang=np.searchsorted(ang_loops, axial_loops),
        ang1_rows=ang1_rows,
        pair_ang1_rows=np.where(link1_pair, ang1_of_loop[pair_side // 2], -1),
        copy_raw=np.array(copy_raw, dtype=int),
        copy_final=np.array(copy_final, dtype=int),
    )


def axis_frame(lj: LoopJoint) -> np.ndarray:
    """The axis frame (3, 3) of a revolute or prismatic cut in link1's cut frame: columns (a, b, c), a the unit
    axis, b = the unit of e x a with e the cut frame's axis least aligned with a, c = a x b (right-handed)."""
    a = np.asarray(lj.axis, dtype=float)
    a = a / np.linalg.norm(a)
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    b = np.cross(e, a)
    b /= np.linalg.norm(b)
    return np.column_stack([a, b, np.cross(a, b)])


def to_q(L: Layout, x: np.ndarray) -> np.ndarray:
    """Configurations q (M, nq) from joint coordinates x (M, nv) (angles, positions; a ball's or a free body's
    rotation as a rotation vector, :mod:`~pus3sp.closedchain.lie`)."""
    if not L.lie and L.nq == L.nv and not np.any(L.rub) and np.array_equal(L.q_of_v, np.arange(L.nv)):
        return x
    q = np.empty((x.shape[0], L.nq))
    plain = ~L.rub & (L.q_of_v >= 0)
    q[:, L.q_of_v[plain]] = x[:, plain]
    q[:, L.q_of_v[L.rub]] = np.cos(x[:, L.rub])
    q[:, L.q_of_v[L.rub] + 1] = np.sin(x[:, L.rub])
    for cols, idx in zip(L.rot_x, L.rot_q):
        q[:, idx] = quaternion_of(x[:, cols])
    for cols, idx in zip(L.pos_x, L.pos_q):
        q[:, idx] = x[:, cols]
    return q


def from_q(L: Layout, q: np.ndarray) -> np.ndarray:
    """Joint coordinates x (M, nv) from configurations q (M, nq) (continuous joints unwrapped in time)."""
    q = np.atleast_2d(q)
    if not L.lie:
        x = np.array(q[:, L.q_of_v], dtype=float)
    else:
        x = np.zeros((q.shape[0], L.nv))
        one = L.q_of_v >= 0
        x[:, one] = q[:, L.q_of_v[one]]
        for cols, idx in zip(L.rot_x, L.rot_q):
            x[:, cols] = rotation_vector_of(q[:, idx])
        for cols, idx in zip(L.pos_x, L.pos_q):
            x[:, cols] = q[:, idx]
    if np.any(L.rub):
        x[:, L.rub] = np.unwrap(np.arctan2(q[:, L.q_of_v[L.rub] + 1], q[:, L.q_of_v[L.rub]]), axis=0)
    return x


def retract(L: Layout, x: np.ndarray, cols: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """The coordinates (M, nv) reached from x (M, nv) by the velocity-space step dx (M, len(cols)) on the
    columns cols: added for one-dof joints; for a ball or a free body's rotation exp(theta_new) =
    exp(theta) exp(d omega), for a free body's position p + R(theta) dv (Pinocchio's local velocities)."""
    out = x.copy()
    if not L.lie:
        out[:, cols] += dx
        return out
    dv = np.zeros_like(x)
    dv[:, cols] = dx
    one = L.q_of_v >= 0
    out[:, one] += dv[:, one]
    for k, pc in enumerate(L.pos_x):
        out[:, pc] += np.einsum("mij,mj->mi", rotation_matrix_of(x[:, L.rot_x[L.pos_rot[k]]]), dv[:, pc])
    for rc in L.rot_x:
        out[:, rc] = retract_rotation(x[:, rc], dv[:, rc])
    return out


def coordinate_rates(L: Layout, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """x' (M, nv) for the velocities v (M, nv) at x: v itself for one-dof joints; Jr^-1(theta) omega for a
    rotation vector, R(theta) v for a free body's position (what predictions extrapolate x with)."""
    if not L.lie:
        return v
    out = np.array(v, dtype=float)
    for k, pc in enumerate(L.pos_x):
        out[:, pc] = np.einsum("mij,mj->mi", rotation_matrix_of(x[:, L.rot_x[L.pos_rot[k]]]), v[:, pc])
    for rc in L.rot_x:
        out[:, rc] = rotation_rate(x[:, rc], v[:, rc])
    return out


def coordinate_owners(model: pin.Model) -> list[str]:
    """The name of the joint that owns each coordinate of v (nv,)."""
    owner = [""] * int(model.nv)
    for j in range(1, model.njoints):
        for k in range(int(model.nvs[j])):
            owner[int(model.idx_vs[j]) + k] = str(model.names[j])
    return owner


def coordinate_names(model: pin.Model) -> list[str]:
    """The name of each coordinate of v (nv,): a one-dof joint's name; a ball's ``<joint>_rx``, ``_ry``,
    ``_rz`` (rotation vector); a free body's ``<joint>_x``, ``_y``, ``_z`` (origin) then ``_rx`` .. ``_rz``."""
    names = [""] * int(model.nv)
    for j in range(1, model.njoints):
        iv, nv, name = int(model.idx_vs[j]), int(model.nvs[j]), str(model.names[j])
        if nv == 1:
            names[iv] = name
            continue
        suffixes = ("rx", "ry", "rz") if nv == 3 else ("x", "y", "z", "rx", "ry", "rz")[:nv]
        for k, suffix in enumerate(suffixes):
            names[iv + k] = f"{name}_{suffix}"
    return names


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
    by_size: dict[int, tuple[list[list[int]], list[list[int]]]] = {}
    for loops in members.values():
        rows = sorted(int(r) for k in loops for r in L.loop_rows[k])
        block_cols = sorted(set().union(*(loop_cols[k] for k in loops)))
        if len(rows) != len(block_cols):
            return None
        by_size.setdefault(len(rows), ([], []))[0].append(rows)
        by_size[len(rows)][1].append(block_cols)
    return Blocks(tuple((np.array(r), np.array(c)) for r, c in by_size.values()))
