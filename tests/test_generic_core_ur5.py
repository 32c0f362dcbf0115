"""The generic closed-chain core on a robot it was not written for: a UR5 holding its tool point.

example-robot-data's UR5 URDF is closed into a loop by appending a ``<loop_joint>`` that pins a
point on ``tool0`` to a fixed point of ``world`` (one CONTACT_3D cut) and three ``<transmission>``
elements (shoulder pan, shoulder lift, elbow actuated; the wrist is passive and follows from the
closure). Visual/collision geometry and the URDF's own six transmissions are removed: meshes play
no part in the dynamics, and the loader would otherwise need the meshes' package path.
"""

from __future__ import annotations

import re
import site
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.closedchain.one_state import (
    complete_acceleration,
    complete_velocity,
    inverse_dynamics,
    loop_residual,
    selection_matrix,
)
from pus3sp.closedchain.workspace import Workspace

UR5_RELATIVE = Path("cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf")
ACTUATED = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")
Q_REF = np.array([0.4, -1.1, 1.3, -0.7, 1.2, 0.5])  # a generic pose, away from the wrist singularity
TOOL_OFFSET = np.array([0.05, -0.03, 0.12])  # the held point in tool0's frame [m]


def _ur5_urdf() -> Path | None:
    roots = {*site.getsitepackages(), site.getusersitepackages(), sysconfig.get_paths()["purelib"]}
    for root in roots:
        path = Path(root) / UR5_RELATIVE
        if path.is_file():
            return path
    return None


@pytest.fixture(scope="module")
def closed_ur5():
    path = _ur5_urdf()
    if path is None:
        pytest.skip("example-robot-data's UR5 URDF is not installed")
    text = path.read_text(encoding="utf-8")
    for tag in ("visual", "collision", "transmission"):
        text = re.sub(rf"<{tag}\b.*?</{tag}>", "", text, flags=re.S)
    tree = pin.buildModelFromXML(text)
    data = tree.createData()
    pin.framesForwardKinematics(tree, data, Q_REF)
    held = (data.oMf[tree.getFrameId("tool0")] * pin.SE3(np.eye(3), TOOL_OFFSET)).translation
    xyz = " ".join(f"{x:.17g}" for x in TOOL_OFFSET)
    world = " ".join(f"{x:.17g}" for x in held)
    extra = (
        f'<loop_joint name="tool_hold" type="spherical"><link1 link="tool0" xyz="{xyz}" rpy="0 0 0"/>'
        f'<link2 link="world" xyz="{world}" rpy="0 0 0"/></loop_joint>\n'
    )
    extra += "".join(f'<transmission name="{j}_trans"><joint name="{j}"/></transmission>\n' for j in ACTUATED)
    return load_closed_chain(text.replace("</robot>", extra + "</robot>"), reference_q=Q_REF)


def test_loader_reads_the_appended_closure_and_actuators(closed_ur5):
    """One CONTACT_3D cut between tool0 and the fixed world, LOCAL_WORLD_ALIGNED; three actuators."""
    (cm,) = closed_ur5.constraints
    assert cm.type == pin.ContactType.CONTACT_3D and cm.joint2_id == 0
    assert cm.reference_frame == pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    assert closed_ur5.actuated == ACTUATED
    ws = Workspace.for_chain(closed_ur5)
    assert np.max(np.abs(loop_residual(closed_ur5, ws, Q_REF))) <= 1e-12


def test_ur5_inverse_forward_round_trip(closed_ur5, measured):
    """Consistent (q, v, a) -> inverse dynamics (u, lambda) -> constraintDynamics -> the same a, lambda.

    The UR5's links all carry mass, so M is regular (cond ~ 2e2) and no regularisation is needed;
    the state is made consistent by complete_velocity/complete_acceleration (J v = 0,
    J a + gamma = 0). Tolerance 1e-9 relative to max|a| (~30 rad/s^2) and max|lambda| (~70 N);
    rounding alone is ~1e-14 relative, a wrong sign or frame of lambda would be O(1).
    """
    chain = closed_ur5
    model = chain.model
    ws = Workspace.for_chain(chain)
    idx = chain.v_indices(chain.actuated)
    v = complete_velocity(chain, ws, Q_REF, np.array([0.7, -0.5, 0.9]), idx)
    a = complete_acceleration(chain, ws, Q_REF, v, np.array([1.5, 2.0, -1.2]), idx)
    sol = inverse_dynamics(chain, ws, Q_REF, v, a, idx)
    assert sol.is_valid() and sol.cond < 1e3
    assert np.max(np.abs(sol.lam)) > 1.0  # the closure carries a real force

    data, cms, cds = model.createData(), chain.constraint_list(), chain.create_constraint_datas()
    pin.initConstraintDynamics(model, data, cms, cds)
    tau = selection_matrix(model.nv, idx).T @ sol.u
    ddq = pin.constraintDynamics(model, data, Q_REF, v, tau, cms, cds, pin.ProximalSettings(1e-14, 1e-10, 20))
    measured("ur5_a_rel", np.max(np.abs(ddq - a)) / max(1.0, np.max(np.abs(a))))
    measured("ur5_lambda_rel", np.max(np.abs(data.lambda_c - sol.lam)) / max(1.0, np.max(np.abs(sol.lam))))
    assert np.max(np.abs(ddq - a)) <= 1e-9 * max(1.0, np.max(np.abs(a)))
    assert np.max(np.abs(data.lambda_c - sol.lam)) <= 1e-9 * max(1.0, np.max(np.abs(sol.lam)))
