"""Reference engine: the inverse dynamics of the 3PUS-S(P) on Pinocchio, sample by sample.

The generic closed-chain path of :mod:`pus3sp.closedchain` along the whole motion: the middle leg's
joints (S_rx, S_ry, S_rz, slide) follow from the platform's motion and are the independent joints;
the legs' joints are completed by :func:`~pus3sp.closedchain.states.complete_states` (Newton on
the closure from the closed-form leg inverse kinematics, then the linear closures J v = 0,
J a + gamma = 0), one
RNEA pass per sample gives the force balance A x = b with A = [S^T J^T] (13 x 13), b = RNEA -
tau_spring, x = (u, lambda), and the systems of all samples are solved together
(:func:`~pus3sp.closedchain.forces.force_systems`; ill-conditioned samples by a rank-revealing SVD).
Rods may carry mass (the batched engine, :mod:`pus3sp.dynamics.batched`, is exact for massless rods
only).

Unknown generalized forces: the three actuators P1..P3 and the slide. The slide's generalized force
u_s is the force along w on the platform that its joint must carry:

* configuration 1 (slide locked, v_s = a_s = 0): u_s = Fw, the locking (constraint) force;
* configuration 2 (slide free): the spring F_spring = F_pre + K (d0 - d) is a known generalized
  force, and u_s is the external force F_ext along w at Q. An external force along w at Q has a
  generalized force on the slide only (its moment about S vanishes, Q - S being parallel to w),
  so the solve determines it exactly; the middle leg's force on the platform F4 = Fu u + Fv v + Fw w
  is then the wrench through the slide joint with F_ext applied to the platform, Fw = F_spring.

Frames and signs: see :mod:`pus3sp.dynamics.results`. Singular samples and instants are classified
as in :mod:`pus3sp.dynamics.singularities`, with the same tolerances as the batched engine.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pus3sp.closedchain.forces import ChainForces
from pus3sp.closedchain.motion import JointMotion
from pus3sp.closedchain.one_state import force_system as chain_force_system
from pus3sp.closedchain.singular import inconsistency, refine_roots, removable_limit
from pus3sp.closedchain.solve import solve_systems
from pus3sp.closedchain.states import ChainStates, complete_states
from pus3sp.closedchain.systems import ForceSystems, force_systems
from pus3sp.closedchain.workspace import Workspace
from pus3sp.dynamics.kinematics import (
    LegKinematics,
    PlatformKinematics,
    middle_leg_angles,
    platform_kinematics,
    tree_configurations,
)
from pus3sp.dynamics.results import ClosureMeasure, ForceTrajectory, SingularInstant, SingularKind
from pus3sp.dynamics.singularities import (
    dedupe_instants,
    derivative_stencil,
    flag_parallel_bands,
    group_indeterminate,
    kind_of,
    sign_change_brackets,
)
from pus3sp.dynamics.wrench import platform_demand, wrench_condition, wrench_matrix
from pus3sp.errors import ClosureError, MotionError, SingularityError
from pus3sp.model.mechanism import MIDDLE_JOINTS, PRISMATIC_JOINTS, SLIDE_JOINT, Mechanism
from pus3sp.motion.laws import MotionLaw
from pus3sp.motion.samples import PlatformMotion, check_locked_slide
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances
from pus3sp.vectors import cross

ENGINE = "reference"
Progress = Callable[[int, int], None]


def _tau_known(mech: Mechanism, config: int, d: float) -> np.ndarray:
    tau = np.zeros(mech.chain.model.nv)
    if config == 2:
        tau[mech.i_slide] = mech.slide_law.spring_force(d)
    return tau


def force_system(
    mech: Mechanism, ws: Workspace, q: np.ndarray, v: np.ndarray, a: np.ndarray, config: int, d: float
) -> tuple[np.ndarray, np.ndarray]:
    """A = [S^T J^T] (13 x 13) and b = RNEA(q, v, a) - tau_spring of one consistent state (q, v, a)."""
    from pus3sp.closedchain.one_state import chain_state

    system = chain_force_system(
        chain_state(mech.chain, ws, q, v), a, mech.i_unknown, tau_known=_tau_known(mech, config, d)
    )
    return system.A, system.b


MIDDLE_LEG = (*MIDDLE_JOINTS, SLIDE_JOINT)


def middle_leg_motion(mech: Mechanism, motion: PlatformMotion, pk: PlatformKinematics | None = None) -> JointMotion:
    """The motion of the middle leg's joints (S_rx, S_ry, S_rz, slide) that realises a platform motion.

    The chain S_rx-S_ry-S_rz has R = Rx(qx) Ry(qy) Rz(qz) and the angular velocity
    omega = E(q) q' with E = [x, Rx y, Rx Ry z] (joint axes in {O}); so q' = E^-1 omega and
    q'' = E^-1 (alpha - qx' qy' (x cross Rx y) - qz' (omega_xy cross Rx Ry z)), omega_xy = qx' x + qy' Rx y.
    The slide's value is d - d0 (its rates d', d'').
    """
    pk = platform_kinematics(motion, mech.params) if pk is None else pk
    ang = middle_leg_angles(pk.R)
    cx, sx, cy, sy = np.cos(ang[:, 0]), np.sin(ang[:, 0]), np.cos(ang[:, 1]), np.sin(ang[:, 1])
    ex = np.array([1.0, 0.0, 0.0])
    ey = np.stack([np.zeros_like(cx), cx, sx], axis=1)  # Rx y
    ez = np.stack([sy, -sx * cy, cx * cy], axis=1)  # Rx Ry z

    def solve_e(w: np.ndarray) -> np.ndarray:  # E^-1 w in closed form (E = [x, Rx y, Rx Ry z])
        dz = (cx * w[:, 2] - sx * w[:, 1]) / cy
        return np.stack([w[:, 0] - sy * dz, cx * w[:, 1] + sx * w[:, 2], dz], axis=1)

    dq = solve_e(pk.omega)
    w_xy = dq[:, :1] * ex + dq[:, 1:2] * ey
    bias = dq[:, :1] * dq[:, 1:2] * cross(ex, ey) + dq[:, 2:3] * cross(w_xy, ez)
    ddq = solve_e(pk.alpha - bias)
    q = np.column_stack([ang, motion.d - mech.params.d0])
    v = np.column_stack([dq, motion.dd])
    a = np.column_stack([ddq, motion.ddd])
    return JointMotion(MIDDLE_LEG, motion.t, q, v, a)


def middle_leg_law(mech: Mechanism, law: MotionLaw, t: np.ndarray | None = None) -> JointMotion:
    """:func:`middle_leg_motion` of a platform motion law, sampled at t (default the law's own samples),
    with the law itself (for limits and the location of singular instants between samples)."""

    def joint_law(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        jm = middle_leg_motion(mech, law(np.asarray(tt, dtype=float)))
        return jm.q, jm.v, jm.a

    times = law.sample(t).t
    return JointMotion.from_function(MIDDLE_LEG, times, joint_law)


def generic_inverse_dynamics(
    mech: Mechanism, law: MotionLaw, t: np.ndarray | None = None, *, tol: Tolerances = DEFAULT_TOLERANCES
) -> ChainForces:
    """The 3PUS-S(P) through the generic trajectory API alone
    (:func:`~pus3sp.closedchain.forces.trajectory_inverse_dynamics`).

    The middle leg's joints are the independent joints (:func:`middle_leg_law`); the states are completed
    by the generic continuation (no closed-form guess); the unknown generalized forces are the three
    actuators and the slide (its locking force in configuration 1, the external force along w in
    configuration 2, where the spring is a known force of the slide's position); singular samples and
    instants are classified by the generic rules (the conditioning of the passive loop Jacobian), not the
    wrench matrix of the 3PUS-S(P) engines. ``scripts/benchmark.py`` times this path (``generic_us``).
    """
    from pus3sp.closedchain.forces import trajectory_inverse_dynamics

    spring = mech.slide_law

    def tau_known(states: ChainStates) -> np.ndarray:
        tk = np.zeros((len(states), mech.chain.model.nv))
        cfg2 = law.config_at(states.t) == 2
        d = states.q[:, mech.i_slide] + mech.params.d0
        tk[cfg2, mech.i_slide] = spring.spring_force(d[cfg2])
        return tk

    unknown = (*PRISMATIC_JOINTS, SLIDE_JOINT)
    return trajectory_inverse_dynamics(
        mech.chain,
        middle_leg_law(mech, law, t),
        unknown=unknown,
        tau_known=tau_known,
        wrench_joints=(SLIDE_JOINT,),
        tol=tol,
    )


class _Systems:
    """The per-sample force systems of a motion: A (N, 13, 13), b (N, 13), the slide wrench map
    (base (N, 6), cut (N, 6, 9)), the closure residuals (N, 3), and the solutions x (N, 13)."""

    def __init__(
        self,
        mech: Mechanism,
        motion: PlatformMotion,
        progress: Progress | None = None,
        tol: Tolerances = DEFAULT_TOLERANCES,
    ) -> None:
        q, legs, pk = tree_configurations(mech, motion)
        self.q, self.legs, self.pk = q, legs, pk
        slide = mech.slide_joint_id
        joints = middle_leg_motion(mech, motion, pk)
        # Every sample's Newton iteration starts from the closed-form leg inverse kinematics (exact to
        # round-off, so it ends at once; any motion, however coarsely sampled, stays on its branch).
        states = complete_states(mech.chain, joints, q_guess=q, placements=(slide,), tol=tol)
        tau_known = np.zeros((len(motion), mech.chain.model.nv))
        cfg2 = motion.config == 2
        tau_known[cfg2, mech.i_slide] = mech.slide_law.spring_force(motion.d[cfg2])
        systems: ForceSystems = force_systems(states, mech.i_unknown, tau_known=tau_known, wrench_joints=(slide,))
        self.systems = systems
        self.A = systems.A()
        self.b = systems.b
        self.base, self.cut = systems.wrench_base[slide], systems.wrench_cut[slide]
        self.loop = states.closure_residual
        bad = np.flatnonzero(np.max(self.loop, axis=1) > tol.loop)
        if bad.size:
            k = int(bad[0])
            raise ClosureError(
                f"the state at t = {float(motion.t[k])!r} s is off the loop closure (|phi| = {self.loop[k, 0]:.2e} "
                f"m, |J v| = {self.loop[k, 1]:.2e}, |J a + gamma| = {self.loop[k, 2]:.2e}): does the "
                "model match the parameters?"
            )
        if progress is not None:
            progress(len(motion), len(motion))

    def solve(self, tol: Tolerances) -> np.ndarray:
        """x (N, 13) = (u, lambda) of every sample (least squares where the system is rank-deficient)."""
        return solve_systems(self.systems, tol)


def _systems_at(mech: Mechanism, law: MotionLaw, t: np.ndarray, config: np.ndarray | int) -> _Systems:
    mo = law(np.asarray(t, dtype=float))
    cfg = np.broadcast_to(np.asarray(config), mo.t.shape)
    if np.any(mo.config != cfg):
        mo = PlatformMotion(mo.t, mo.phi, mo.dphi, mo.ddphi, mo.d, mo.dd, mo.ddd, np.array(cfg))
    return _Systems(mech, mo)


def _as_samples(motion: MotionLaw | PlatformMotion, t: np.ndarray | None) -> tuple[MotionLaw | None, PlatformMotion]:
    if isinstance(motion, MotionLaw):
        return motion, motion.sample(t)
    if t is not None:
        raise MotionError("t is for a MotionLaw; a PlatformMotion is already sampled")
    return None, motion


def inverse_dynamics(
    mech: Mechanism,
    motion: MotionLaw | PlatformMotion,
    t: np.ndarray | None = None,
    *,
    tol: Tolerances = DEFAULT_TOLERANCES,
    progress: Progress | None = None,
) -> ForceTrajectory:
    """Driving, rod, middle-leg, spring and external forces along a prescribed motion.

    Args:
        mech: the mechanism (rods may carry mass).
        motion: a :class:`MotionLaw` (sampled at ``t``, default its own sample times; evaluated
            between samples to take continuous limits and to locate singular instants), or a
            :class:`PlatformMotion` alone (then a sample exactly on a removable singularity raises
            :class:`SingularityError` and a sign change between samples is ``unresolved``).
        t: sample times [s], shape (N,), for a law.
        tol: the thresholds (the same in both engines).
        progress: called as progress(done, total) every few hundred samples.

    Raises:
        UnreachablePoseError, MotionError, ClosureError, SingularityError.
    """
    law, samples = _as_samples(motion, t)
    check_locked_slide(samples, mech.params.d0)
    N = len(samples)
    systems = _Systems(mech, samples, progress, tol)
    legs, pk = systems.legs, systems.pk
    W = wrench_matrix(mech.params, pk, legs)
    cond = wrench_condition(W)
    A, b = systems.A, systems.b
    x = systems.solve(tol)
    det_sign = np.linalg.slogdet(A)[0]
    singular = np.full(N, "", dtype=object)
    instants: list[SingularInstant] = []
    null_dir = np.full((N, 6), np.nan)
    exact = np.flatnonzero(cond > tol.singular_cond)
    demand = platform_demand(mech.params, pk, samples.config, samples.d) if exact.size else np.zeros((0, 6))
    for n in exact:
        cfg = int(samples.config[n])
        incons = inconsistency(W[n], demand[n], tol.rcond)  # on the platform's system, as the batched engine
        kind = kind_of(incons, tol)
        if kind is SingularKind.REMOVABLE and law is None:
            raise SingularityError(
                f"sample {n} (t = {float(samples.t[n])!r} s) is singular (cond = {cond[n]:.3e}); "
                "pass the motion as a MotionLaw to take the continuous limit"
            )
        if kind is SingularKind.REMOVABLE:
            assert law is not None
            times, weights = derivative_stencil(law, float(samples.t[n]), cfg, tol)
            use = weights != 0.0
            around = _systems_at(mech, law, times[use], cfg)
            around_cond = wrench_condition(wrench_matrix(mech.params, around.pk, around.legs))
            limit = None
            if not np.all(around_cond > tol.singular_cond):  # singular at an instant, not over an interval
                dA = np.einsum("k,kij->ij", weights[use], around.A)
                db = np.einsum("k,ki->i", weights[use], around.b)
                try:
                    limit = removable_limit(A[n], b[n], dA, db, tol.rcond)
                except np.linalg.LinAlgError:  # not crossed at first order: the limit is not determined
                    limit = None
            if limit is None:
                kind = SingularKind.INDETERMINATE
                null_dir[n] = _platform_null_direction(W[n])
            else:
                x[n] = limit
        if kind is not SingularKind.INDETERMINATE:
            instants.append(SingularInstant(float(samples.t[n]), kind, cfg, incons))
        singular[n] = kind.value
        if kind is not SingularKind.REMOVABLE:
            x[n] = np.nan  # no finite or no determined force: flagged, never a number
    instants += group_indeterminate(samples.t, samples.config, singular)
    instants += _sign_change_instants(mech, samples, law, det_sign, singular, tol)
    instants = dedupe_instants(instants, samples.t)
    flag_parallel_bands(instants, samples.t, cond, singular, tol.band_cond)
    return _trajectory(mech, samples, systems, x, cond, singular, instants, null_dir)


def _platform_null_direction(W: np.ndarray) -> np.ndarray:
    """Unit right null vector of the platform's wrench matrix (f1, f2, f3, Fu, Fv, F_w-line), shape (6,)."""
    v = np.linalg.svd(W)[2][-1]
    return v * np.sign(v[np.argmax(np.abs(v))])


def _trajectory(
    mech: Mechanism,
    samples: PlatformMotion,
    systems: _Systems,
    x: np.ndarray,
    cond: np.ndarray,
    singular: np.ndarray,
    instants: list[SingularInstant],
    null_dir: np.ndarray,
) -> ForceTrajectory:
    """Forces from the solutions x (N, 13) = (u (4), lambda (9))."""
    N = len(samples)
    legs: LegKinematics = systems.legs
    cfg2 = samples.config == 2
    u, lam = x[:, :4], x[:, 4:]
    lam3 = lam.reshape(N, 3, 3)
    F_ext = np.where(cfg2, u[:, 3], 0.0)
    f = -np.einsum("nki,nki->nk", legs.e, lam3)  # rod pushes the platform with f e = -lam
    lateral = np.linalg.norm(-lam3 - f[..., None] * legs.e, axis=2)
    wrench = systems.base - np.einsum("nij,nj->ni", systems.cut, lam)
    wrench[:, 2] -= F_ext  # F_ext acts along w at Q: the slide joint's local z axis and origin
    finite = np.all(np.isfinite(x), axis=1)
    resid = np.full(N, np.inf)
    resid[finite] = np.max(np.abs(np.einsum("nij,nj->ni", systems.A[finite], x[finite]) - systems.b[finite]), axis=1)
    has_null = np.any(np.isfinite(null_dir))
    return ForceTrajectory(
        t=samples.t.copy(),
        config=samples.config.copy(),
        p=legs.p,
        Fd=u[:, :3].copy(),
        dp=legs.dp,
        ddp=legs.ddp,
        rod_force=f,
        rod_lateral=lateral,
        F4_Q=wrench[:, :3],
        M4_Q=wrench[:, 3:],
        F_spring=np.asarray(mech.slide_law.spring_force(samples.d), dtype=float),
        F_ext=F_ext,
        cond=cond,
        dynamics_residual=resid,
        closure_residual=systems.loop,
        closure_measure=ClosureMeasure.CUT_GAP,
        singular=singular.astype(str),
        singularities=tuple(sorted(instants, key=lambda s: s.t_s)),
        engine=ENGINE,
        null_direction=null_dir if has_null else None,
    )


def _sign_change_instants(
    mech: Mechanism,
    samples: PlatformMotion,
    law: MotionLaw | None,
    det_sign: np.ndarray,
    singular: np.ndarray,
    tol: Tolerances,
) -> list[SingularInstant]:
    """Instants where det A changes sign between two regular samples (a rank loss in between), located by
    the Illinois method on det A(t), all brackets in lockstep (one batched evaluation per round)."""
    brackets = sign_change_brackets(det_sign, singular, samples.config)
    if not brackets:
        return []
    k = np.array(brackets)
    cfg = samples.config[k].astype(int)
    if law is None:  # neither located nor classified: a neighbour's system says nothing reliable
        return [
            SingularInstant(0.5 * float(samples.t[j] + samples.t[j + 1]), SingularKind.UNRESOLVED, int(c), float("nan"))
            for j, c in zip(k, cfg)
        ]

    def det_at(t: np.ndarray, which: np.ndarray) -> np.ndarray:
        sign, logdet = np.linalg.slogdet(_systems_at(mech, law, t, cfg[which]).A)
        return np.asarray(sign * np.exp(logdet - ref_log[which]))

    lo, hi = samples.t[k], samples.t[k + 1]
    sign_lo, log_lo = np.linalg.slogdet(_systems_at(mech, law, lo, cfg).A)
    sign_hi, log_hi = np.linalg.slogdet(_systems_at(mech, law, hi, cfg).A)
    ref_log = np.maximum(log_lo, log_hi)  # det scaled by its bracket's larger end: no overflow
    t_s = refine_roots(
        det_at, lo, hi, sign_lo * np.exp(log_lo - ref_log), sign_hi * np.exp(log_hi - ref_log), tol=tol.instant_s
    )
    at = _systems_at(mech, law, t_s, cfg)
    W_at = wrench_matrix(mech.params, at.pk, at.legs)
    demand = platform_demand(mech.params, at.pk, cfg, law(t_s).d)
    found = []
    for j in range(k.size):
        incons = inconsistency(W_at[j], demand[j], tol.rcond)
        found.append(SingularInstant(float(t_s[j]), kind_of(incons, tol), int(cfg[j]), incons))
    return found
