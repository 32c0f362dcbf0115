"""The paper's case study: prescribed motion, both configurations, forces (paper section 3)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from pus3sp.dynamics.reference import ForceTrajectory, inverse_dynamics_trajectory
from pus3sp.model.mechanism import Mechanism, build_mechanism
from pus3sp.motion.samples import PlatformMotion, case_study_motion
from pus3sp.params import Config


@dataclass(frozen=True)
class CaseStudyResult:
    """The configuration, the model, the prescribed motion and the inverse-dynamics results.

    ``at_switch``: the forces at t_switch under the configuration-1 and the configuration-2 law
    (:func:`forces_at_switch`), or None when not computed (chunks of a long run).
    """

    config: Config
    mechanism: Mechanism
    motion: PlatformMotion
    forces: ForceTrajectory
    at_switch: tuple[ForceTrajectory, ForceTrajectory] | None = None


def run_case_study(config: Config | None = None, *, dt: float | None = None,
                   progress: Callable[[int, int], None] | None = None) -> CaseStudyResult:
    """Inverse dynamics along the case-study motion (configuration 2 from t_switch on).

    Args:
        config: mechanism and case-study parameters (default: the paper's).
        dt: sample spacing [s], overriding ``config.case_study.dt``.
    """
    config = config or Config()
    if dt is not None:
        config = replace(config, case_study=replace(config.case_study, dt=float(dt)))
    cs = config.case_study
    mech = build_mechanism(config.mechanism)
    motion = case_study_motion(cs, mech.params)

    def motion_fn(t: np.ndarray) -> PlatformMotion:
        return case_study_motion(cs, mech.params, t)

    forces = inverse_dynamics_trajectory(mech, motion, motion_fn, progress=progress)
    return with_switch_values(CaseStudyResult(config, mech, motion, forces))


def with_switch_values(result: CaseStudyResult) -> CaseStudyResult:
    """The result with its ``at_switch`` forces computed."""
    return replace(result, at_switch=forces_at_switch(result))


def forces_at_switch(result: CaseStudyResult) -> tuple[ForceTrajectory, ForceTrajectory]:
    """Forces at t_switch under the configuration-1 law (left limit) and the configuration-2 law (right).

    Both are exact values at t_switch (limits where the pose is singular), not neighbouring samples.
    """
    cs, mech = result.config.case_study, result.mechanism
    t = np.array([cs.t_switch])
    sides = []
    for cfg in (1, 2):
        def motion_fn(tt: np.ndarray, cfg: int = cfg) -> PlatformMotion:
            return case_study_motion(cs, mech.params, tt, force_config=cfg)

        sides.append(inverse_dynamics_trajectory(mech, motion_fn(t), motion_fn))
    return sides[0], sides[1]
