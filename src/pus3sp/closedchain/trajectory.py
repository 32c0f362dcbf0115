"""Closed-chain kinematics and inverse dynamics along a whole trajectory, batched over samples.

This is the library's main path for any :class:`~pus3sp.closedchain.model.ClosedChain`:

1. :class:`JointMotion`: the motion of a chosen set of *independent* joints (the actuated ones by
   default): their values, velocities and accelerations at N sample times, and optionally a law
   that evaluates them at any time (to take continuous limits and to locate singular instants).
2. :func:`complete_states`: the consistent state (q, v, a) of the whole tree at every sample. The
   closure phi(q) = 0 is solved by Newton's method for the dependent joints: sequentially on every
   ``stride``-th sample, each warm-started from the previous ones by polynomial extrapolation, then
   on all samples at once, warm-started by cubic Hermite interpolation between those solutions
   (a sample that does not converge so is solved sequentially from its predecessor). Velocities
   and accelerations follow from the linear closures J v = 0, J a + gamma = 0.
3. :func:`trajectory_inverse_dynamics`: one RNEA pass per sample, then the force balance
   ``[S^T J^T] (u, lambda) = RNEA(q, v, a) - tau_known`` solved for all samples together: the
   generalized forces u of the unknown joints (actuators), every cut's wrench lambda, every
   requested tree joint's wrench, the residuals, the rank and conditioning, and the singular
   samples and instants classified (``removable`` with its continuous limit, ``parallel`` located
   in time, ``indeterminate``; :mod:`pus3sp.closedchain.singular`). Cut-force components that no
   motion can determine (a planar loop cut by a spherical joint) are named and left undetermined
   (NaN), the actuator force still unique.

Per sample only the Pinocchio passes that are needed run (Jacobians at q, their time variation at
(q, v), RNEA at (q, v, a)) and their results are copied out, each in one copy: ``data.J``, and the
placements ``data.oMi`` and joint wrenches ``data.f`` through a live view of Pinocchio's contiguous
storage (checked when a chain is first used; joint by joint otherwise). Everything else is batched
over the samples with numpy: the cut kinematics with the samples on the last axis (long contiguous
loops), the linear solves of the dependent joints block by block where the loops split them (each
leg of a parallel mechanism closing its own loop).

Conventions (all arrays in {world} axes, SI units):
  * cut point p_k of side k of a loop (link1: side 1, link2: side 2); residual phi = p1 - p2, and for
    a ``fixed`` (weld) loop also the rotation vector log(R1 R2^T), shape (nc,);
  * J = d phi / dq, shape (nc, nv): velocity of side 1 relative to side 2 (linear rows, then
    angular rows for a weld);
  * gamma: J a + gamma is the relative (classical) acceleration of the cut, shape (nc,);
  * lambda: the wrench that link2's body exerts on link1's body at the cut: force [N] and, for a
    weld, moment [N m] about the cut point; link2's body receives -lambda.

Only joints with one degree of freedom (revolute, continuous, prismatic; fixed joints vanish) are
supported in the tree here; model a free body by a chain of such joints.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.model import ClosedChain
from pus3sp.errors import ClosureError, ModelError, MotionError, SingularityError
from pus3sp.motion.files import DerivativeErrors, read_motion_table, spline_derivatives
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances
from pus3sp.vectors import cross_c


def _dgesv(*args: Any, **kwargs: Any) -> Any:
    """LAPACK's dgesv (scipy), imported on first use: scipy.linalg costs ~0.3 s to import."""
    global _dgesv
    from scipy.linalg.lapack import dgesv

    _dgesv = dgesv
    return dgesv(*args, **kwargs)


#: Samples solved sequentially (the continuation) are every STRIDE-th one; the others are polished
#: together from the interpolated guesses.
STRIDE = 16
MAX_NEWTON = 30
MAX_POLISH = 4

JointLaw = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


# --------------------------------------------------------------------------------------------------
# The motion of the independent joints
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class JointMotion:
    """Values of the independent joints at N samples.

    Attributes:
        joints: names of the independent joints (one-dof), shape (k,).
        t: sample times [s], shape (N,), in any order (the continuation runs in time order; a repeated
            time is a jump, e.g. of a law's configuration); strictly increasing for a motion built
            from samples.
        q, v, a: joint values [rad or m], velocities and accelerations, each shape (N, k).
        law: ``law(t) -> (q, v, a)`` at any times within ``[t[0], t[-1]]`` (shapes (M, k)), or None
            (then a singular instant between samples is not located and a sample exactly on a
            removable singularity raises :class:`~pus3sp.errors.SingularityError`).
        derivative_errors: for motions whose derivatives came from a spline
            (:meth:`from_samples`), the spline's error estimate per joint; else None.
    """

    joints: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    law: JointLaw | None = field(default=None, compare=False, repr=False)
    derivative_errors: DerivativeErrors | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        t = np.asarray(self.t, dtype=float)
        object.__setattr__(self, "t", t)
        k = len(self.joints)
        if t.ndim != 1 or t.size == 0:
            raise MotionError(f"t has shape {t.shape}; expected (N,) with N >= 1")
        if not np.all(np.isfinite(t)):
            raise MotionError("sample times must be finite")
        for name in ("q", "v", "a"):
            x = np.asarray(getattr(self, name), dtype=float)
            if x.ndim == 1 and k == 1:
                x = x[:, None]
            if x.shape != (t.size, k):
                raise MotionError(
                    f"{name} has shape {x.shape}; expected ({t.size}, {k}) for joints {list(self.joints)}"
                )
            if not np.all(np.isfinite(x)):
                n, j = np.argwhere(~np.isfinite(x))[0]
                raise MotionError(f"{name} of joint {self.joints[j]!r} is not finite at sample {n} (t = {t[n]!r} s)")
            object.__setattr__(self, name, x)

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def t_span(self) -> tuple[float, float]:
        return float(self.t[0]), float(self.t[-1])

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, a) at the times t (M,), each (M, k), from the law.

        Raises:
            SingularityError: the motion has no law.
        """
        if self.law is None:
            raise SingularityError("this motion is given as samples only: it cannot be evaluated between them")
        q, v, a = self.law(np.asarray(t, dtype=float))
        return tuple(np.asarray(x, dtype=float).reshape(len(t), len(self.joints)) for x in (q, v, a))  # type: ignore[return-value]

    def at(self, t: np.ndarray) -> JointMotion:
        """The motion sampled at the times t (M,) (same law)."""
        q, v, a = self.evaluate(t)
        return JointMotion(self.joints, t, q, v, a, self.law)

    @classmethod
    def from_function(cls, joints: Sequence[str], t: np.ndarray, law: JointLaw) -> JointMotion:
        """Sample a law ``law(t) -> (q, v, a)`` (each (M, k)) at the times t (N,)."""
        t = np.asarray(t, dtype=float)
        q, v, a = law(t)
        return cls(tuple(joints), t, q, v, a, law)

    @classmethod
    def from_samples(
        cls,
        joints: Sequence[str],
        t: np.ndarray,
        q: np.ndarray,
        v: np.ndarray | None = None,
        a: np.ndarray | None = None,
    ) -> JointMotion:
        """A motion from samples; missing derivatives come from a quintic interpolating spline
        (:func:`pus3sp.motion.files.spline_derivatives`), whose error estimate is kept.

        Between samples the motion is the quintic Hermite interpolant of (q, v, a) at the samples
        (``scipy.interpolate.BPoly.from_derivatives``): it passes through every sample's value,
        velocity and acceleration exactly, and is twice continuously differentiable.
        """
        from scipy.interpolate import BPoly

        joints = tuple(joints)
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float).reshape(t.size, len(joints))
        errors = None
        if v is None or a is None:
            dq, ddq, errors = spline_derivatives(t, q)
            v = dq if v is None else v
            a = ddq if a is None else a
        v = np.asarray(v, dtype=float).reshape(q.shape)
        a = np.asarray(a, dtype=float).reshape(q.shape)
        if t.size < 2:
            return cls(joints, t, q, v, a, None, errors)
        polys = [BPoly.from_derivatives(t, np.stack([q[:, j], v[:, j], a[:, j]], axis=1)) for j in range(len(joints))]

        def law(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            tt = np.clip(np.asarray(tt, dtype=float), t[0], t[-1])
            return tuple(np.stack([p(tt, nu) for p in polys], axis=-1) for nu in (0, 1, 2))  # type: ignore[return-value]

        return cls(joints, t, q, v, a, law, errors)


# --------------------------------------------------------------------------------------------------
# Layout of a chain for batched evaluation
# --------------------------------------------------------------------------------------------------


def joint_motion_columns(independent: tuple[str, ...]) -> tuple[list[str], list[str]]:
    """(required, optional) column names of a joint-space motion file for these independent joints."""
    return [f"q_{j}" for j in independent], [f"{c}_{j}" for j in independent for c in ("v", "a")]


def read_joint_motion(path: str | Path, independent: tuple[str, ...]) -> JointMotion:
    """The independent joints' motion from a CSV file (missing derivative columns from a quintic spline).

    Returns a :class:`~pus3sp.closedchain.trajectory.JointMotion`; its ``derivative_errors`` is set
    when a spline supplied a derivative (the estimate of each joint's, NaN where the file gave it).
    """
    required, optional = joint_motion_columns(independent)
    t, cols = read_motion_table(path, required, optional)
    if t.size < 2:
        raise MotionError(f"motion file {str(path)!r} has {t.size} sample: the inverse dynamics needs at least 2")
    k = len(independent)
    q = np.column_stack([cols[f"q_{j}"] for j in independent])
    v = np.full((t.size, k), np.nan)
    a = np.full((t.size, k), np.nan)
    err_v, err_a = np.full(k, np.nan), np.full(k, np.nan)
    for i, j in enumerate(independent):
        if f"v_{j}" in cols:
            v[:, i] = cols[f"v_{j}"]
        if f"a_{j}" in cols:
            a[:, i] = cols[f"a_{j}"]
        if f"v_{j}" not in cols or f"a_{j}" not in cols:
            dq, ddq, err = spline_derivatives(t, q[:, i])
            if f"v_{j}" not in cols:
                v[:, i], err_v[i] = dq, float(err.velocity)
            if f"a_{j}" not in cols:
                a[:, i], err_a[i] = ddq, float(err.acceleration)
    motion = JointMotion.from_samples(independent, t, q, v, a)
    errors = DerivativeErrors(err_v, err_a) if np.any(np.isfinite(err_v) | np.isfinite(err_a)) else None
    return JointMotion(motion.joints, motion.t, motion.q, motion.v, motion.a, motion.law, errors)


@dataclass(frozen=True)
class _Layout:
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


def _layout(chain: ClosedChain) -> _Layout:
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
    return _Layout(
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


def _to_q(L: _Layout, x: np.ndarray) -> np.ndarray:
    """Configurations q (M, nq) from joint coordinates x (M, nv) (angles, positions)."""
    if L.nq == L.nv and not np.any(L.rub) and np.array_equal(L.q_of_v, np.arange(L.nv)):
        return x
    q = np.empty((x.shape[0], L.nq))
    plain = ~L.rub
    q[:, L.q_of_v[plain]] = x[:, plain]
    q[:, L.q_of_v[L.rub]] = np.cos(x[:, L.rub])
    q[:, L.q_of_v[L.rub] + 1] = np.sin(x[:, L.rub])
    return q


def _from_q(L: _Layout, q: np.ndarray) -> np.ndarray:
    """Joint coordinates x (M, nv) from configurations q (M, nq) (continuous joints unwrapped in time)."""
    q = np.atleast_2d(q)
    x = np.array(q[:, L.q_of_v], dtype=float)
    if np.any(L.rub):
        x[:, L.rub] = np.unwrap(np.arctan2(q[:, L.q_of_v[L.rub] + 1], q[:, L.q_of_v[L.rub]]), axis=0)
    return x


def _skew(p: np.ndarray) -> np.ndarray:
    """Cross-product matrices of p (..., 3), shape (..., 3, 3)."""
    S = np.zeros((*p.shape, 3))
    S[..., 0, 1], S[..., 0, 2] = -p[..., 2], p[..., 1]
    S[..., 1, 0], S[..., 1, 2] = p[..., 2], -p[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -p[..., 1], p[..., 0]
    return S


def _log3(R: np.ndarray) -> np.ndarray:
    """Rotation vectors of rotation matrices R (..., 3, 3), shape (..., 3)."""
    w = 0.5 * np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    c = np.clip(0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    s = np.linalg.norm(w, axis=-1)
    theta = np.arctan2(s, c)
    factor = np.where(s > 1e-12, theta / np.where(s > 1e-12, s, 1.0), 1.0 + s**2 / 6.0)
    return w * factor[..., None]


@dataclass
class _Kinematics:
    """Cut kinematics of M configurations (see the module docstring)."""

    p: np.ndarray  # (M, 2K, 3) world position of every cut point (sides 2k: link1, 2k + 1: link2)
    phi: np.ndarray  # (M, nc)
    J: np.ndarray  # (M, nc, nv)
    Jw: np.ndarray  # (M, 6, nv) the joint Jacobians (``data.J``: world frame, [linear; angular])

    def subset(self, keep: np.ndarray) -> _Kinematics:
        return _Kinematics(self.p[keep], self.phi[keep], self.J[keep], self.Jw[keep])


#: Placements read per sample: (M, n, 12), slot i the joint ``read[0] + i``: its world rotation in
#: column-major order (9), then its world origin (3) [m]: Pinocchio's own storage of ``data.oMi``.
Placements = np.ndarray
_SE3_DOUBLES = 12


def _live_rows(views: Sequence[np.ndarray], width: int) -> np.ndarray | None:
    """A live, read-only (len(views), width) view of the memory holding ``views``, when view i starts
    ``i * width`` doubles after view 0 (Pinocchio's aligned vectors of SE3 or Force), else None."""
    start = [x.__array_interface__["data"][0] for x in views]
    if any(a != start[0] + i * width * 8 for i, a in enumerate(start)):
        return None
    rows = np.lib.stride_tricks.as_strided(views[0], shape=(len(views), width), strides=(width * 8, 8))
    rows.flags.writeable = False
    return rows


def _placement_block(model: pin.Model, data: pin.Data) -> np.ndarray | None:
    """A live (njoints, 12) view of every ``data.oMi[j]`` (row j: R_j column-major, then o_j), when
    Pinocchio stores them so, else None.

    Reading one block per sample costs a fraction of reading the placements joint by joint. The layout is
    not part of Pinocchio's API, so it is checked: the addresses and strides, then the view's values
    against ``data.oMi`` after a pass at a configuration away from the neutral one.
    """
    se3 = [data.oMi[j] for j in range(model.njoints)]
    rot = [x.rotation for x in se3]
    if rot[0].strides != (8, 24) or any(
        x.translation.__array_interface__["data"][0] != r.__array_interface__["data"][0] + 72 for r, x in zip(rot, se3)
    ):
        return None
    block = _live_rows(rot, _SE3_DOUBLES)
    if block is None:
        return None
    pin.forwardKinematics(model, data, pin.integrate(model, pin.neutral(model), np.linspace(0.3, 0.9, model.nv)))
    for j in range(model.njoints):
        M = data.oMi[j]
        if not np.array_equal(block[j], np.concatenate([M.rotation.ravel(order="F"), M.translation])):
            return None
    return block


def _force_block(model: pin.Model, data: pin.Data) -> np.ndarray | None:
    """A live (njoints, 6) view of every ``data.f[j].vector`` (RNEA's joint wrenches), checked like
    :func:`_placement_block` (after an RNEA pass), else None."""
    block = _live_rows([data.f[j].vector for j in range(model.njoints)], 6)
    if block is None:
        return None
    q = pin.integrate(model, pin.neutral(model), np.linspace(0.3, 0.9, model.nv))
    pin.rnea(model, data, q, np.linspace(-1.0, 1.0, model.nv), np.linspace(0.5, -0.5, model.nv))
    if not all(np.array_equal(block[j], data.f[j].vector) for j in range(model.njoints)):
        return None
    return block


class _JointByJoint:
    """Stands in for a live block where Pinocchio's storage is not laid out as expected: ``out[...] = self``
    reads the rows lo <= j < hi one joint at a time (numpy converts it through ``__array__``)."""

    def __init__(self, row: Callable[[int], np.ndarray], lo: int, hi: int) -> None:
        self.row, self.joints = row, range(lo, hi)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        return np.array([self.row(j) for j in self.joints], dtype=dtype).reshape(len(self.joints), -1)


def _position_pass(chain: ClosedChain, L: _Layout, q: np.ndarray) -> tuple[np.ndarray, Placements]:
    """One ``computeJointJacobians`` per configuration q (M, nq): the joint Jacobians (M, 6, nv) and the
    placements of the joints ``L.read``."""
    cache = _chain_cache(chain)
    model, data = chain.model, cache.data
    M = q.shape[0]
    Jw = np.empty((M, 6, L.nv))
    P = np.empty((M, L.read[1] - L.read[0], _SE3_DOUBLES))
    placements = cache.placements(*L.read)
    Jview = data.J
    cjj = pin.computeJointJacobians
    for n in range(M):
        cjj(model, data, q[n])
        Jw[n] = Jview
        P[n] = placements
    return Jw, P


def _rotations(P: np.ndarray) -> np.ndarray:
    """World rotations (..., 3, 3) from placements (..., 12) (a view)."""
    return np.swapaxes(P[..., :9].reshape(*P.shape[:-1], 3, 3), -1, -2)


def _samples_first(x: np.ndarray) -> np.ndarray:
    """x (..., M) as a contiguous (M, ...) array."""
    return np.ascontiguousarray(x.transpose(x.ndim - 1, *range(x.ndim - 1)))


def _cut_kinematics(L: _Layout, Jw: np.ndarray, P: Placements) -> _Kinematics:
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
        R = _rotations(P[:, L.side_slot])
        R1 = R[:, s1] @ L.side_R[s1]
        R2 = R[:, s2] @ L.side_R[s2]
        phi[:, L.ang_rows] = _log3(R1 @ np.swapaxes(R2, -1, -2))
    return _Kinematics(_samples_first(p), phi, J, Jw)


def _drift(L: _Layout, kin: _Kinematics, dJw: np.ndarray, v: np.ndarray) -> np.ndarray:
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
    return _samples_first(gammaT)


def _newton_steps(Jd: np.ndarray, phi: np.ndarray, blocks: _Blocks | None = None) -> np.ndarray:
    """Gauss-Newton steps dx (M, n) with Jd dx = -phi (least squares for tall Jd (M, m, n); block by block
    for a block-diagonal one); NaN where Jd is singular."""
    if blocks is not None:
        dx = np.empty((Jd.shape[0], Jd.shape[2]))
        for rows, cols in blocks.groups:
            nb, size = rows.shape
            sub = Jd[:, rows[:, :, None], cols[:, None, :]].reshape(-1, size, size)
            dx[:, cols] = _solve_each(sub, -phi[:, rows].reshape(-1, size)).reshape(-1, nb, size)
        return dx
    if Jd.shape[1] != Jd.shape[2]:
        rhs = -np.einsum("mki,mk->mi", Jd, phi)
        Jd = np.einsum("mki,mkj->mij", Jd, Jd)
    else:
        rhs = -phi
    return _solve_each(Jd, rhs)


def _solve_each(A: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """x (M, n) with A x = rhs for square A (M, n, n); NaN where A is exactly singular."""
    try:
        return np.linalg.solve(A, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.full(rhs.shape, np.nan)
        for n in range(A.shape[0]):
            try:
                out[n] = np.linalg.solve(A[n], rhs[n])
            except np.linalg.LinAlgError:
                pass
        return out


@dataclass(frozen=True)
class _Blocks:
    """A square matrix (N, n, n) that is block diagonal up to permutations of its rows and columns: each
    block is B[:, rows, cols] and every entry outside the blocks is structurally zero. ``groups`` holds,
    per block size s, the rows (nb, s) and columns (nb, s) of its nb blocks."""

    groups: tuple[tuple[np.ndarray, np.ndarray], ...]


def _dependent_blocks(L: _Layout, dep: np.ndarray) -> _Blocks | None:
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
    return _Blocks(tuple((np.array(r), np.array(c)) for r, c in by_size.values()))


# --------------------------------------------------------------------------------------------------
# Batched linear algebra
# --------------------------------------------------------------------------------------------------


def _inverse(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses of square matrices (B, n, n); exactly singular ones give NaN. Returns (inv, ok (B,))."""
    try:
        return np.linalg.inv(M), np.ones(M.shape[0], dtype=bool)
    except np.linalg.LinAlgError:
        out = np.full_like(M, np.nan)
        ok = np.zeros(M.shape[0], dtype=bool)
        for n in range(M.shape[0]):
            try:
                out[n] = np.linalg.inv(M[n])
                ok[n] = True
            except np.linalg.LinAlgError:
                pass
        return out, ok


@dataclass(frozen=True)
class _Pseudo:
    """Pseudo-inverses of tall or square matrices B (N, m, n), m >= n, of full column rank, through their
    column-scaled form Bs = B diag(1 / norms): Bs+ (N, n, m) (the inverse, or R^-1 Q^T of a QR
    factorisation) and cond = |Bs|_1 |Bs+|_1 (the 1-norm condition number of the scaled matrix,
    invariant to the units of B's columns; inf where singular)."""

    norms: np.ndarray  # (N, n) column norms of B
    pinv: np.ndarray  # (N, n, m) pseudo-inverse of Bs
    cond: np.ndarray  # (N,)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Least-squares x (N, n) of B x = rhs (N, m)."""
        return np.einsum("nij,nj->ni", self.pinv, rhs) / self.norms

    def solve_transposed(self, rhs: np.ndarray) -> np.ndarray:
        """Minimum-norm y (N, m) of B^T y = rhs (N, n)."""
        return np.einsum("nji,nj->ni", self.pinv, rhs / self.norms)

    def null_projector_diagonal(self, B: np.ndarray) -> np.ndarray:
        """Diagonal of I - Bs Bs+ (N, m): ~1 on the row directions B^T y does not see (y's components
        there are not determined), 0 on those it fixes."""
        Bs = B / self.norms[:, None, :]
        return 1.0 - np.einsum("nik,nki->ni", Bs, self.pinv)

    def subset(self, keep: np.ndarray) -> _Pseudo:
        return _Pseudo(self.norms[keep], self.pinv[keep], self.cond[keep])


def _column_norms(B: np.ndarray) -> np.ndarray:
    """Euclidean norms of the columns of B (N, m, n), (N, n) (einsum: numpy's reductions over a middle axis
    are several times slower on small matrices)."""
    return np.sqrt(np.einsum("nij,nij->nj", B, B))


def _norm1(B: np.ndarray) -> np.ndarray:
    """1-norms (largest absolute column sum) of B (N, m, n), (N,)."""
    return np.max(np.einsum("nij->nj", np.abs(B)), axis=1)


def _block_inverse(Bs: np.ndarray, blocks: _Blocks) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of a block-diagonal Bs (N, n, n) from its blocks' inverses; (inv, ok (N,))."""
    N, n = Bs.shape[:2]
    inv = np.zeros((N, n, n))
    ok = np.ones(N, dtype=bool)
    for rows, cols in blocks.groups:
        nb, size = rows.shape
        sub, sub_ok = _inverse(Bs[:, rows[:, :, None], cols[:, None, :]].reshape(-1, size, size))
        inv[:, cols[:, :, None], rows[:, None, :]] = sub.reshape(N, nb, size, size)
        ok &= sub_ok.reshape(N, nb).all(axis=1)
    return inv, ok


def _pseudo(B: np.ndarray, blocks: _Blocks | None = None) -> _Pseudo:
    """The pseudo-inverse of B (N, m, n) (block by block when B is square and ``blocks`` are given)."""
    m, n = B.shape[1:]
    norms = _column_norms(B)
    norms = np.where(norms > 0.0, norms, 1.0)
    Bs = B / norms[:, None, :]
    if blocks is not None:
        inv, ok = _block_inverse(Bs, blocks)
    elif m == n:
        inv, ok = _inverse(Bs)
    else:  # through a QR factorisation (the normal equations would square the conditioning)
        Q, R = np.linalg.qr(Bs)
        Rinv, ok = _inverse(R)
        inv = Rinv @ np.swapaxes(Q, 1, 2)
    with np.errstate(invalid="ignore"):
        cond = _norm1(Bs) * _norm1(inv)
    cond = np.where(ok & np.isfinite(cond), cond, np.inf)
    return _Pseudo(norms, inv, cond)


# --------------------------------------------------------------------------------------------------
# State completion
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChainStates:
    """Consistent states of a closed chain at N samples (see the module docstring for conventions).

    Attributes:
        chain: the chain.
        t: sample times [s], (N,).
        independent: names of the independent joints the states were completed from.
        q: configurations (N, nq); v, a: velocities and accelerations (N, nv).
        x: joint coordinates (N, nv) [rad or m] (continuous joints as unwrapped angles).
        J: loop Jacobians (N, nc, nv); gamma: drifts (N, nc).
        cut_points: world position of both cut points of every loop, (N, n_loops, 2, 3) [m]
            (index 0: on link1, 1: on link2).
        closure_residual: (N, 3): max |phi| [m or rad], max |J v|, max |J a + gamma|.
        motion: the independent joints' motion (with its law, if any).
        placements: joint id -> world placement (rotations (N, 3, 3), origins (N, 3)) of the joints
            asked for.
    """

    chain: ClosedChain
    t: np.ndarray
    independent: tuple[str, ...]
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    x: np.ndarray
    J: np.ndarray
    gamma: np.ndarray
    cut_points: np.ndarray
    closure_residual: np.ndarray
    motion: JointMotion | None = field(default=None, repr=False, compare=False)
    placements: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False, compare=False)
    _dep_pinv: _Pseudo | None = field(default=None, repr=False, compare=False)

    def __len__(self) -> int:
        return int(self.t.size)

    def is_valid(self, tol: Tolerances = DEFAULT_TOLERANCES) -> bool:
        """True when every closure residual is within ``tol.loop``."""
        return bool(np.all(self.closure_residual <= tol.loop))


def _independent_indices(chain: ClosedChain, joints: Sequence[str], what: str = "independent") -> np.ndarray:
    idx = []
    for name in joints:
        try:
            idx.append(chain.v_index(name))
        except ModelError as exc:
            raise ModelError(f"{what} joint: {exc}") from None
    if len(set(idx)) != len(idx):
        raise ModelError(f"{what} joints {list(joints)} name a joint twice")
    return np.array(idx, dtype=int)


def _complement(n: int, idx: np.ndarray) -> np.ndarray:
    """The indices 0 <= i < n not in idx, sorted (numpy's setdiff1d costs a hundred times more here)."""
    keep = np.ones(n, dtype=bool)
    keep[idx] = False
    return np.flatnonzero(keep)


def _where(motion: JointMotion, n: int) -> str:
    return f"sample {n} (t = {float(motion.t[n])!r} s)"


#: Levi-Civita tensor as a (3, 9) matrix: (p @ _NEG_EPS).reshape(3, 3) is the cross-product matrix of p.
_NEG_EPS = -np.array(
    [[0, 0, 0, 0, 0, 1, 0, -1, 0], [0, 0, -1, 0, 0, 0, 1, 0, 0], [0, 1, 0, -1, 0, 0, 0, 0, 0]], dtype=float
)
#: A Newton step of the continuation this small (rad or m) is accepted without another evaluation: the
#: error left is of the order of its square (~1e-8), which only seeds the interpolated guesses; every
#: sample is polished to round-off and checked afterwards.
ACCEPT_STEP = 1e-4
#: A continuation step is trusted when it moves no joint by more than MAX_MOVE (rad or m) and Newton
#: corrected its prediction by at most TRUST_FRACTION of that move (or MIN_CORRECTION): a long step, or a
#: correction of the order of the move itself, means that the prediction was poor and that Newton may
#: have landed on another assembly mode; the step is then halved.
MAX_MOVE = 0.2
TRUST_FRACTION = 0.25
MIN_CORRECTION = 1e-3
#: A sample polished from its interpolated guess that lands farther than this from it (rad or m) left the
#: anchors' assembly mode (e.g. across a turning point of a joint, where J_dep is nearly singular); it is
#: solved again from its predecessor.
MAX_INTERPOLATION_ERROR = TRUST_FRACTION * MAX_MOVE


def _trusted(correction: np.ndarray, move: np.ndarray) -> bool:
    """Whether a continuation step, its Newton correction (nv,) and its predicted move (nv,), is trusted."""
    step = float(np.abs(move + correction).max())
    return step <= MAX_MOVE and float(np.abs(correction).max()) <= max(MIN_CORRECTION, TRUST_FRACTION * step)


class _Solver:
    """Newton's method on the closure for the dependent coordinates, for single samples or batches."""

    def __init__(self, chain: ClosedChain, L: _Layout, ind: np.ndarray, tol: Tolerances) -> None:
        self.chain, self.L, self.ind = chain, L, ind
        self.dep = _complement(L.nv, ind)
        self.blocks = _chain_cache(chain).blocks(self.dep)
        self.data = _shared_data(chain)
        # Newton stops at this residual; a residual that stagnates below tol.loop is the round-off floor.
        self.target = max(1e-13, 1e2 * np.finfo(float).eps * L.scale)
        self.loop_tol = tol.loop
        if L.nc < self.dep.size:
            raise ClosureError(
                f"the {ind.size} independent joint(s) leave {self.dep.size} dependent coordinates but the loops "
                f"give only {L.nc} equations: the chosen joints do not determine the state (choose at least "
                f"{self.dep.size - L.nc} more)"
            )
        # Single-sample evaluation: live views into data, constant buffers.
        self._identity_q = not np.any(L.rub) and np.array_equal(L.q_of_v, np.arange(L.nv))
        self._Jview = self.data.J
        self._placements = _chain_cache(chain).placements(*L.read)
        self._P = np.empty((L.read[1] - L.read[0], _SE3_DOUBLES))
        self._Pflat = self._P.reshape(-1)
        # the cut points p (S * 3,) = G @ P.ravel(): p_s = o_j + R_j t_s, R_j column-major in P
        S = L.side_slot.size
        G = np.zeros((S, 3, self._P.shape[0], _SE3_DOUBLES))
        for side, slot in enumerate(L.side_slot.tolist()):
            for a in range(3):
                G[side, a, slot, 9 + a] = 1.0
                G[side, a, slot, a:9:3] = L.side_t[side]
        self._G = G.reshape(3 * S, -1)
        self._mask3 = L.side_mask[:, None, :]

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, Placements, _Kinematics]:
        Jw, P = _position_pass(self.chain, self.L, _to_q(self.L, x))
        return Jw, P, _cut_kinematics(self.L, Jw, P)

    def evaluate_one(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """phi (nc,) and J (nc, nv) at one configuration x (nv,), with as few numpy operations as possible."""
        L = self.L
        if L.ang_loops.size:  # weld loops: the general path
            kin = self.evaluate(x[None])[2]
            return kin.phi[0], kin.J[0]
        q = x if self._identity_q else _to_q(L, x[None])[0]
        pin.computeJointJacobians(self.chain.model, self.data, q)
        self._P[...] = self._placements
        p = (self._G @ self._Pflat).reshape(-1, 3)
        Jw = self._Jview
        Js = (Jw[:3] - (p @ _NEG_EPS).reshape(-1, 3, 3) @ Jw[3:]) * self._mask3
        return (p[0::2] - p[1::2]).reshape(-1), (Js[0::2] - Js[1::2]).reshape(-1, L.nv)

    def step(self, kin: _Kinematics) -> np.ndarray:
        """Newton steps of the dependent coordinates (M, n_dep) (NaN where J_dep is singular)."""
        return _newton_steps(kin.J[:, :, self.dep], kin.phi, self.blocks)

    def _solve_one(self, J: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
        """Least-squares solution of J_dep X = rhs (nc, r) for one sample, or None if J_dep is singular."""
        Jd = J[:, self.dep]
        if Jd.shape[0] != Jd.shape[1]:
            rhs = Jd.T @ rhs
            Jd = Jd.T @ Jd
        sol, info = _dgesv(Jd, rhs)[2:]
        return sol if info == 0 and math.isfinite(sol.sum()) else None

    def singular_error(self, J: np.ndarray, where: str, res: float) -> ClosureError:
        cond = _pseudo(J[None][:, :, self.dep]).cond[0]
        return ClosureError(
            f"{where}: the chosen joints do not determine the state: the loop Jacobian of the dependent "
            f"joints is singular (cond = {cond:.3e}) at max |phi| = {res:.3e}"
        )

    def newton(
        self, x0: np.ndarray, v_ind: np.ndarray, where: str, accept: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Newton with backtracking from one guess x0 (nv,).

        Returns the solution and the dependent velocities (n_dep,) for the independent ones ``v_ind`` from
        the last Jacobian evaluated. With ``accept`` > 0 a step smaller than it (rad or m) ends the
        iteration unevaluated (its error is of the order of its square).

        Raises:
            ClosureError: no convergence, no reduction of the residual, or a singular J_dep.
        """
        x = x0.copy()
        phi, J = self.evaluate_one(x)
        res = float(np.abs(phi).max())
        rhs = np.empty((phi.size, 2))
        for _ in range(MAX_NEWTON):
            np.negative(phi, out=rhs[:, 0])
            np.matmul(J[:, self.ind], -v_ind, out=rhs[:, 1])
            sol = self._solve_one(J, rhs)
            if sol is None:
                raise self.singular_error(J, where, res)
            dx, v_dep = sol[:, 0], sol[:, 1]
            if res <= self.target:
                return x, v_dep
            if accept > 0.0 and float(np.abs(dx).max()) <= accept:
                x[self.dep] += dx
                return x, v_dep
            step = 1.0
            while True:
                x_try = x.copy()
                x_try[self.dep] += step * dx
                phi_t, J_t = self.evaluate_one(x_try)
                res_t = float(np.abs(phi_t).max())
                if res_t < res:
                    break
                step *= 0.5
                if step < 1e-4:
                    if res <= self.loop_tol:  # the round-off floor: accept
                        return x, v_dep
                    if _pseudo(J[None][:, :, self.dep]).cond[0] * np.finfo(float).eps > 1e-2:
                        raise self.singular_error(J, where, res)
                    raise ClosureError(
                        f"{where}: the loop closure cannot be met: no Newton step reduces max |phi| = {res:.3e} "
                        "(the independent joints' values are unreachable, or the configuration is singular)"
                    )
            x, phi, J, res = x_try, phi_t, J_t, res_t
        if res <= self.loop_tol:
            return x, self._solve_one(J, (-J[:, self.ind] @ v_ind)[:, None])[:, 0]  # type: ignore[index]
        raise ClosureError(
            f"{where}: the loop closure did not converge in {MAX_NEWTON} Newton steps (max |phi| = {res:.3e})"
        )


def _predict(xs: list[np.ndarray], vs: list[np.ndarray], ts: list[float], t: float) -> np.ndarray:
    """Prediction at t from the last solutions: the cubic Hermite through the last two (x, v), extrapolated;
    a first-order Taylor step from the only one."""
    if len(xs) == 1 or ts[-1] <= ts[-2]:
        return xs[-1] + (t - ts[-1]) * vs[-1]
    t0, t1 = ts[-2], ts[-1]
    h = t1 - t0
    s = (t - t0) / h
    s2, s3 = s * s, s * s * s
    w = np.array([2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * h, -2 * s3 + 3 * s2, (s3 - s2) * h])
    return w @ np.array([xs[-2], vs[-2], xs[-1], vs[-1]])


_History = tuple[list[np.ndarray], list[np.ndarray], list[float]]  # solutions x, velocities v, times t

#: Sub-steps tried (in halvings) to bridge one sample interval through the motion's law.
MAX_BRIDGE_HALVINGS = 6


def _bridge(
    solver: _Solver,
    motion: JointMotion,
    n: int,
    hist: _History,
    landing: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """The solution at sample n + 1 walked to from sample n through the motion's law (:func:`_walk`); the
    intermediate solutions join ``hist``. Without a law, or when no walk is trusted, the direct landing is
    kept (the samples define the motion)."""
    end = (float(motion.t[n + 1]), motion.q[n + 1], motion.v[n + 1])
    walked = None if motion.law is None else _walk(solver, motion, hist, end, _where(motion, n + 1))
    if walked is None:
        return landing
    start = len(hist[0][-2:])  # the intermediate solutions join the history, the landing is the caller's
    hist[0].extend(walked[0][start:-1])
    hist[1].extend(walked[1][start:-1])
    hist[2].extend(walked[2][start:-1])
    return walked[0][-1], walked[1][-1][solver.dep]


def _walk(
    solver: _Solver, motion: JointMotion, hist: _History, end: tuple[float, np.ndarray, np.ndarray], where: str
) -> _History | None:
    """Continue the last solutions of ``hist`` to the time ``end[0]`` (where the independent joints are at
    ``end[1]`` with rates ``end[2]``) through 2, 4, ... 64 equal steps along the motion's law, every step
    trusted (:func:`_trusted`): the last two solutions of hist, then every step's, or None."""
    L, ind, dep = solver.L, solver.ind, solver.dep
    t0, t1 = hist[2][-1], end[0]
    for halvings in range(1, MAX_BRIDGE_HALVINGS + 1):
        times = t0 + (t1 - t0) * np.arange(1, 2**halvings + 1) / 2**halvings
        q_ind, v_ind, _ = motion.evaluate(times[:-1])
        q_ind, v_ind = np.vstack([q_ind, end[1]]), np.vstack([v_ind, end[2]])
        xs, vs, ts = list(hist[0][-2:]), list(hist[1][-2:]), list(hist[2][-2:])
        try:
            for i, t in enumerate(times.tolist()):
                x0 = _predict(xs[-2:], vs[-2:], ts[-2:], t)
                x0[ind] = q_ind[i]
                x, v_dep = solver.newton(x0, v_ind[i], where, accept=ACCEPT_STEP)
                if not _trusted(x - x0, x0 - xs[-1]):
                    break
                xs.append(x)
                vs.append(_full(L, ind, dep, v_ind[i], v_dep))
                ts.append(t)
            else:
                return xs, vs, ts
        except ClosureError:
            continue
    return None


def _near(
    solver: _Solver, motion: JointMotion, t: np.ndarray, x_from: np.ndarray, v_from: np.ndarray, t_from: np.ndarray
) -> tuple[np.ndarray, _Kinematics]:
    """The closure at the times t (M,) (solutions (M, nv) and their cut kinematics), each continued from a
    state (x_from, v_from (M, nv) at t_from (M,)) of the same assembly mode: from it directly, all together,
    and where that step is not trusted (:func:`_trusted`: a long sample interval), walked to through the
    motion's law."""
    at = motion.at(np.asarray(t, dtype=float))
    x0 = np.array(x_from, dtype=float)
    x0[:, solver.ind] = at.q
    X, kin = _polish(solver, at, x0)
    redo = []
    for i in range(t.size):
        if _trusted(X[i] - x0[i], x0[i] - x_from[i]):
            continue
        start = ([x_from[i]], [v_from[i]], [float(t_from[i])])
        walked = _walk(solver, motion, start, (float(t[i]), at.q[i], at.v[i]), _where(at, i))
        if walked is not None:
            x0[i] = walked[0][-1]
            redo.append(i)
    if redo:
        idx = np.array(redo)
        X[idx], again = _polish(solver, _reordered(at, idx), x0[idx])
        for name in ("p", "phi", "J", "Jw"):
            getattr(kin, name)[idx] = getattr(again, name)
    return X, kin


def _first_sample(solver: _Solver, start: np.ndarray, motion: JointMotion) -> tuple[np.ndarray, np.ndarray]:
    """The first sample from the start configuration: directly, else by moving the independent joints
    there in 4, 16 then 64 steps (a homotopy), each step solved from the previous one."""
    ind, where = solver.ind, _where(motion, 0)
    x_ind, v_ind = motion.q[0], motion.v[0]
    x0 = start.copy()
    x0[ind] = x_ind
    try:
        return solver.newton(x0, v_ind, where)
    except ClosureError as first_error:
        error = first_error
    for steps in (4, 16, 64):
        x = start.copy()
        try:
            for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
                x[ind] = start[ind] + s * (x_ind - start[ind])
                x, v_dep = solver.newton(x, v_ind, where)
            return x, v_dep
        except ClosureError:
            continue
    raise ClosureError(f"the closure is not met at the first sample: {error}") from None


def complete_states(
    chain: ClosedChain,
    motion: JointMotion,
    *,
    q0: np.ndarray | None = None,
    q_guess: np.ndarray | None = None,
    placements: Sequence[int] = (),
    tol: Tolerances = DEFAULT_TOLERANCES,
    stride: int = STRIDE,
) -> ChainStates:
    """Consistent (q, v, a) of the whole tree from the motion of the independent joints.

    Args:
        chain: the closed chain.
        motion: the independent joints' motion (their names in ``motion.joints``).
        q0: configuration (nq,) to start the first sample's Newton iteration from (its independent
            joints are replaced by the motion's); default the URDF's zero configuration, which the
            loader checked to be assembled. When Newton does not converge from it directly, the
            independent joints are moved there in 4, 16, then 64 steps.
        q_guess: per-sample initial guesses (N, nq) instead of the continuation (e.g. an analytic
            solution): every sample is then solved from its own guess, all together.
        placements: joint ids whose world placements the states should carry (for joint wrenches).
        tol: ``tol.loop`` is the largest accepted closure residual (Newton itself iterates to
            round-off: 1e-13 m for a mechanism of about a metre).
        stride: every ``stride``-th sample is solved sequentially (see the module docstring).

    Raises:
        ModelError: an independent joint is not a one-dof joint of the model, or the tree has a
            multi-dof joint.
        ClosureError: the closure cannot be met at a sample, or the chosen joints do not determine
            the state there (both naming the sample and its time).
    """
    L = _layout_cache(chain)
    ind = _independent_indices(chain, motion.joints)
    solver = _Solver(chain, L, ind, tol)
    dep = solver.dep
    N = len(motion)
    if q_guess is not None:
        guess = _from_q(L, np.asarray(q_guess, dtype=float).reshape(N, L.nq))
        guess[:, ind] = motion.q
    elif (ordering := _time_order(motion.t)) is not None:  # the continuation runs in time order
        order, back = ordering
        st = complete_states(chain, _reordered(motion, order), q0=q0, placements=placements, tol=tol, stride=stride)
        return _permuted(st, back, motion)
    else:
        start = _from_q(L, pin.neutral(chain.model) if q0 is None else np.asarray(q0, dtype=float))[0]
        x, v_dep = _first_sample(solver, start, motion)
        xs, vs, ts, anchors = [x], [_full(L, ind, dep, motion.v[0], v_dep)], [float(motion.t[0])], [0]
        hist: _History = (list(xs), list(vs), list(ts))  # what predictions start from (anchors and sub-steps)
        n, step = 0, max(1, stride)
        while n < N - 1:
            m = min(n + step, N - 1)
            while True:
                x0 = _predict(hist[0][-2:], hist[1][-2:], hist[2][-2:], float(motion.t[m]))
                x0[ind] = motion.q[m]
                try:
                    x, v_dep = solver.newton(x0, motion.v[m], _where(motion, m), accept=ACCEPT_STEP)
                    if _trusted(x - x0, x0 - hist[0][-1]):
                        break
                    if m == n + 1:  # one sample interval: bridge it through the law, if there is one
                        x, v_dep = _bridge(solver, motion, n, hist, (x, v_dep))
                        break
                except ClosureError:
                    if m == n + 1:
                        raise
                m = n + max(1, (m - n) // 2)  # too far to jump (or to trust the landing): halve the step
            v = _full(L, ind, dep, motion.v[m], v_dep)
            # the next step: as long as this one, or twice as long (up to stride) if this one moved little
            moved = float(np.abs(x - hist[0][-1]).max())
            step = min(max(1, stride), (m - n) * (2 if moved < 0.5 * MAX_MOVE else 1))
            for h in ((xs, vs, ts), hist):
                h[0].append(x)
                h[1].append(v)
                h[2].append(float(motion.t[m]))
            anchors.append(m)
            n = m
        guess = _hermite_guess(motion, np.array(xs), np.array(vs), np.array(anchors))
        guess[:, ind] = motion.q
    X, kin = _polish(solver, motion, guess, max_jump=None if q_guess is not None else MAX_INTERPOLATION_ERROR)
    pd = _pseudo(kin.J[:, :, dep], solver.blocks)
    bad = np.flatnonzero(~(pd.cond * np.finfo(float).eps <= 1e-2))
    if bad.size:
        n = int(bad[0])
        raise ClosureError(
            f"{_where(motion, n)}: the chosen joints {list(motion.joints)} do not determine the state: the loop "
            f"Jacobian of the dependent joints is singular there (cond = {pd.cond[n]:.3e})"
        )
    J = kin.J
    V = np.zeros((N, L.nv))
    V[:, ind] = motion.v
    V[:, dep] = pd.solve(-np.einsum("nij,nj->ni", J[:, :, ind], motion.v))
    q = _to_q(L, X)
    wanted = tuple(dict.fromkeys(int(j) for j in placements))
    dJw, Pw, lo = _velocity_pass(chain, q, V, wanted)
    gamma = _drift(L, kin, dJw, V)
    A = np.zeros((N, L.nv))
    A[:, ind] = motion.a
    A[:, dep] = pd.solve(-np.einsum("nij,nj->ni", J[:, :, ind], motion.a) - gamma)
    res = np.stack(
        [
            np.max(np.abs(kin.phi), axis=1),
            np.max(np.abs(np.einsum("nij,nj->ni", J, V)), axis=1),
            np.max(np.abs(np.einsum("nij,nj->ni", J, A) + gamma), axis=1),
        ],
        axis=1,
    )
    return ChainStates(
        chain=chain,
        t=motion.t.copy(),
        independent=motion.joints,
        q=q,
        v=V,
        a=A,
        x=X,
        J=J,
        gamma=gamma,
        cut_points=kin.p.reshape(N, L.K, 2, 3),
        closure_residual=res,
        motion=motion,
        placements={j: (_rotations(Pw[:, j - lo]), Pw[:, j - lo, 9:]) for j in wanted},
        _dep_pinv=pd,
    )


def _time_order(t: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(order, back) sorting the times t (N,) stably and undoing it, or None when they are in order."""
    if not np.any(np.diff(t) < 0.0):
        return None
    order = np.argsort(t, kind="stable")
    back = np.empty_like(order)
    back[order] = np.arange(order.size)
    return order, back


def _reordered(motion: JointMotion, idx: np.ndarray) -> JointMotion:
    """The samples idx of a motion (the same law and derivative errors)."""
    return JointMotion(
        motion.joints, motion.t[idx], motion.q[idx], motion.v[idx], motion.a[idx], motion.law, motion.derivative_errors
    )


def _permuted(st: ChainStates, idx: np.ndarray, motion: JointMotion | None) -> ChainStates:
    pd = st._dep_pinv
    return ChainStates(
        chain=st.chain,
        t=st.t[idx],
        independent=st.independent,
        q=st.q[idx],
        v=st.v[idx],
        a=st.a[idx],
        x=st.x[idx],
        J=st.J[idx],
        gamma=st.gamma[idx],
        cut_points=st.cut_points[idx],
        closure_residual=st.closure_residual[idx],
        motion=motion,
        placements={j: (R[idx], o[idx]) for j, (R, o) in st.placements.items()},
        _dep_pinv=None if pd is None else pd.subset(idx),
    )


def _full(L: _Layout, ind: np.ndarray, dep: np.ndarray, v_ind: np.ndarray, v_dep: np.ndarray) -> np.ndarray:
    v = np.empty(L.nv)
    v[ind], v[dep] = v_ind, v_dep
    return v


def _hermite_guess(motion: JointMotion, xs: np.ndarray, vs: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """Guesses at every sample: the cubic Hermite interpolant of the anchors' solutions and velocities."""
    t = motion.t
    if anchors.size == 1:
        return np.repeat(xs, t.size, axis=0)
    ta = t[anchors]
    seg = np.clip(np.searchsorted(anchors, np.arange(t.size), side="right") - 1, 0, anchors.size - 2)
    h = (ta[seg + 1] - ta[seg])[:, None]
    s = np.where(h > 0.0, (t[:, None] - ta[seg][:, None]) / np.where(h > 0.0, h, 1.0), 0.0)
    return (
        (2 * s**3 - 3 * s**2 + 1) * xs[seg]
        + (s**3 - 2 * s**2 + s) * h * vs[seg]
        + (-2 * s**3 + 3 * s**2) * xs[seg + 1]
        + (s**3 - s**2) * h * vs[seg + 1]
    )


def _polish(
    solver: _Solver, motion: JointMotion, guess: np.ndarray, max_jump: float | None = None
) -> tuple[np.ndarray, _Kinematics]:
    """Newton on all samples at once from their guesses; returns the solutions (N, nv) and the cut kinematics
    at them. Samples that do not converge within MAX_POLISH steps, or (with ``max_jump``, rad or m) that
    converged farther than that from their guess (to another assembly mode), are solved sequentially from
    their predecessor's solution."""
    L = solver.L
    N = guess.shape[0]
    X = np.empty((N, L.nv))
    S = 2 * L.K
    kin = _Kinematics(
        np.empty((N, S, 3)),
        np.empty((N, L.nc)),
        np.empty((N, L.nc, L.nv)),
        np.empty((N, 6, L.nv)),
    )

    def store(where: np.ndarray, x: np.ndarray, k: _Kinematics, ok: np.ndarray | slice) -> None:
        X[where] = x[ok]
        kin.p[where], kin.phi[where], kin.J[where], kin.Jw[where] = k.p[ok], k.phi[ok], k.J[ok], k.Jw[ok]

    done = np.zeros(N, dtype=bool)
    x = guess.copy()
    active = np.arange(N)
    prev = np.full(N, np.inf)
    for it in range(MAX_POLISH + 1):
        k = solver.evaluate(x)[2]
        res = np.max(np.abs(k.phi), axis=1)
        ok = (res <= solver.target) | ((res <= solver.loop_tol) & (res >= 0.5 * prev))
        if active.size == N and ok.all():  # the usual end: every sample converged together
            if max_jump is None or np.abs(x - guess).max() <= max_jump:
                return x, k
        store(active[ok], x, k, ok)
        done[active[ok]] = True
        keep = ~ok & (res < prev)  # diverging samples leave the batch
        if it == MAX_POLISH or not np.any(keep):
            break
        if keep.all():
            dx = solver.step(k)
        else:
            dx = solver.step(k.subset(keep))
        x, active, prev = x[keep], active[keep], res[keep]
        finite = np.all(np.isfinite(dx), axis=1)  # a singular J_dep: left to the sequential solve below
        x, active, prev = x[finite], active[finite], prev[finite]
        x[:, solver.dep] += dx[finite]
        if not active.size:
            break
    if max_jump is not None:
        done &= np.abs(X - guess).max(axis=1) <= max_jump
    for n in np.flatnonzero(~done).tolist():
        x0 = guess[n].copy() if n == 0 or not done[n - 1] else X[n - 1].copy()
        x0[solver.ind] = motion.q[n]
        xn, _ = solver.newton(x0, motion.v[n], _where(motion, n))
        store(np.array([n]), xn[None], solver.evaluate(xn[None])[2], slice(None))
        done[n] = True
    return X, kin


def _velocity_pass(
    chain: ClosedChain, q: np.ndarray, v: np.ndarray, wanted: tuple[int, ...]
) -> tuple[np.ndarray, Placements, int]:
    """One ``computeJointJacobiansTimeVariation`` per sample: dJ (N, 6, nv), the placements of the joints
    lo <= j <= max(wanted) (slot j - lo) and lo (no placement when nothing is wanted)."""
    model = chain.model
    cache = _chain_cache(chain)
    data = cache.data
    N = q.shape[0]
    dJ = np.empty((N, 6, model.nv))
    lo, hi = (min(wanted), max(wanted) + 1) if wanted else (0, 0)
    P = np.empty((N, hi - lo, _SE3_DOUBLES))
    placements = cache.placements(lo, hi)
    dJview = data.dJ
    cjj_tv = pin.computeJointJacobiansTimeVariation
    for n in range(N):
        cjj_tv(model, data, q[n], v[n])
        dJ[n] = dJview
        if wanted:
            P[n] = placements
    return dJ, P, lo


class _ChainCache:
    """Per-chain objects reused across calls: the layout and one ``pin.Data`` every pass runs into (each
    pass copies its results out before the next one runs). Not thread-safe: use a chain per thread."""

    def __init__(self, chain: ClosedChain) -> None:
        self.ref = weakref.ref(chain)
        self.layout = _layout(chain)
        self.data = chain.model.createData()
        # live views into self.data (or None: then the values are read one by one)
        self.block = _placement_block(chain.model, self.data)
        self.forces = _force_block(chain.model, self.data)
        self._blocks: dict[tuple[int, ...], _Blocks | None] = {}

    def placements(self, lo: int, hi: int) -> np.ndarray | _JointByJoint:
        """What ``out[...] = `` copies the current placements of the joints lo <= j < hi from, (hi - lo, 12)."""
        if self.block is not None:
            return self.block[lo:hi]
        data = self.data

        def row(j: int) -> np.ndarray:
            return np.concatenate([data.oMi[j].rotation.ravel(order="F"), data.oMi[j].translation])

        return _JointByJoint(row, lo, hi)

    def wrenches(self, lo: int, hi: int) -> np.ndarray | _JointByJoint:
        """The same for RNEA's joint wrenches ``data.f[j]``, (hi - lo, 6)."""
        if self.forces is not None:
            return self.forces[lo:hi]
        data = self.data
        return _JointByJoint(lambda j: data.f[j].vector, lo, hi)

    def blocks(self, dep: np.ndarray) -> _Blocks | None:
        """:func:`_dependent_blocks` of these dependent joints, computed once."""
        key = tuple(int(c) for c in dep)
        if key not in self._blocks:
            self._blocks[key] = _dependent_blocks(self.layout, dep)
        return self._blocks[key]


_CACHES: dict[int, _ChainCache] = {}


def _chain_cache(chain: ClosedChain) -> _ChainCache:
    hit = _CACHES.get(id(chain))
    if hit is None or hit.ref() is not chain:
        for key in [k for k, c in _CACHES.items() if c.ref() is None]:
            del _CACHES[key]
        hit = _CACHES[id(chain)] = _ChainCache(chain)
    return hit


def _layout_cache(chain: ClosedChain) -> _Layout:
    """The chain's layout, computed once per chain object."""
    return _chain_cache(chain).layout


def _shared_data(chain: ClosedChain) -> pin.Data:
    """The chain's reusable ``pin.Data`` (creating one costs as much as a hundred RNEA calls)."""
    return _chain_cache(chain).data
