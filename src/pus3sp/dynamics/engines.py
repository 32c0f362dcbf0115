"""The two inverse-dynamics engines behind one entry point.

``reference`` (:mod:`pus3sp.dynamics.reference`): the generic closed-chain path on Pinocchio, sample
by sample; rods may carry mass. ``fast`` (:mod:`pus3sp.dynamics.batched`): the platform's
Newton-Euler equations batched over samples with numpy; exact for massless rods and middle-leg
links (the paper's model). Both take the same arguments, use the same tolerances and return the
same :class:`~pus3sp.dynamics.results.ForceTrajectory` (its ``engine`` says which made it).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np

from pus3sp.dynamics.results import ForceTrajectory
from pus3sp.errors import InputError
from pus3sp.model.mechanism import Mechanism
from pus3sp.motion.laws import MotionLaw
from pus3sp.motion.samples import PlatformMotion
from pus3sp.tolerances import DEFAULT_TOLERANCES, Tolerances

#: Engine name -> the module that implements it (imported when first used: the batched engine loads numba).
ENGINES: dict[str, str] = {"reference": "pus3sp.dynamics.reference", "fast": "pus3sp.dynamics.batched"}


def inverse_dynamics(
    mech: Mechanism,
    motion: MotionLaw | PlatformMotion,
    t: np.ndarray | None = None,
    *,
    engine: str = "reference",
    tol: Tolerances = DEFAULT_TOLERANCES,
    progress: Callable[[int, int], None] | None = None,
    backend: str | None = None,
) -> ForceTrajectory:
    """Forces along a motion (a :class:`MotionLaw`, sampled at ``t`` or its own times, or samples)
    by the engine ``"reference"`` or ``"fast"``; see :func:`pus3sp.dynamics.reference.inverse_dynamics`.
    ``backend``: the fast engine's arithmetic, ``"numba"`` or ``"numpy"`` (None: numba where installed;
    see :func:`pus3sp.dynamics.batched.backend_for`); the reference engine has none.

    Raises:
        InputError: an unknown engine, ``fast`` with rods of mass, a backend for the reference engine;
            and the engines' own errors.
    """
    if engine not in ENGINES:
        raise InputError(f"engine = {engine!r}: choose one of {sorted(ENGINES)}")
    run: Callable[..., ForceTrajectory] = importlib.import_module(ENGINES[engine]).inverse_dynamics
    if engine == "fast":
        return run(mech, motion, t, tol=tol, progress=progress, backend=backend)
    if backend is not None:
        raise InputError(f"backend = {backend!r}: only the fast engine has backends (numba, numpy)")
    return run(mech, motion, t, tol=tol, progress=progress)
