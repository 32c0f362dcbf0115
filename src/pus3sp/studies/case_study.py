"""The paper's case study: prescribed motion, both configurations, forces (paper section 3)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from pus3sp.dynamics.engines import inverse_dynamics
from pus3sp.dynamics.results import ForceTrajectory
from pus3sp.model.mechanism import Mechanism, build_mechanism
from pus3sp.motion.laws import CaseStudyLaw
from pus3sp.motion.samples import PlatformMotion
from pus3sp.params import RunConfig


@dataclass(frozen=True)
class CaseStudyResult:
    """The configuration, the model, the prescribed motion (samples) and the inverse-dynamics results.

    ``at_switch``: the forces at t_switch under the configuration-1 and the configuration-2 law
    (:func:`forces_at_switch`), or None when not computed (chunks of a long run).
    """

    config: RunConfig
    mechanism: Mechanism
    motion: PlatformMotion
    forces: ForceTrajectory
    at_switch: tuple[ForceTrajectory, ForceTrajectory] | None = None

    @property
    def law(self) -> CaseStudyLaw:
        """The motion law the samples come from."""
        return CaseStudyLaw(self.config.case_study, self.config.mechanism)


def run_case_study(
    config: RunConfig | None = None,
    *,
    dt: float | None = None,
    engine: str = "reference",
    progress: Callable[[int, int], None] | None = None,
) -> CaseStudyResult:
    """Inverse dynamics along the case-study motion (configuration 2 from t_switch on).

    Args:
        config: mechanism and case-study parameters (default: the paper's).
        dt: sample spacing [s], overriding ``config.case_study.dt``.
        engine: ``"reference"`` or ``"fast"`` (:mod:`pus3sp.dynamics.engines`).
    """
    config = config or RunConfig()
    if dt is not None:
        config = replace(config, case_study=replace(config.case_study, dt=float(dt)))
    mech = build_mechanism(config.mechanism)
    law = CaseStudyLaw(config.case_study, mech.params)
    motion = law.sample()
    forces = inverse_dynamics(mech, law, motion.t, engine=engine, progress=progress)
    return with_switch_values(CaseStudyResult(config, mech, motion, forces))


def with_switch_values(result: CaseStudyResult) -> CaseStudyResult:
    """The result with its ``at_switch`` forces computed (by the engine that made the result)."""
    return replace(result, at_switch=forces_at_switch(result))


def forces_at_switch(result: CaseStudyResult) -> tuple[ForceTrajectory, ForceTrajectory]:
    """Forces at t_switch under the configuration-1 law (left limit) and the configuration-2 law (right).

    Both are exact values at t_switch (limits where the pose is singular), not neighbouring samples. The
    fast engine computes these single samples with numpy (compiling or loading numba never pays for one).
    """
    t = np.array([result.config.case_study.t_switch])
    engine = result.forces.engine
    backend = "numpy" if engine == "fast" else None
    left, right = (
        inverse_dynamics(result.mechanism, result.law.with_config(cfg), t, engine=engine, backend=backend)
        for cfg in (1, 2)
    )
    return left, right
