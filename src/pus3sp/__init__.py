"""pus3sp: closed-chain inverse dynamics of the 3PUS-S(P) spherical metamorphic parallel mechanism.

The public API, importable from ``pus3sp`` itself (loaded on first use, so ``import pus3sp`` is
light)::

    import pus3sp

    mech = pus3sp.build_mechanism(pus3sp.MechanismParams(m=3.0))
    law = pus3sp.CaseStudyLaw(pus3sp.CaseStudy(), mech.params)
    forces = pus3sp.inverse_dynamics(mech, law)            # engine="reference" or "fast"
    forces.Fd, forces.F4_Q, forces.singularities, forces.is_valid()

Parameters: :class:`MechanismParams`, :class:`CaseStudy`, :class:`RunConfig`, :func:`load_config`.
Model: :func:`build_mechanism`, :class:`Mechanism`, :class:`SlideLaw`, :class:`Regime`.
Motion: :class:`MotionLaw`, :class:`CaseStudyLaw`, :class:`FunctionLaw`, :class:`PlatformMotion`.
Dynamics: :func:`inverse_dynamics` (both engines), :class:`ForceTrajectory`, :class:`SingularInstant`,
:class:`SingularKind`, :class:`Tolerances`. Studies: :func:`run_case_study`, :class:`CaseStudyResult`;
design studies on Dask (docs/sweeps.md): :class:`SweepSpec`, :func:`run_sweep`, :func:`read_sweep`,
:func:`optimize_design`.
The generic closed-chain library (docs/closedchain.md): :func:`load_closed_chain`, :class:`ClosedChain`,
:class:`JointMotion`, :func:`complete_states`, :func:`trajectory_inverse_dynamics`, :class:`ChainForces`,
:class:`ChainStates`, :class:`ChainSingularity`, :func:`constraint_models`; motion files:
:func:`read_motion_table`, :func:`spline_derivatives`; generated mechanisms (:mod:`pus3sp.library`):
:class:`FourBarParams`, :class:`FiveBarParams`, :class:`DeltaParams`, :func:`build_fourbar`,
:func:`build_fivebar`, :func:`build_delta`; MJCF (MuJoCo) out and in: :func:`chain_to_mjcf`,
:func:`load_closed_chain_mjcf`.
Errors: :class:`Pus3spError` and its subclasses (:mod:`pus3sp.errors`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pus3sp._version import __version__
from pus3sp.deprecation import lazy

_EXPORTS = {
    "MechanismParams": "params",
    "CaseStudy": "params",
    "RunConfig": "params",
    "load_config": "params",
    "Mechanism": "model.mechanism",
    "build_mechanism": "model.mechanism",
    "SlideLaw": "model.slide_law",
    "Regime": "model.slide_law",
    "MotionLaw": "motion.laws",
    "CaseStudyLaw": "motion.laws",
    "FunctionLaw": "motion.laws",
    "PlatformMotion": "motion.samples",
    "inverse_dynamics": "dynamics.engines",
    "ENGINES": "dynamics.engines",
    "ForceTrajectory": "dynamics.results",
    "SingularInstant": "dynamics.results",
    "SingularKind": "closedchain.singular",
    "ClosureMeasure": "dynamics.results",
    "Tolerances": "tolerances",
    "DEFAULT_TOLERANCES": "tolerances",
    "run_case_study": "studies.case_study",
    "CaseStudyResult": "studies.case_study",
    "SweepSpec": "studies.sweep",
    "run_sweep": "output.sweep_dataset",
    "read_sweep": "output.sweep_dataset",
    "optimize_design": "studies.design",
    "load_closed_chain": "closedchain.formats",
    "ClosedChain": "closedchain.chain",
    "chain_to_mjcf": "closedchain.formats.mjcf_write",
    "load_closed_chain_mjcf": "closedchain.formats.mjcf_read",
    "constraint_models": "closedchain.chain",
    "JointMotion": "closedchain.motion",
    "ChainStates": "closedchain.states",
    "complete_states": "closedchain.states",
    "trajectory_inverse_dynamics": "closedchain.forces",
    "ChainForces": "closedchain.forces",
    "ChainSingularity": "closedchain.singular",
    "read_motion_table": "closedchain.motion",
    "spline_derivatives": "closedchain.motion",
    "FourBarParams": "library.planar",
    "FiveBarParams": "library.planar",
    "DeltaParams": "library.delta",
    "build_fourbar": "library.planar",
    "build_fivebar": "library.planar",
    "build_delta": "library.delta",
    "Pus3spError": "errors",
    "InputError": "errors",
    "ParameterError": "errors",
    "ModelError": "errors",
    "MotionError": "errors",
    "UnreachablePoseError": "errors",
    "ClosureError": "errors",
    "SingularityError": "errors",
    "OutputError": "errors",
    "SimulationError": "errors",
    "StartStateError": "errors",
    "ServerError": "errors",
}

__all__ = ["__version__", *sorted(_EXPORTS)]

if TYPE_CHECKING:  # for type checkers and IDEs; at run time the names load lazily
    from pus3sp.closedchain.chain import ClosedChain, constraint_models
    from pus3sp.closedchain.forces import ChainForces, trajectory_inverse_dynamics
    from pus3sp.closedchain.formats import load_closed_chain
    from pus3sp.closedchain.formats.mjcf_read import load_closed_chain_mjcf
    from pus3sp.closedchain.formats.mjcf_write import chain_to_mjcf
    from pus3sp.closedchain.motion import JointMotion, read_motion_table, spline_derivatives
    from pus3sp.closedchain.singular import ChainSingularity, SingularKind
    from pus3sp.closedchain.states import ChainStates, complete_states
    from pus3sp.dynamics.engines import ENGINES, inverse_dynamics
    from pus3sp.dynamics.results import ClosureMeasure, ForceTrajectory, SingularInstant
    from pus3sp.errors import (
        ClosureError,
        InputError,
        ModelError,
        MotionError,
        OutputError,
        ParameterError,
        Pus3spError,
        ServerError,
        SimulationError,
        SingularityError,
        StartStateError,
        UnreachablePoseError,
    )
    from pus3sp.library.delta import DeltaParams, build_delta
    from pus3sp.library.planar import FiveBarParams, FourBarParams, build_fivebar, build_fourbar
    from pus3sp.model.mechanism import Mechanism, build_mechanism
    from pus3sp.model.slide_law import Regime, SlideLaw
    from pus3sp.motion.laws import CaseStudyLaw, FunctionLaw, MotionLaw
    from pus3sp.motion.samples import PlatformMotion
    from pus3sp.output.sweep_dataset import read_sweep, run_sweep
    from pus3sp.params import CaseStudy, MechanismParams, RunConfig, load_config
    from pus3sp.studies.case_study import CaseStudyResult, run_case_study
    from pus3sp.studies.design import optimize_design
    from pus3sp.studies.sweep import SweepSpec
    from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances


__getattr__, __dir__ = lazy(__name__, _EXPORTS, globals(), __all__)
