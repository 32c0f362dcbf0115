"""The engine at one state: N = 1 of the batched code, for callers that hold one (q, v) at a time.

Nothing here is a second implementation: every function runs the engine's own passes and linear algebra
(:func:`~pus3sp.closedchain.states.states_at`, :class:`~pus3sp.closedchain.closure.ClosureSolver`,
:func:`~pus3sp.closedchain.systems.force_systems`, :func:`~pus3sp.closedchain.solve.solve_force_systems`)
on one sample, and returns one sample's arrays.

A :class:`ChainState` stays bound to the :class:`~pus3sp.closedchain.workspace.Workspace` it was computed
in: :meth:`ChainState.data` refuses once the workspace has computed another state, so nothing can read
what ``data`` happens to hold from an earlier sample. Conventions as in
:mod:`~pus3sp.closedchain.cuts` ({world} axes, SI units): residual phi = p1 - p2 (and log(R1 R2^T) for
a weld), J = d phi / dq, J a + gamma the relative acceleration of the cut; lambda the wrench that
link2's body exerts on link1's body at the cut.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from pus3sp.closedchain.chain import ClosedChain
from pus3sp.closedchain.closure import ClosureSolver
from pus3sp.closedchain.layout import from_q, to_q
from pus3sp.closedchain.linalg import DEFAULT_RCOND
from pus3sp.closedchain.loads import ExternalWrench, frame_loads, joint_external_forces, pinocchio_forces
from pus3sp.closedchain.solve import solve_force_systems
from pus3sp.closedchain.states import ChainStates, closure_residuals, dependent_rates, states_at
from pus3sp.closedchain.systems import ForceSystems, force_systems
from pus3sp.closedchain.workspace import Workspace, placement_pass
from pus3sp.errors import ClosureError, Pus3spError
from pus3sp.tolerances import DEFAULT_TOLERANCES


@dataclass(frozen=True)
class ChainState:
    """Kinematics of a closed chain at one (q, v) (see the module docstring).

    Attributes:
        q: configuration, shape (nq,); v: velocity, shape (nv,), or None (position level only).
        p1, p2: cut points of side 1 and side 2 of every loop, shape (n_loops, 3) [m].
        J: loop-closure Jacobian d phi/dq, shape (nc, nv).
        gamma: drift (J a + gamma = relative acceleration of the cut), shape (nc,) [m/s^2], or None without v.
        frame_jacobians: frame id -> 6 x nv Jacobian of the frame, LOCAL_WORLD_ALIGNED (linear rows first).
        frame_drifts: frame id -> classical acceleration [linear; angular] of the frame at a = 0,
            LOCAL_WORLD_ALIGNED, shape (6,) (only with v).
        states: the same state as the engine's :class:`~pus3sp.closedchain.states.ChainStates` with N = 1
            (zero acceleration; zero velocity when v is None).
    """

    chain: ClosedChain
    q: np.ndarray
    v: np.ndarray | None
    p1: np.ndarray
    p2: np.ndarray
    J: np.ndarray
    gamma: np.ndarray | None
    frame_jacobians: Mapping[int, np.ndarray]
    frame_drifts: Mapping[int, np.ndarray]
    workspace: Workspace = field(repr=False, compare=False)
    stamp: int = field(repr=False, compare=False)
    states: ChainStates = field(repr=False, compare=False)

    @property
    def loop_residual(self) -> np.ndarray:
        """phi(q) of every loop, stacked, shape (nc,) [m, and rad for a weld's rotation rows]."""
        assert self.states.phi is not None
        return self.states.phi[0]

    def data(self) -> pin.Data:
        """The workspace's ``pin.Data``, which holds this state's joint placements.

        Raises:
            Pus3spError: the workspace has computed another state since (this one is stale).
        """
        if self.workspace.stamp != self.stamp:
            raise Pus3spError("stale ChainState: its workspace has computed another state since")
        return self.workspace.data

    def with_velocity(self, v: np.ndarray, frames: Iterable[int] = ()) -> ChainState:
        """The same configuration with velocity v; ``frames`` adds frames whose drift is wanted (those of
        this state's Jacobians are always included)."""
        return chain_state(self.chain, self.workspace, self.q, v, frames=(*self.frame_jacobians, *frames))


def chain_state(
    chain: ClosedChain, ws: Workspace, q: np.ndarray, v: np.ndarray | None = None, frames: Iterable[int] = ()
) -> ChainState:
    """The state of ``chain`` at (q, v), computed in ``ws`` (see the module docstring).

    Args:
        q: configuration, shape (nq,); v: velocity, shape (nv,), or None.
        frames: ids of frames whose Jacobian (and, with v, drift) the caller needs.
    """
    q = np.asarray(q, dtype=float)
    frames = tuple(frames)
    st = states_at(chain, q[None], None if v is None else np.asarray(v, dtype=float)[None], frames=frames, ws=ws)
    ws.stamp += 1
    p = st.cut_points[0]
    return ChainState(
        chain=chain,
        q=q.copy(),
        v=None if v is None else st.v[0],
        p1=p[:, 0],
        p2=p[:, 1],
        J=st.J[0],
        gamma=None if v is None else st.gamma[0],
        frame_jacobians={f: J[0] for f, J in st.frame_jacobians.items()},
        frame_drifts={} if v is None else {f: d[0] for f, d in st.frame_drifts.items()},
        workspace=ws,
        stamp=ws.stamp,
        states=st,
    )


def loop_residual(chain: ClosedChain, ws: Workspace, q: np.ndarray) -> np.ndarray:
    """phi(q) for every cut, stacked, shape (nc,) [m, and rad for a weld's rotation rows]."""
    return chain_state(chain, ws, q).loop_residual


def constraint_jacobian(chain: ClosedChain, ws: Workspace, q: np.ndarray) -> np.ndarray:
    """J(q) = d phi/dq, shape (nc, nv)."""
    return chain_state(chain, ws, q).J


def constraint_drift(chain: ClosedChain, ws: Workspace, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """gamma(q, v): J a + gamma is the relative classical acceleration of the cuts, shape (nc,) [m/s^2]."""
    gamma = chain_state(chain, ws, q, v).gamma
    assert gamma is not None
    return gamma


def dependent_velocity(J: np.ndarray, v_given: np.ndarray, given_idx: np.ndarray) -> np.ndarray:
    """Full v with J v = 0 from v[given_idx] = v_given, shape (nv,) (J: loop Jacobian, (nc, nv)).

    Raises:
        ClosureError: the given coordinates do not determine the motion (a serial singularity of the loops).
    """
    return dependent_rates(np.asarray(J)[None], given_idx, np.asarray(v_given, dtype=float)[None])[0]


def dependent_acceleration(J: np.ndarray, gamma: np.ndarray, a_given: np.ndarray, given_idx: np.ndarray) -> np.ndarray:
    """Full a with J a + gamma = 0 from a[given_idx] = a_given, shape (nv,) (gamma: the drift at (q, v)).

    Raises:
        ClosureError: as :func:`dependent_velocity`.
    """
    return dependent_rates(
        np.asarray(J)[None], given_idx, np.asarray(a_given, dtype=float)[None], np.asarray(gamma)[None]
    )[0]


def complete_velocity(
    chain: ClosedChain,
    ws: Workspace,
    q: np.ndarray,
    v_given: np.ndarray,
    given_idx: np.ndarray,
    J: np.ndarray | None = None,
) -> np.ndarray:
    """Full v satisfying J v = 0 at q from the velocities ``v_given`` of the coordinates ``given_idx`` (J: the
    loop Jacobian at q, if already computed, (nc, nv))."""
    J = constraint_jacobian(chain, ws, q) if J is None else J
    return dependent_velocity(J, v_given, given_idx)


def complete_acceleration(
    chain: ClosedChain, ws: Workspace, q: np.ndarray, v: np.ndarray, a_given: np.ndarray, given_idx: np.ndarray
) -> np.ndarray:
    """Full a satisfying J a + gamma = 0 at (q, v) from the accelerations of the coordinates ``given_idx``."""
    state = chain_state(chain, ws, q, v)
    assert state.gamma is not None
    return dependent_acceleration(state.J, state.gamma, a_given, given_idx)


def solve_closure(
    chain: ClosedChain, ws: Workspace, q0: np.ndarray, fixed_idx: np.ndarray, *, tol: float = 1e-13, max_iter: int = 50
) -> np.ndarray:
    """Newton on the closure (the engine's :class:`~pus3sp.closedchain.closure.ClosureSolver`): adjust the
    coordinates not in ``fixed_idx`` until max |phi(q)| <= tol, each step the minimum-norm least-squares one
    with backtracking (a projection onto the closure: the free coordinates may outnumber the loop equations).

    Args:
        q0: initial guess, shape (nq,).
        fixed_idx: indices in v of the coordinates held fixed (e.g. the actuators).
        tol: stop when max |phi| <= tol [m].

    Returns:
        q on the constraint manifold, shape (nq,).

    Raises:
        ClosureError: no convergence within ``max_iter`` iterations, or no Newton step reduces the residual
            (unreachable held values or a singular configuration), with the last residual.
    """
    L = ws.layout
    ind = np.asarray(fixed_idx, dtype=int).reshape(-1)
    solver = ClosureSolver(chain, L, ind, replace(DEFAULT_TOLERANCES, loop=tol), ws=ws, target=tol, projection=True)
    x0 = from_q(L, np.asarray(q0, dtype=float))[0]
    try:
        x, _ = solver.newton(x0, np.zeros(ind.size), "closure", max_iter=max_iter)
    except ClosureError as exc:
        raise ClosureError(str(exc).removeprefix("closure: ")) from None
    ws.stamp += 1
    return to_q(L, x[None])[0]


def external_forces(state: ChainState, wrenches: Mapping[str, ExternalWrench] | None) -> pin.StdVec_Force:
    """Pinocchio's per-joint external forces (joint-local frames) from wrenches on named frames, placed with
    the joint placements of ``state`` (see :mod:`~pus3sp.closedchain.loads`)."""
    chain = state.chain
    loads = frame_loads(chain, wrenches)
    rotations = {j: R for j, (R, _) in placement_pass(chain, state.q[None], [ld.joint for ld in loads]).items()}
    return pinocchio_forces(joint_external_forces(chain.model.njoints, loads, rotations))[0]


def selection_matrix(nv: int, idx: np.ndarray) -> np.ndarray:
    """S with S[k, idx[k]] = 1, shape (len(idx), nv)."""
    S = np.zeros((len(idx), nv))
    S[np.arange(len(idx)), idx] = 1.0
    return S


@dataclass(frozen=True)
class ForceSystem:
    """The closed-chain force balance of one sample, A x = b, x = (u, lambda).

    Attributes:
        A: [S^T J^T], shape (nv, na + nc); b: RNEA(q, v, a, f_ext) - tau_known, shape (nv,).
        tau_tree: RNEA(q, v, a, f_ext), shape (nv,).
        wrench_base, wrench_cut: for each requested joint j, the wrench transmitted through j (parent
            on subtree, joint-local frame, [force; moment about the joint origin]) is
            ``wrench_base[j] - wrench_cut[j] @ lam``: shapes (6,) and (6, nc).
    """

    A: np.ndarray
    b: np.ndarray
    tau_tree: np.ndarray
    wrench_base: Mapping[int, np.ndarray]
    wrench_cut: Mapping[int, np.ndarray]


def _one_states(state: ChainState, a: np.ndarray, wrench_joints: Sequence[int]) -> ChainStates:
    """The state with acceleration a, as the engine's N = 1 states, carrying the placements of wrench_joints."""
    st = state.states
    a = np.asarray(a, dtype=float).reshape(1, -1)
    assert st.phi is not None
    res, defect = closure_residuals(st.phi, st.J, st.gamma, st.v, a, st.redundant_rows)
    missing = [int(j) for j in wrench_joints if int(j) not in st.placements]
    placements = {**st.placements, **placement_pass(state.chain, st.q, missing, ws=state.workspace)}
    return replace(st, a=a, closure_residual=res, closure_defect=defect, placements=placements)


def _one_systems(
    state: ChainState,
    a: np.ndarray,
    unknown_idx: np.ndarray,
    tau_known: np.ndarray | None,
    wrenches: Mapping[str, ExternalWrench] | None,
    wrench_joints: Sequence[int],
    caller: str,
) -> ForceSystems:
    """The engine's force systems (N = 1) of the state with acceleration a."""
    if state.v is None:
        raise Pus3spError(f"{caller} needs a state with its velocity (ChainState.with_velocity)")
    nv = state.chain.model.nv
    return force_systems(
        _one_states(state, a, wrench_joints),
        np.asarray(unknown_idx, dtype=int),
        tau_known=None if tau_known is None else np.asarray(tau_known, dtype=float).reshape(1, nv),
        wrench_joints=wrench_joints,
        wrenches=wrenches,
        ws=state.workspace,
    )


def force_system(
    state: ChainState,
    a: np.ndarray,
    unknown_idx: np.ndarray,
    *,
    wrenches: Mapping[str, ExternalWrench] | None = None,
    tau_known: np.ndarray | None = None,
    wrench_joints: Sequence[int] = (),
) -> ForceSystem:
    """The force balance at ``state`` with acceleration a (nv,), consistent with the closure (one RNEA pass of
    :func:`~pus3sp.closedchain.systems.force_systems`).

    Args:
        state: a :class:`ChainState` with its velocity.
        unknown_idx: indices in v whose generalized force is unknown (actuators, locks), shape (na,).
        wrenches: known external wrenches on named frames (world axes).
        tau_known: known generalized forces (springs), shape (nv,).
        wrench_joints: tree joints whose transmitted wrench is wanted.
    """
    systems = _one_systems(state, a, unknown_idx, tau_known, wrenches, wrench_joints, "force_system")
    return ForceSystem(
        systems.A(0),
        systems.b[0],
        systems.tau_tree[0],
        {j: w[0] for j, w in systems.wrench_base.items()},
        {j: C[0] for j, C in systems.wrench_cut.items()},
    )


@dataclass(frozen=True)
class InverseDynamicsSolution:
    """Result of one closed-chain inverse-dynamics solve, with its own checks.

    Attributes:
        u: generalized forces of the unknown coordinates, shape (na,) [N or N m].
        lam: cut wrenches on link1's body in {world} axes, shape (nc,) [N, N m] (a revolute or prismatic
            cut's: its rows' multipliers, the wrench :func:`~pus3sp.closedchain.cuts.wrench_bases` gives);
            where the motion does not determine a component (``unique`` False) the minimum-norm value.
        tau_tree: RNEA(q, v, a, f_ext), shape (nv,).
        singular_values: of A = [S^T J^T], descending, shape (min(nv, na + nc),).
        rank: numerical rank of A at ``rcond``.
        dynamics_residual: max |A x - (tau_tree - tau_known)| [N or N m].
        loop_position: max |phi(q)| [m]; loop_velocity: max |J v| [m/s];
        loop_acceleration: max |J a + gamma| [m/s^2].
        A, rhs: the solved system A x = rhs, A = [S^T J^T] (nv, na + nc), rhs = tau_tree - tau_known (nv,).
    """

    u: np.ndarray
    lam: np.ndarray
    tau_tree: np.ndarray
    singular_values: np.ndarray
    rank: int
    dynamics_residual: float
    loop_position: float
    loop_velocity: float
    loop_acceleration: float
    A: np.ndarray
    rhs: np.ndarray

    @property
    def n_unknowns(self) -> int:
        return self.u.size + self.lam.size

    @property
    def unique(self) -> bool:
        """True when A has full column rank: the forces are determined by the motion."""
        return self.rank == self.n_unknowns

    @property
    def cond(self) -> float:
        """2-norm condition number of A (inf when rank-deficient to machine precision)."""
        s = self.singular_values
        if s.size < self.n_unknowns or s[-1] == 0.0:
            return float("inf")
        return float(s[0] / s[-1])

    def is_valid(self, force_tol: float = 1e-8, loop_tol: float = 1e-9) -> bool:
        """True when the solution is unique and every residual is below its tolerance."""
        return bool(
            self.unique
            and self.dynamics_residual <= force_tol
            and self.loop_position <= loop_tol
            and self.loop_velocity <= loop_tol
            and self.loop_acceleration <= loop_tol
        )


def solve_at(
    state: ChainState,
    a: np.ndarray,
    unknown_idx: np.ndarray,
    *,
    wrenches: Mapping[str, ExternalWrench] | None = None,
    tau_known: np.ndarray | None = None,
    rcond: float = DEFAULT_RCOND,
) -> InverseDynamicsSolution:
    """The inverse dynamics at a computed state (with its velocity) and an acceleration a (nv,): the engine's
    force solve (:func:`~pus3sp.closedchain.solve.solve_force_systems`) of one sample, with the singular
    values and rank of A = [S^T J^T] at ``rcond``."""
    systems = _one_systems(state, a, unknown_idx, tau_known, wrenches, (), "solve_at")
    x = solve_force_systems(systems, replace(DEFAULT_TOLERANCES, rcond=rcond)).x[0]
    A, rhs = systems.A(0), systems.b[0]
    s = np.linalg.svd(A, compute_uv=False)
    na = systems.unknown.size
    res = systems.states.closure_residual[0]
    return InverseDynamicsSolution(
        u=x[:na],
        lam=x[na:],
        tau_tree=systems.tau_tree[0],
        singular_values=s,
        rank=int(np.sum(s > rcond * s[0])),
        dynamics_residual=float(np.max(np.abs(A @ x - rhs))),
        loop_position=float(res[0]),
        loop_velocity=float(res[1]),
        loop_acceleration=float(res[2]),
        A=A,
        rhs=rhs,
    )


def inverse_dynamics(
    chain: ClosedChain,
    ws: Workspace,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    unknown_idx: np.ndarray,
    *,
    wrenches: Mapping[str, ExternalWrench] | None = None,
    tau_known: np.ndarray | None = None,
    rcond: float = DEFAULT_RCOND,
) -> InverseDynamicsSolution:
    """Generalized forces of the coordinates ``unknown_idx`` and the cut wrenches for one motion state (q, v, a)
    (on the constraint manifold; shapes (nq,), (nv,), (nv,)); see :func:`solve_at`."""
    return solve_at(chain_state(chain, ws, q, v), a, unknown_idx, wrenches=wrenches, tau_known=tau_known, rcond=rcond)


def joint_wrenches(
    chain: ClosedChain,
    ws: Workspace,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    lam: np.ndarray,
    *,
    wrenches: Mapping[str, ExternalWrench] | None = None,
) -> np.ndarray:
    """Wrench transmitted through every tree joint, with the cut wrenches ``lam`` (nc,) applied.

    Returns:
        shape (njoints, 6): row j = [force, moment] [N, N m] that the parent body exerts on the subtree of
        joint j, in joint j's local frame, moment about the joint origin. Row 0 (universe) is zero. The
        joint's own generalized force is its projection on the motion subspace.
    """
    joints = range(1, chain.model.njoints)
    system = force_system(
        chain_state(chain, ws, q, v), a, np.zeros(0, dtype=int), wrenches=wrenches, wrench_joints=joints
    )
    out = np.zeros((chain.model.njoints, 6))
    for j in joints:
        out[j] = system.wrench_base[j] - system.wrench_cut[j] @ np.asarray(lam, dtype=float)
    return out


def cut_points(chain: ClosedChain, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
    """World positions of both sides of every cut, each shape (n_loops, 3) [m], read from the joint placements
    of a ``pin.Data`` right after the pass that computed them (prefer :func:`chain_state`, which never reads a
    ``pin.Data`` behind the engine's back)."""
    p1 = np.array([(data.oMi[c.joint1_id] * c.joint1_placement).translation for c in chain.constraints])
    p2 = np.array([(data.oMi[c.joint2_id] * c.joint2_placement).translation for c in chain.constraints])
    return p1, p2
