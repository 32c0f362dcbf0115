"""The one holder of Pinocchio's data for a chain, and the Pinocchio passes of the engine.

A :class:`Workspace` owns a ``pin.Data`` (and the constraint datas), live read-only views of its
contiguous storage of placements (``data.oMi``) and RNEA joint wrenches (``data.f``), and per-chain
caches (the layout, the dependent blocks). Every pass copies its results out before the next one runs,
so no array returned by the engine is a view into ``data``. :func:`default_workspace` gives each chain
object one workspace (not thread-safe: a thread makes its own ``Workspace(chain)``).

The layout of Pinocchio's storage is not part of its API, so it is checked when a workspace is made:
addresses, strides, then the values after a pass at a non-neutral configuration; where the check fails
the values are read joint by joint.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.layout import SE3_DOUBLES, Layout, Placements, build_layout, dependent_blocks, rotations
from pus3sp.closedchain.linalg import Blocks
from pus3sp.errors import ModelError


def live_rows(views: Sequence[np.ndarray], width: int) -> np.ndarray | None:
    """A live, read-only (len(views), width) view of the memory holding ``views``, when view i starts
    ``i * width`` doubles after view 0 (Pinocchio's aligned vectors of SE3 or Force), else None."""
    start = [x.__array_interface__["data"][0] for x in views]
    if any(a != start[0] + i * width * 8 for i, a in enumerate(start)):
        return None
    rows = np.lib.stride_tricks.as_strided(views[0], shape=(len(views), width), strides=(width * 8, 8))
    rows.flags.writeable = False
    return rows


def placement_block(model: pin.Model, data: pin.Data) -> np.ndarray | None:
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
    block = live_rows(rot, SE3_DOUBLES)
    if block is None:
        return None
    pin.forwardKinematics(model, data, pin.integrate(model, pin.neutral(model), np.linspace(0.3, 0.9, model.nv)))
    for j in range(model.njoints):
        M = data.oMi[j]
        if not np.array_equal(block[j], np.concatenate([M.rotation.ravel(order="F"), M.translation])):
            return None
    return block


def force_block(model: pin.Model, data: pin.Data) -> np.ndarray | None:
    """A live (njoints, 6) view of every ``data.f[j].vector`` (RNEA's joint wrenches), checked like
    :func:`placement_block` (after an RNEA pass), else None."""
    block = live_rows([data.f[j].vector for j in range(model.njoints)], 6)
    if block is None:
        return None
    q = pin.integrate(model, pin.neutral(model), np.linspace(0.3, 0.9, model.nv))
    pin.rnea(model, data, q, np.linspace(-1.0, 1.0, model.nv), np.linspace(0.5, -0.5, model.nv))
    if not all(np.array_equal(block[j], data.f[j].vector) for j in range(model.njoints)):
        return None
    return block


class JointByJoint:
    """Stands in for a live block where Pinocchio's storage is not laid out as expected: ``out[...] = self``
    reads the rows lo <= j < hi one joint at a time (numpy converts it through ``__array__``)."""

    def __init__(self, row: Callable[[int], np.ndarray], lo: int, hi: int) -> None:
        self.row, self.joints = row, range(lo, hi)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        return np.array([self.row(j) for j in self.joints], dtype=dtype).reshape(len(self.joints), -1)


class Workspace:
    """The one holder of Pinocchio's data for a chain: a ``pin.Data`` every pass runs into (each pass copies
    its results out before the next one runs), the constraint datas, live views of its storage, and the
    chain's layout and dependent blocks. Not thread-safe: one workspace per thread.

    Attributes:
        layout: the chain's :class:`~pus3sp.closedchain.layout.Layout`.
        data: the ``pin.Data``.
        block, forces: live read-only views of ``data.oMi`` (njoints, 12) and ``data.f`` (njoints, 6), or
            None where Pinocchio's storage is not laid out as expected (the values are then read one by one).
        stamp: counts the passes run into ``data`` by the single-state API
            (:class:`~pus3sp.closedchain.one_state.ChainState` remembers its stamp).
    """

    def __init__(self, chain: ClosedChain) -> None:
        self.ref = weakref.ref(chain)
        self.layout = build_layout(chain)
        self.data = chain.model.createData()
        # live views into self.data (or None: then the values are read one by one)
        self.block = placement_block(chain.model, self.data)
        self.forces = force_block(chain.model, self.data)
        self._blocks: dict[tuple[int, ...], Blocks | None] = {}
        self._cdatas: list[pin.RigidConstraintData] | None = None
        self.stamp = 0

    @classmethod
    def for_chain(cls, chain: ClosedChain) -> Workspace:
        """A new workspace of its own for ``chain``."""
        return cls(chain)

    @classmethod
    def default(cls, chain: ClosedChain) -> Workspace:
        """The chain's default workspace (:func:`default_workspace`)."""
        return default_workspace(chain)

    @property
    def chain(self) -> ClosedChain:
        chain = self.ref()
        if chain is None:
            raise ModelError("the workspace's chain no longer exists")
        return chain

    @property
    def cdatas(self) -> list[pin.RigidConstraintData]:
        """The constraint datas of the chain's ``RigidConstraintModel``s (for Pinocchio's constraint
        algorithms), made on first use."""
        if self._cdatas is None:
            self._cdatas = self.chain.create_constraint_datas()
        return self._cdatas

    def placements(self, lo: int, hi: int) -> np.ndarray | JointByJoint:
        """What ``out[...] = `` copies the current placements of the joints lo <= j < hi from, (hi - lo, 12)."""
        if self.block is not None:
            return self.block[lo:hi]
        data = self.data

        def row(j: int) -> np.ndarray:
            return np.concatenate([data.oMi[j].rotation.ravel(order="F"), data.oMi[j].translation])

        return JointByJoint(row, lo, hi)

    def wrenches(self, lo: int, hi: int) -> np.ndarray | JointByJoint:
        """The same for RNEA's joint wrenches ``data.f[j]``, (hi - lo, 6)."""
        if self.forces is not None:
            return self.forces[lo:hi]
        data = self.data
        return JointByJoint(lambda j: data.f[j].vector, lo, hi)

    def blocks(self, dep: np.ndarray) -> Blocks | None:
        """:func:`dependent_blocks` of these dependent joints, computed once."""
        key = tuple(int(c) for c in dep)
        if key not in self._blocks:
            self._blocks[key] = dependent_blocks(self.layout, dep)
        return self._blocks[key]


_CACHES: dict[int, Workspace] = {}


def default_workspace(chain: ClosedChain) -> Workspace:
    """The workspace every engine function uses for ``chain`` unless given one: one per chain object, made on
    first use (a ``pin.Data`` costs as much as a hundred RNEA calls to create)."""
    hit = _CACHES.get(id(chain))
    if hit is None or hit.ref() is not chain:
        for key in [k for k, c in _CACHES.items() if c.ref() is None]:
            del _CACHES[key]
        hit = _CACHES[id(chain)] = Workspace(chain)
    return hit


def forget_default_workspace(chain: ClosedChain) -> None:
    """Drop the chain's default workspace (the next user makes a new one, e.g. after its views were altered)."""
    _CACHES.pop(id(chain), None)


def chain_layout(chain: ClosedChain) -> Layout:
    """The chain's layout, computed once per chain object."""
    return default_workspace(chain).layout


def position_pass(
    chain: ClosedChain,
    L: Layout,
    q: np.ndarray,
    *,
    read: tuple[int, int] | None = None,
    ws: Workspace | None = None,
) -> tuple[np.ndarray, Placements]:
    """One ``computeJointJacobians`` per configuration q (M, nq): the joint Jacobians (M, 6, nv) ({world}
    frame, [linear; angular] at the world origin: ``data.J``) and the placements (M, hi - lo, 12) of the
    joints lo <= j < hi, ``(lo, hi) = read`` (default ``L.read``, the joints carrying cut sides)."""
    cache = default_workspace(chain) if ws is None else ws
    model, data = chain.model, cache.data
    lo, hi = L.read if read is None else read
    M = q.shape[0]
    Jw = np.empty((M, 6, L.nv))
    P = np.empty((M, hi - lo, SE3_DOUBLES))
    placements = cache.placements(lo, hi)
    Jview = data.J
    cjj = pin.computeJointJacobians
    for n in range(M):
        cjj(model, data, q[n])
        Jw[n] = Jview
        P[n] = placements
    return Jw, P


def velocity_pass(
    chain: ClosedChain, q: np.ndarray, v: np.ndarray, wanted: tuple[int, ...], *, ws: Workspace | None = None
) -> tuple[np.ndarray, Placements, int]:
    """One ``computeJointJacobiansTimeVariation`` per sample: dJ (N, 6, nv), the placements of the joints
    lo <= j <= max(wanted) (slot j - lo) and lo (no placement when nothing is wanted)."""
    model = chain.model
    cache = default_workspace(chain) if ws is None else ws
    data = cache.data
    N = q.shape[0]
    dJ = np.empty((N, 6, model.nv))
    lo, hi = (min(wanted), max(wanted) + 1) if wanted else (0, 0)
    P = np.empty((N, hi - lo, SE3_DOUBLES))
    placements = cache.placements(lo, hi)
    dJview = data.dJ
    cjj_tv = pin.computeJointJacobiansTimeVariation
    for n in range(N):
        cjj_tv(model, data, q[n], v[n])
        dJ[n] = dJview
        if wanted:
            P[n] = placements
    return dJ, P, lo


def rnea_pass(
    chain: ClosedChain,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    wrench_joints: tuple[int, ...] = (),
    *,
    fext: Sequence[pin.StdVec_Force] | None = None,
    ws: Workspace | None = None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """One ``rnea`` per sample (N,): tau (N, nv) and the joint wrenches ``data.f`` (N, hi - lo, 6) of the joints
    lo <= j < hi spanning ``wrench_joints`` (slot j - lo; none when no joint is wanted), and lo. ``fext``:
    per sample, the external forces on every joint (Pinocchio's joint-local frames), or None."""
    model = chain.model
    cache = default_workspace(chain) if ws is None else ws
    data = cache.data
    N = q.shape[0]
    tau = np.empty((N, model.nv))
    lo, hi = (min(wrench_joints), max(wrench_joints) + 1) if wrench_joints else (0, 0)
    F = np.empty((N, hi - lo, 6))
    wrenches = cache.wrenches(lo, hi)
    rnea = pin.rnea
    for n in range(N):
        if fext is None:
            tau[n] = rnea(model, data, q[n], v[n], a[n])
        else:
            tau[n] = rnea(model, data, q[n], v[n], a[n], fext[n])
        if wrench_joints:
            F[n] = wrenches
    return tau, F, lo


def placement_pass(
    chain: ClosedChain, q: np.ndarray, joints: Sequence[int], *, ws: Workspace | None = None
) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """One ``forwardKinematics`` per configuration q (N, nq): joint id -> world placement (rotations
    (N, 3, 3), origins (N, 3) [m]) of each of ``joints``."""
    cache = default_workspace(chain) if ws is None else ws
    model, data = chain.model, cache.data
    wanted = tuple(dict.fromkeys(int(j) for j in joints))
    if not wanted:
        return {}
    lo, hi = min(wanted), max(wanted) + 1
    N = q.shape[0]
    P = np.empty((N, hi - lo, SE3_DOUBLES))
    placements = cache.placements(lo, hi)
    fk = pin.forwardKinematics
    for n in range(N):
        fk(model, data, q[n])
        P[n] = placements
    return {j: (rotations(P[:, j - lo]), P[:, j - lo, 9:]) for j in wanted}
