"""Check pus3sp's closed-chain forces on the LAAS parallel-robot zoo against an independent computation.

Usage::

    python scripts/check_zoo.py ZOO/robots/NAME [--extra J1,J2,...] [--amplitude RAD] [--samples N]

``ZOO`` is a checkout of Gepetto/example-parallel-robots (a plain URDF and a ``robot.yaml`` per robot, read
as published). The motion starts where the loops close nearest the file's pose (pus3sp's self-assembly,
every joint free) and moves every motor by ``amplitude * sin(2 pi t)`` over half a second; the joints of
``--extra`` (the spins the motors leave free, as the run names them) are prescribed at their assembled
values and actuated too. The motion and the configurations are pus3sp's (its self-assembly and state
completion; the closure of each configuration is checked here).

The independent computation of the forces uses Pinocchio and numpy only, not pus3sp's engine: the tree from
``pin.buildModelFromUrdf`` (from pus3sp's reader where the yaml replaces joints: ``joint_name``) and the
loop frames from the yaml. At each sample of pus3sp's configurations
it checks the closure (the frames' placements), builds the loop Jacobian J (world-aligned frame Jacobians,
side A minus side B; linear rows only for a ``3d`` pair), the velocities and accelerations of the
dependent joints from the prescribed ones (least squares, the drift from the frames' classical
accelerations at zero joint acceleration), and the actuator forces u = G^T rnea(q, v, a) with
G = [I; -pinv(J_dep) J_ind] (v = G v_ind): the loops' forces do no work on G, so no loop force is
needed. Prints, per robot, the largest |u_pus3sp - u_independent| relative to the peak |u|, the closure
residual, and the balance residual of pus3sp's own result; exits 1 if the agreement is worse than 1e-6.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def independent_forces(
    model: pin.Model, pairs: list[tuple[str, str, str]], names: list[str], Q: dict[str, np.ndarray], law: tuple
) -> tuple[np.ndarray, float]:
    """(N, k) actuator forces for the prescribed joints ``names`` (same order), and the largest closure gap."""
    data = model.createData()
    ind = np.array([model.idx_vs[model.getJointId(n)] for n in names])
    dep = np.setdiff1d(np.arange(model.nv), ind)
    qs, vs, accs = law
    N = qs.shape[0]
    u = np.zeros((N, len(names)))
    gap = 0.0
    frames = [(model.getFrameId(a), model.getFrameId(b), kind) for a, b, kind in pairs]
    for n in range(N):
        q = pin.neutral(model)
        for j in range(1, model.njoints):
            name = model.names[j]
            q[model.idx_qs[j] : model.idx_qs[j] + model.nqs[j]] = Q[name][n]
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, q)
        rows = []
        for fa, fb, kind in frames:
            Ma, Mb = data.oMf[fa], data.oMf[fb]
            gap = max(gap, float(np.linalg.norm(Ma.translation - Mb.translation)))
            if kind == "6d":
                gap = max(gap, float(np.linalg.norm(pin.log3(Ma.rotation.T @ Mb.rotation))))
            Jd = pin.getFrameJacobian(model, data, fa, WORLD) - pin.getFrameJacobian(model, data, fb, WORLD)
            rows.append(Jd if kind == "6d" else Jd[:3])
        J = np.vstack(rows)
        Jpinv = np.linalg.pinv(J[:, dep], rcond=1e-10)
        v = np.zeros(model.nv)
        v[ind] = vs[n]
        v[dep] = -Jpinv @ (J[:, ind] @ vs[n])
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        drift = []
        for fa, fb, kind in frames:
            da = pin.getFrameClassicalAcceleration(model, data, fa, WORLD).vector
            db = pin.getFrameClassicalAcceleration(model, data, fb, WORLD).vector
            drift.append((da - db) if kind == "6d" else (da - db)[:3])
        a = np.zeros(model.nv)
        a[ind] = accs[n]
        a[dep] = -Jpinv @ (J[:, ind] @ accs[n] + np.concatenate(drift))
        tau = pin.rnea(model, data, q, v, a)
        G = np.zeros((model.nv, ind.size))
        G[ind] = np.eye(ind.size)
        G[dep] = -Jpinv @ J[:, ind]
        u[n] = G.T @ tau
    return u, gap


def main(argv: list[str] | None = None) -> int:
    from pus3sp.closedchain import JointMotion, assemble, load_closed_chain, trajectory_inverse_dynamics

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("robot", type=Path, help="a zoo robot's folder (robot.urdf and robot.yaml)")
    p.add_argument("--extra", default="", help="joints prescribed and actuated besides the motors")
    p.add_argument("--amplitude", type=float, default=0.01, help="motor amplitude [rad or m]")
    p.add_argument("--samples", type=int, default=51)
    args = p.parse_args(argv)
    warnings.simplefilter("ignore")
    urdf = args.robot / "robot.urdf"
    spec = yaml.safe_load((args.robot / "robot.yaml").read_text())
    pairs = [(a, b, kind) for (a, b), kind in zip(spec["closed_loop"], spec["type"])]
    chain = load_closed_chain(urdf, assemble=True)
    extra = [j for j in args.extra.split(",") if j]
    names = [*chain.actuated, *extra]
    assembly = assemble(chain)
    q0, values = assembly.q, assembly.values()
    model = chain.model
    start = np.array([values[n] for n in names])
    amp = np.where(np.arange(len(names)) < len(chain.actuated), args.amplitude, 0.0)
    w = 2 * math.pi

    def law(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = np.asarray(t, dtype=float)[:, None]
        return start + amp * np.sin(w * s), amp * w * np.cos(w * s), -amp * w * w * np.sin(w * s)

    t = np.linspace(0.0, 0.5, args.samples)
    motion = JointMotion.from_function(names, t, law)
    result = trajectory_inverse_dynamics(chain, motion, q0=q0, unknown=names)
    states = result.states
    Q = {}
    for j in range(1, model.njoints):
        iq, nq = model.idx_qs[j], model.nqs[j]
        Q[str(model.names[j])] = states.q[:, iq : iq + nq]
    # the tree: Pinocchio's own URDF parser, unless the yaml replaces joints (then pus3sp's reader's tree)
    tree = chain.model if spec.get("joint_name") else pin.buildModelFromUrdf(str(urdf))
    u_ind, gap = independent_forces(tree, pairs, names, Q, law(t))
    peak = float(np.max(np.abs(u_ind)))
    diff = float(np.nanmax(np.abs(result.u - u_ind)))
    held = ", ".join(f"{list(j)} {h:.2e}" for j, h in result.held_free_motions) or "none"
    print(
        f"{args.robot.name} ({'tree from pus3sp' if spec.get('joint_name') else 'tree from Pinocchio'}): "
        f"{len(names)} prescribed and actuated, {len(t)} samples, valid {result.is_valid()}, "
        f"peak |u| {peak:.6g} N m or N, max |u - u_independent| {diff:.3e} ({diff / peak:.2e} of the peak), "
        f"closure gap {gap:.1e} m or rad, balance residual {float(np.max(result.dynamics_residual)):.1e}, "
        f"held free motions: {held}"
    )
    return 0 if result.is_valid() and diff <= 1e-6 * peak else 1


if __name__ == "__main__":
    sys.exit(main())
