"""Closed-chain inverse dynamics along a trajectory: actuator forces, cut wrenches, joint wrenches, singularities.

For every sample of a :class:`~pus3sp.closedchain.trajectory.ChainStates`, one RNEA pass gives the
generalized forces the tree needs, ``tau_tree = RNEA(q, v, a)``, and the force balance of the closed
chain reads (all generalized forces in v's space)::

    S_U^T u + J^T lambda = b,    b = tau_tree - tau_known

with u the generalized forces of the *unknown* joints U (the actuators by default) [N or N m, along
the joint axis, on the child], lambda the cut wrenches (see :mod:`pus3sp.closedchain.trajectory`).
Splitting the rows into U and the passive joints P gives ``J_P^T lambda = b_P`` (the passive joints
carry no generalized force) and ``u = b_U - J_U^T lambda``. J_P (nc x n_P) is solved for all samples
at once through its column-scaled pseudo-inverse:

* J_P square and regular: lambda and u are unique;
* J_P tall (a redundant closure, e.g. a planar loop cut by a spherical joint): lambda is the
  minimum-norm solution; the components of lambda in the null space of J_P^T are *not determined*
  by any motion (they are NaN, and named), while u is unique as long as J_U^T vanishes on that null
  space (it does for a structural redundancy; a u that is not unique is NaN too);
* ``cond``: the 1-norm condition number of the column-scaled J_P (its pseudo-inverse for a tall
  one): it is invariant to the units of the passive joints and grows without bound at a parallel
  singularity (J_P loses rank: the actuators cannot balance some load).

Samples with ``cond > tol.band_cond`` are solved again by a rank-revealing SVD; samples with
``cond > tol.singular_cond`` are singular: ``removable`` when b lies in the range of the singular
system (the value given is the continuous limit, from the time derivatives of the system, see
:func:`pus3sp.closedchain.singular.removable_limit`), ``parallel`` when it does not (no finite force
exists: NaN), ``indeterminate`` when the system stays singular around the sample. A rank loss
between two samples (a sign change of det(J_P,k^T J_P,k+1), columns scaled) is located in time by
bisection on the motion's law and classified the same way; the contiguous samples with
``cond > tol.band_cond`` around a parallel instant are flagged ``parallel`` (their forces are large
and very sensitive).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.dynamics import solve_rank_revealing
from pus3sp.closedchain.model import ClosedChain
from pus3sp.closedchain.singular import (
    NO_FORCE_KINDS,
    ChainSingularity,
    SingularKind,
    band_mask,
    dedupe_singularities,
    derivative_stencil,
    inconsistency,
    refine_roots,
    removable_limit,
)
from pus3sp.closedchain.trajectory import (
    ChainStates,
    JointMotion,
    _chain_cache,
    _complement,
    _independent_indices,
    _layout_cache,
    _near,
    _permuted,
    _Pseudo,
    _pseudo,
    _reordered,
    _skew,
    _Solver,
    _time_order,
    _to_q,
    complete_states,
)
from pus3sp.errors import InputError, ModelError, SingularityError
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances

KnownForces = Callable[[ChainStates], np.ndarray]
_Start = tuple[np.ndarray, np.ndarray, np.ndarray]  # states x, v (M, nv) at times (M,) to continue from


@dataclass(frozen=True)
class ForceSystems:
    """The force balance of every sample, and what the joint wrenches need.

    Attributes:
        states: the states it was built from.
        unknown: v indices of the unknown joints U, (na,); passive: the others, (n_P,).
        tau_tree: RNEA(q, v, a), (N, nv); b: tau_tree - tau_known, (N, nv).
        wrench_base: joint id -> the wrench (N, 6) the joint transmits from its parent to its subtree
            without the cut wrenches (``data.f`` of RNEA: joint-local frame, [force; moment about the
            joint origin]).
        wrench_cut: joint id -> C (N, 6, nc): the wrench of the cut wrenches lambda on the joint's
            subtree, in the same frame, is C lambda (the joint then transmits base - C lambda).
    """

    states: ChainStates
    unknown: np.ndarray
    passive: np.ndarray
    tau_tree: np.ndarray
    b: np.ndarray
    wrench_base: dict[int, np.ndarray] = field(default_factory=dict)
    wrench_cut: dict[int, np.ndarray] = field(default_factory=dict)

    @property
    def n_unknowns(self) -> int:
        return int(self.unknown.size + self.states.J.shape[1])

    def A(self, n: int | np.ndarray | slice = slice(None)) -> np.ndarray:
        """[S_U^T J^T] of the samples n: (nv, na + nc) for one sample, (M, nv, na + nc) for several."""
        J = self.states.J[n]
        nv = J.shape[-1]
        S = np.zeros((nv, self.unknown.size))
        S[self.unknown, np.arange(self.unknown.size)] = 1.0
        if J.ndim == 2:
            return np.hstack([S, J.T])
        return np.concatenate([np.broadcast_to(S, (J.shape[0], *S.shape)), np.swapaxes(J, 1, 2)], axis=2)

    def passive_jacobian(self) -> np.ndarray:
        """J_P (N, nc, n_P)."""
        return self.states.J[:, :, self.passive]


def force_systems(
    states: ChainStates,
    unknown: np.ndarray,
    *,
    tau_known: np.ndarray | None = None,
    wrench_joints: Sequence[int] = (),
) -> ForceSystems:
    """One RNEA pass per sample and the force balance (see the module docstring).

    Args:
        states: consistent states (:func:`~pus3sp.closedchain.trajectory.complete_states`); for the
            joint wrenches they must carry the placements of ``wrench_joints``.
        unknown: v indices of the joints whose generalized force is unknown, (na,).
        tau_known: known generalized forces (springs, ...), (N, nv).
        wrench_joints: joint ids whose transmitted wrench is wanted.
    """
    chain = states.chain
    model = chain.model
    N = len(states)
    unknown = np.asarray(unknown, dtype=int)
    passive = _complement(model.nv, unknown)
    wrench_joints = tuple(int(j) for j in wrench_joints)
    cache = _chain_cache(chain)
    data = cache.data
    tau = np.empty((N, model.nv))
    lo, hi = (min(wrench_joints), max(wrench_joints) + 1) if wrench_joints else (0, 0)
    F = np.empty((N, hi - lo, 6))
    wrenches = cache.wrenches(lo, hi)
    rnea = pin.rnea
    q, v, a = states.q, states.v, states.a
    for n in range(N):
        tau[n] = rnea(model, data, q[n], v[n], a[n])
        if wrench_joints:
            F[n] = wrenches
    b = tau if tau_known is None else tau - np.asarray(tau_known, dtype=float).reshape(N, model.nv)
    base = {j: F[:, j - lo] for j in wrench_joints}
    cut = {j: _cut_force_map(states, j) for j in wrench_joints}
    return ForceSystems(states, unknown, passive, tau, b, base, cut)


def _cut_force_map(states: ChainStates, joint: int) -> np.ndarray:
    """C (N, 6, nc): the wrench of the cut wrenches on the subtree of ``joint``, in its local frame, is C lambda.

    Link1's body of loop k receives +lambda_k at its cut point, link2's body -lambda_k.
    """
    chain = states.chain
    L = _layout_cache(chain)
    if joint not in states.placements:
        raise ModelError(
            f"the states carry no placement of joint {chain.model.names[joint]!r}: pass it to complete_states"
        )
    R, o = states.placements[joint]
    Rt = np.swapaxes(R, 1, 2)
    N = len(states)
    C = np.zeros((N, 6, L.nc))
    col = int(chain.model.idx_vs[joint])
    p = states.cut_points.reshape(N, 2 * L.K, 3)
    for k in range(L.K):
        rows = L.lin_rows[k]
        for side, sign in ((2 * k, 1.0), (2 * k + 1, -1.0)):
            if L.side_mask[side, col] == 0.0:
                continue
            C[:, :3, rows] += sign * Rt
            C[:, 3:, rows] += sign * Rt @ _skew(p[:, side] - o)
            if L.six[k]:
                ang = L.ang_rows[list(L.ang_loops).index(k)]
                C[:, 3:, ang] += sign * Rt
    return C


@dataclass(frozen=True)
class ChainForces:
    """Inverse dynamics of a closed chain along a trajectory (see the module docstring).

    Attributes:
        states: the consistent states (q, v, a, closure residuals).
        unknown: names of the joints whose generalized force was solved for (the actuators).
        u: their generalized forces, (N, na) [N or N m, along the joint axis, acting on the child];
            NaN where no finite force exists or it is not determined.
        lam: the cut wrenches, (N, nc): the force [N] (and for a weld the moment [N m] about the cut
            point) that link2's body exerts on link1's body, in {world} axes; NaN where not
            determined (see ``determined``) or where no finite force exists.
        tau_tree: RNEA(q, v, a), (N, nv).
        joint_wrench: joint name -> (N, 6) the wrench the joint transmits from its parent body onto
            its child subtree, in the joint's frame: [force [N]; moment [N m] about the joint
            origin]; the joint's own generalized force is its projection on the joint axis.
        rank: numerical rank of [S_U^T J^T] per sample (its regular rank is ``regular_rank``).
        regular_rank: the rank at a regular sample (na + n_P when J_P has full column rank).
        cond: (N,) the conditioning of the force problem (module docstring).
        dynamics_residual: (N,) max |S_U^T u + J^T lambda - b| [N or N m] (inf where no force).
        determined: (N, na + nc) True where a component of (u, lambda) is determined by the motion.
        singular: (N,) the :class:`SingularKind` value of each sample ('' regular).
        singularities: the singular instants, located and classified, sorted.
        undetermined: names ``"<loop>.<component>"`` of the cut-wrench components no sample
            determines (a redundant closure), e.g. ``"C.fy"``.
    """

    states: ChainStates
    unknown: tuple[str, ...]
    u: np.ndarray
    lam: np.ndarray
    tau_tree: np.ndarray
    joint_wrench: dict[str, np.ndarray]
    rank: np.ndarray
    regular_rank: int
    cond: np.ndarray
    dynamics_residual: np.ndarray
    determined: np.ndarray
    singular: np.ndarray
    singularities: tuple[ChainSingularity, ...]
    undetermined: tuple[str, ...]

    @property
    def t(self) -> np.ndarray:
        return self.states.t

    def __len__(self) -> int:
        return len(self.states)

    def loop_wrench(self, loop: str, on: str = "link2") -> np.ndarray:
        """The wrench of one loop's cut, (N, 3) (spherical) or (N, 6) (weld: force then moment), in {world}
        axes, acting ``on`` "link2" (from link1) or "link1" (from link2)."""
        chain = self.states.chain
        names = [lj.name for lj in chain.loops]
        if loop not in names:
            raise ModelError(f"no loop named {loop!r}; loops are {names}")
        if on not in ("link1", "link2"):
            raise InputError(f"on={on!r}: expected 'link1' or 'link2'")
        L = _layout_cache(chain)
        k = names.index(loop)
        rows = list(L.lin_rows[k])
        if L.six[k]:
            rows += list(L.ang_rows[list(L.ang_loops).index(k)])
        w = self.lam[:, rows]
        return w if on == "link1" else -w

    def is_valid(self, tol: Tolerances = DEFAULT_TOLERANCES) -> bool:
        """True when every sample without an actuator force is flagged with a kind that says why, every
        actuator force given is finite, every residual of a sample with forces is within tolerance
        (dynamics: ``tol.force`` relative to its largest force, at least 1; closure: ``tol.loop``)."""
        has = np.all(np.isfinite(self.u), axis=1)
        if np.any(~has & ~np.isin(self.singular, [k.value for k in NO_FORCE_KINDS])):
            return False
        x = np.concatenate([self.u, np.where(self.determined[:, self.u.shape[1] :], self.lam, 0.0)], axis=1)[has]
        if not np.all(np.isfinite(x)):
            return False
        scale = np.maximum(1.0, np.max(np.abs(x), axis=1)) if x.size else np.ones(0)
        return bool(
            np.all(self.dynamics_residual[has] <= tol.force * scale)
            and np.all(self.states.closure_residual[has] <= tol.loop)
        )


def _component_names(chain: ClosedChain) -> list[str]:
    L = _layout_cache(chain)
    names = [""] * L.nc
    for k, lj in enumerate(chain.loops):
        for i, c in enumerate("xyz"):
            names[L.lin_rows[k][i]] = f"{lj.name}.f{c}"
        if L.six[k]:
            for i, c in enumerate("xyz"):
                names[L.ang_rows[list(L.ang_loops).index(k)][i]] = f"{lj.name}.m{c}"
    return names


class _Problem:
    """Everything needed to build the force systems of the motion at any time (for limits and bisection)."""

    def __init__(
        self,
        chain: ClosedChain,
        motion: JointMotion | None,
        unknown: np.ndarray,
        tau_known: KnownForces | None,
        tol: Tolerances,
    ) -> None:
        self.chain, self.motion, self.unknown, self.tau_known, self.tol = chain, motion, unknown, tau_known, tol
        self._solver: _Solver | None = None
        self._passive = np.zeros(0, dtype=int)

    def systems(self, states: ChainStates, wrench_joints: Sequence[int] = ()) -> ForceSystems:
        tk = None if self.tau_known is None else self.tau_known(states)
        return force_systems(states, self.unknown, tau_known=tk, wrench_joints=wrench_joints)

    def _position_solver(self) -> _Solver:
        assert self.motion is not None
        if self._solver is None:
            L = _layout_cache(self.chain)
            self._solver = _Solver(self.chain, L, _independent_indices(self.chain, self.motion.joints), self.tol)
            self._passive = _complement(L.nv, self.unknown)
        return self._solver

    def passive_dets_at(self, t: np.ndarray, start: _Start, refs: np.ndarray) -> np.ndarray:
        """det(ref_i^T J_P(t_i)) with J_P column-scaled, the closure at each time t (M,) continued from the
        state ``start`` (x, v (M, nv) at times (M,)) of the same assembly mode: position-level evaluations
        only, all together (for locating rank losses)."""
        assert self.motion is not None
        kin = _near(self._position_solver(), self.motion, np.asarray(t, dtype=float), *start)[1]
        JP = kin.J[:, :, self._passive]
        B = JP / np.linalg.norm(JP, axis=1)[:, None, :]
        return np.linalg.det(np.einsum("mki,mkj->mij", refs, B))

    def configurations_near(self, t: np.ndarray, start: _Start) -> np.ndarray:
        """Configurations (M, nq) at the times t (M,), continued from ``start`` as in :meth:`passive_dets_at`."""
        assert self.motion is not None
        solver = self._position_solver()
        return _to_q(solver.L, _near(solver, self.motion, np.asarray(t, dtype=float), *start)[0])

    def at(self, t: np.ndarray, q_guess: np.ndarray) -> ForceSystems:
        """The force systems at times t (M,), each state solved from its guess (q_guess (M, nq), or (nq,) for
        all)."""
        if self.motion is None or self.motion.law is None:
            raise SingularityError("the motion has no law: it cannot be evaluated between samples")
        motion = self.motion.at(np.asarray(t, dtype=float))
        guess = np.broadcast_to(np.asarray(q_guess, dtype=float), (len(motion), self.chain.model.nq))
        states = complete_states(self.chain, motion, q_guess=guess, tol=self.tol)
        return self.systems(states)


def _solve(systems: ForceSystems, tol: Tolerances) -> tuple[np.ndarray, np.ndarray, _Pseudo | None, np.ndarray, int]:
    """x = (u, lambda) (N, na + nc), cond (N,), the pseudo-inverse of J_P (None on the general path), the
    determined mask (N, na + nc) and the regular rank of the systems."""
    states = systems.states
    J = states.J
    N, nc, nv = J.shape
    U, P = systems.unknown, systems.passive
    na = U.size
    b = systems.b
    JP = J[:, :, P]
    determined = np.ones((N, na + nc), dtype=bool)
    if _through_passive(JP):
        dep = _complement(nv, _independent_indices(states.chain, states.independent))
        pp = states._dep_pinv if states._dep_pinv is not None and np.array_equal(dep, P) else _pseudo(JP)
        lam = pp.solve_transposed(b[:, P])
        u = b[:, U] - np.einsum("nki,nk->ni", J[:, :, U], lam)
        x = np.concatenate([u, lam], axis=1)
        cond = pp.cond
        if nc > P.size:  # redundant closure: what J_P^T does not see is not determined
            determined[:, na:] = pp.null_projector_diagonal(JP) <= tol.consistency
            Bs = JP / pp.norms[:, None, :]
            JU = J[:, :, U]
            leak = JU - Bs @ (pp.pinv @ JU)
            scale = np.maximum(np.linalg.norm(JU, axis=1), np.finfo(float).tiny)
            determined[:, :na] = np.linalg.norm(leak, axis=1) <= tol.consistency * scale
        redo = np.flatnonzero(~(cond <= tol.band_cond))
        r0 = na + P.size
    else:  # the general path: a rank-revealing solve of every sample
        pp = None
        redo = np.arange(N)
        x = np.empty((N, na + nc))
        cond = np.empty(N)
        r0 = 0
    if redo.size:
        A = systems.A(redo)
        xr, s, rank = solve_rank_revealing(A, b[redo], tol.rcond)
        x[redo] = xr
        if pp is None:
            r0 = int(np.max(rank))
            cond[:] = s[:, 0] / np.where(s[:, r0 - 1] > 0.0, s[:, r0 - 1], np.finfo(float).tiny)
        if pp is not None:  # the condition number again, from an SVD (the normal equations lose it here)
            Bs = JP[redo] / pp.norms[redo][:, None, :]
            Us, ss, Vts = np.linalg.svd(Bs, full_matrices=False)
            with np.errstate(divide="ignore", invalid="ignore"):
                pinv = np.einsum("nji,nj,nkj->nik", Vts, 1.0 / ss, Us)
                c = np.max(np.sum(np.abs(Bs), axis=1), axis=1) * np.max(np.sum(np.abs(pinv), axis=1), axis=1)
            cond[redo] = np.where(np.isfinite(c) & (ss[:, -1] > 0.0), c, np.inf)
        # what is determined, from the null space the SVD reveals (the pseudo-inverse is inaccurate here)
        Vt = np.linalg.svd(A)[2]
        for i, n in enumerate(redo):
            null = Vt[i, min(int(rank[i]), r0) :]
            determined[n] = np.linalg.norm(null, axis=0) <= tol.consistency
    return x, cond, pp, determined, r0


def _conditioning(systems: ForceSystems, tol: Tolerances) -> np.ndarray:
    """The ``cond`` of :func:`_solve` (N,), without solving (the SVD refinement near singular samples only
    sharpens values far above any threshold it is compared with)."""
    JP = systems.passive_jacobian()
    return _pseudo(JP).cond if _through_passive(JP) else _solve(systems, tol)[1]


def _through_passive(JP: np.ndarray) -> bool:
    """Whether the force problem is solved through the pseudo-inverse of J_P (N, nc, n_P): at least as many
    loop rows as passive joints, and no passive joint outside every loop."""
    return bool(JP.shape[1] >= JP.shape[2] and JP.shape[2] and np.all(np.linalg.norm(JP[0], axis=0) > 0.0))


def _taylor_guesses(states: ChainStates, n: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Configurations (M, nq) near the samples n (M,) at the times t (M,): their second-order Taylor
    expansion in the joint coordinates (a guess for the state completion there)."""
    h = (t - states.t[n])[:, None]
    return _to_q(_layout_cache(states.chain), states.x[n] + h * states.v[n] + 0.5 * h * h * states.a[n])


def solve_systems(systems: ForceSystems, tol: Tolerances = DEFAULT_TOLERANCES) -> np.ndarray:
    """x = (u, lambda) (N, na + nc) of every sample: the batched solve through J_P, samples with
    cond > ``tol.band_cond`` by a rank-revealing SVD (minimum norm where the system is rank-deficient).
    No classification (see :func:`trajectory_inverse_dynamics`)."""
    return _solve(systems, tol)[0]


def trajectory_inverse_dynamics(
    chain: ClosedChain,
    motion: JointMotion | ChainStates,
    *,
    unknown: Sequence[str] | None = None,
    tau_known: KnownForces | None = None,
    wrench_joints: Sequence[str] | str = "all",
    q0: np.ndarray | None = None,
    tol: Tolerances = DEFAULT_TOLERANCES,
) -> ChainForces:
    """Inverse dynamics of a closed chain along a motion of its independent joints.

    Args:
        chain: the closed chain (:func:`~pus3sp.closedchain.model.load_closed_chain`).
        motion: the independent joints' motion (its states are completed first, see
            :func:`~pus3sp.closedchain.trajectory.complete_states`), or states already completed
            (they must carry the placements of the wrench joints).
        unknown: the joints whose generalized force is solved for; default the actuated joints.
        tau_known: known generalized forces as a function of the states, ``f(states) -> (N, nv)``
            (e.g. springs); it is also evaluated between samples.
        wrench_joints: tree joints whose transmitted wrench is wanted: ``"all"`` (default; for states
            given, all those whose placements they carry), or names.
        q0: configuration to start the state completion from (see ``complete_states``).
        tol: the thresholds.

    Raises:
        ModelError: an unknown or wrench joint is not in the model, or there is no actuator.
        ClosureError: the states cannot be completed (see ``complete_states``).
        SingularityError: a sample lies exactly on a removable singularity but the motion has no law.
    """
    if (ordering := _time_order(motion.t)) is not None:  # singular instants are located in time order
        order, back = ordering
        if isinstance(motion, ChainStates):
            given = motion.motion
            in_order: JointMotion | ChainStates = _permuted(
                motion, order, None if given is None else _reordered(given, order)
            )
        else:
            given, in_order = motion, _reordered(motion, order)
        forces = trajectory_inverse_dynamics(
            chain, in_order, unknown=unknown, tau_known=tau_known, wrench_joints=wrench_joints, q0=q0, tol=tol
        )
        return _permuted_forces(forces, back, given)
    model = chain.model
    names = list(chain.actuated) if unknown is None else list(unknown)
    if not names:
        raise ModelError("the URDF declares no <transmission>: name the joints whose forces are unknown")
    U = _independent_indices(chain, names, "unknown")
    if wrench_joints == "all":
        wj = tuple(range(1, model.njoints))
        if isinstance(motion, ChainStates):  # the joints whose placements the states carry
            wj = tuple(j for j in wj if j in motion.placements)
    else:
        wj = tuple(chain.joint_id(n) if model.existJointName(n) else _missing(chain, n) for n in wrench_joints)
    if isinstance(motion, ChainStates):
        states, law_motion = motion, motion.motion
    else:
        states = complete_states(chain, motion, q0=q0, placements=wj, tol=tol)
        law_motion = motion
    problem = _Problem(chain, law_motion, U, tau_known, tol)
    systems = problem.systems(states, wj)
    x, cond, pp, determined, r0 = _solve(systems, tol)
    N = len(states)
    na = U.size
    rank = np.full(N, r0, dtype=int)
    singular, found = _classify(problem, systems, x, cond, pp, r0, rank, determined)
    x = np.where(determined, x, np.nan)
    xf = np.where(np.isfinite(x), x, 0.0)
    Ax = np.einsum("nki,nk->ni", states.J, xf[:, na:])  # S_U^T u + J^T lambda, without forming the matrix
    Ax[:, U] += xf[:, :na]
    resid = np.max(np.abs(Ax - systems.b), axis=1)
    resid[~np.all(np.isfinite(x[:, :na]), axis=1)] = np.inf
    lam = x[:, na:]
    lam_for_wrench = np.where(np.isfinite(lam), lam, 0.0)
    joint_wrench = {}
    for j in wj:
        w = systems.wrench_base[j] - np.einsum("nij,nj->ni", systems.wrench_cut[j], lam_for_wrench)
        w[~np.all(np.isfinite(x), axis=1)] = np.nan
        joint_wrench[str(model.names[j])] = w
    comp = _component_names(chain)
    regular = singular == ""
    undetermined = tuple(c for i, c in enumerate(comp) if regular.any() and not np.any(determined[regular, na + i]))
    return ChainForces(
        states=states,
        unknown=tuple(names),
        u=x[:, :na],
        lam=lam,
        tau_tree=systems.tau_tree,
        joint_wrench=joint_wrench,
        rank=rank,
        regular_rank=r0,
        cond=cond,
        dynamics_residual=resid,
        determined=determined,
        singular=singular.astype(str),
        singularities=tuple(found),
        undetermined=undetermined,
    )


def _permuted_forces(forces: ChainForces, idx: np.ndarray, motion: JointMotion | None) -> ChainForces:
    """The samples idx of the forces (the instants unchanged), carrying ``motion``."""
    return replace(
        forces,
        states=_permuted(forces.states, idx, motion),
        u=forces.u[idx],
        lam=forces.lam[idx],
        tau_tree=forces.tau_tree[idx],
        joint_wrench={k: w[idx] for k, w in forces.joint_wrench.items()},
        rank=forces.rank[idx],
        cond=forces.cond[idx],
        dynamics_residual=forces.dynamics_residual[idx],
        determined=forces.determined[idx],
        singular=forces.singular[idx],
    )


def _missing(chain: ClosedChain, name: str) -> int:
    raise ModelError(f"no joint named {name!r}; joints are {[str(n) for n in chain.model.names[1:]]}")


def _scaled_passive(systems: ForceSystems, pp: _Pseudo | None) -> np.ndarray:
    JP = systems.passive_jacobian()
    norms = np.linalg.norm(JP, axis=1) if pp is None else pp.norms
    return JP / np.where(norms > 0.0, norms, 1.0)[:, None, :]


def _classify(
    problem: _Problem,
    systems: ForceSystems,
    x: np.ndarray,
    cond: np.ndarray,
    pp: _Pseudo | None,
    r0: int,
    rank: np.ndarray,
    determined: np.ndarray,
) -> tuple[np.ndarray, list[ChainSingularity]]:
    """Classify the singular samples and locate the rank losses between samples (module docstring); x, rank
    and determined are updated in place. Returns the per-sample kinds and the instants."""
    tol = problem.tol
    states = systems.states
    t = states.t
    N = t.size
    motion = problem.motion
    has_law = motion is not None and motion.law is not None
    singular = np.full(N, "", dtype=object)
    found: list[ChainSingularity] = []
    kinds: dict[int, tuple[SingularKind, float]] = {}
    for n in np.flatnonzero(~(cond <= tol.singular_cond)).tolist():
        A0, b0 = systems.A(n), systems.b[n]
        s = np.linalg.svd(A0, compute_uv=False)
        rank[n] = int(np.sum(s > tol.rcond * s[0]))
        incons = inconsistency(A0, b0, tol.rcond, max_rank=r0 - 1)
        kinds[n] = (SingularKind.REMOVABLE if incons < tol.consistency else SingularKind.PARALLEL, incons)
    removable = [n for n, (kind, _) in kinds.items() if kind is SingularKind.REMOVABLE]
    if removable and not has_law:
        n = removable[0]
        raise SingularityError(
            f"sample {n} (t = {float(t[n])!r} s) is singular (cond = {cond[n]:.3e}) but its force is "
            "finite: give the motion a law to take the continuous limit"
        )
    if removable:  # every removable sample's finite-difference stencil, evaluated together
        assert motion is not None
        stencils = []
        for n in removable:
            times, weights = derivative_stencil(float(t[n]), motion.t_span, tol.fd_step_s)
            use = weights != 0.0
            stencils.append((times[use], weights[use]))
        all_t = np.concatenate([st[0] for st in stencils])
        at_sample = np.concatenate([np.full(st[0].size, n) for n, st in zip(removable, stencils)])
        around = problem.at(all_t, _taylor_guesses(states, at_sample, all_t))
        around_cond = _conditioning(around, tol)
        A_all, b_all = around.A(), around.b
        start = 0
        for n, (times, weights) in zip(removable, stencils):
            rows = slice(start, start + times.size)
            start += times.size
            limit = None
            if not np.all(around_cond[rows] > tol.singular_cond):
                dA = np.einsum("k,kij->ij", weights, A_all[rows])
                db = np.einsum("k,ki->i", weights, b_all[rows])
                try:
                    limit = removable_limit(systems.A(n), systems.b[n], dA, db, tol.rcond, max_rank=r0 - 1)
                except np.linalg.LinAlgError:
                    limit = None
            if limit is None:
                kinds[n] = (SingularKind.INDETERMINATE, kinds[n][1])
            else:
                x[n] = limit
    for n, (kind, incons) in kinds.items():
        if kind is not SingularKind.INDETERMINATE:
            found.append(ChainSingularity(float(t[n]), kind, incons))
        singular[n] = kind.value
        if kind is not SingularKind.REMOVABLE:
            x[n] = np.nan
    regular = np.flatnonzero(singular == "")
    for n in np.flatnonzero(singular != "").tolist():  # which components a redundancy leaves open is structural:
        if regular.size:  # take it from the nearest regular sample
            determined[n] = determined[regular[np.argmin(np.abs(regular - n))]]
    found += _indeterminate_runs(t, singular)
    found += _sign_changes(problem, systems, pp, singular, has_law)
    found = dedupe_singularities(found, t)
    out = []
    for s_ in found:
        band = None
        if s_.kind in (SingularKind.PARALLEL, SingularKind.UNRESOLVED):
            mask = band_mask(t, cond, s_.t_s, tol.band_cond)
            singular[mask & (singular == "")] = s_.kind.value
            if mask.any():
                idx = np.flatnonzero(mask)
                band = (float(t[idx[0]]), float(t[idx[-1]]))
        elif s_.kind is SingularKind.INDETERMINATE:
            band = s_.band_s
        out.append(ChainSingularity(s_.t_s, s_.kind, s_.inconsistency, band))
    return singular, out


def _indeterminate_runs(t: np.ndarray, singular: np.ndarray) -> list[ChainSingularity]:
    flagged = singular == SingularKind.INDETERMINATE.value
    out = []
    for k in np.flatnonzero(flagged):
        if k == 0 or not flagged[k - 1]:
            end = k
            while end + 1 < t.size and flagged[end + 1]:
                end += 1
            out.append(
                ChainSingularity(float(t[k]), SingularKind.INDETERMINATE, float("nan"), (float(t[k]), float(t[end])))
            )
    return out


def _first_trial(t: np.ndarray, B: np.ndarray, k: int) -> float | None:
    """A first estimate of the zero of det(B_k^T B(t)) between samples k and k + 1: the cubic through its
    values at the samples k - 1 .. k + 2 (those that exist), or None."""
    idx = np.arange(max(0, k - 1), min(t.size, k + 3))
    if idx.size < 3:
        return None
    f = np.linalg.det(np.einsum("ki,nkj->nij", B[k], B[idx]))
    tt = t[idx] - t[k]
    coeffs = np.polyfit(tt, f, idx.size - 1)
    h = t[k + 1] - t[k]
    roots = [r.real + t[k] for r in np.roots(coeffs) if abs(r.imag) < 1e-12 * h and 0.0 < r.real < h]
    return roots[0] if len(roots) == 1 else None


def _sign_changes(
    problem: _Problem, systems: ForceSystems, pp: _Pseudo | None, singular: np.ndarray, has_law: bool
) -> list[ChainSingularity]:
    """Rank losses between consecutive regular samples: det(J_P,k^T J_P,k+1) < 0 (columns scaled)."""
    t = systems.states.t
    if t.size < 2 or pp is None:
        return []
    B = _scaled_passive(systems, pp)
    if B.shape[1] == B.shape[2]:  # det(B_k^T B_k+1) = det(B_k) det(B_k+1): one determinant per sample
        sign = np.sign(np.linalg.det(B))
        candidates = np.flatnonzero(sign[:-1] * sign[1:] < 0)
    else:
        candidates = np.arange(t.size - 1)
    det = np.full(t.size - 1, np.nan)
    det[candidates] = np.linalg.det(np.einsum("nki,nkj->nij", B[candidates], B[candidates + 1]))
    tol = problem.tol
    r0 = int(systems.unknown.size + systems.passive.size)
    out: list[ChainSingularity] = []
    ks = [int(k) for k in candidates if det[k] < 0 and not (singular[k] or singular[k + 1])]
    if not ks:
        return out
    if not has_law:
        return [
            ChainSingularity(0.5 * (float(t[k]) + float(t[k + 1])), SingularKind.UNRESOLVED, float("nan")) for k in ks
        ]
    idx = np.array(ks)
    refs = B[idx]
    # every state inside a bracket is continued from its left sample's (on the same assembly mode)
    states = systems.states
    start = (states.x[idx], states.v[idx], t[idx])
    f_lo = np.linalg.det(np.einsum("mki,mkj->mij", refs, refs))

    def values_at(tt: np.ndarray, which: np.ndarray) -> np.ndarray:
        return problem.passive_dets_at(tt, (start[0][which], start[1][which], start[2][which]), refs[which])

    first = np.array([np.nan if (f := _first_trial(t, B, k)) is None else f for k in ks])
    roots = refine_roots(values_at, t[idx], t[idx + 1], f_lo, det[idx], tol=tol.instant_s, first=first)
    at = problem.at(roots, problem.configurations_near(roots, start))
    for i, t_s in enumerate(roots):
        incons = inconsistency(at.A(i), at.b[i], tol.rcond, max_rank=r0 - 1)
        kind = SingularKind.REMOVABLE if incons < tol.consistency else SingularKind.PARALLEL
        out.append(ChainSingularity(float(t_s), kind, incons))
    return out
