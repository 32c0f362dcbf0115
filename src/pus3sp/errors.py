"""The package's one error tree.

Every exception pus3sp raises on purpose derives from :class:`Pus3spError`; the subclasses say what
went wrong, by cause. Where callers may rely on a built-in type, it is a second base (an
:class:`InputError` is a ``ValueError``, an :class:`OutputError` an ``OSError``).

=========================  ==========================================================  =========
class                      cause                                                       exit code
=========================  ==========================================================  =========
``InputError``             a value, option, configuration or input file is not valid   2
``ParameterError``         a mechanism or case-study parameter, or a TOML file         2
``ModelError``             a URDF/MJCF file or the model built from it                 2
``MotionError``            a prescribed motion (shapes, values, sampling)              2
``UnreachablePoseError``   a leg cannot reach its attachment point                     2
``ClosureError``           the loop closure cannot be met                              2
``SingularityError``       a singular sample cannot be resolved                        2
``OutputError``            an output folder or file cannot be written                  3
``SimulationError``        a forward simulation cannot start or continue               1
``StartStateError``        the start state of a simulation is not valid                2
``ServerError``            the meshcat viewer's server failed                          1
=========================  ==========================================================  =========

The exit codes are applied in one place, :func:`pus3sp.cli.main`, from :data:`EXIT_CODES`.
"""

from __future__ import annotations


class Pus3spError(Exception):
    """Base class of every error pus3sp raises on purpose."""


class InputError(Pus3spError, ValueError):
    """A value, an option, a configuration or an input file is not valid (the message names it)."""


class ParameterError(InputError):
    """A parameter value or a configuration file is not valid."""


class ModelError(InputError):
    """A model file (URDF, MJCF), a closure or an actuator declared in it, or a name looked up in the
    model, is not valid."""


URDFError = ModelError  # the name used by the URDF reader and loader


class MotionError(InputError):
    """A prescribed motion is malformed (shapes, non-finite values, non-physical slide length, sampling)."""


class UnreachablePoseError(MotionError):
    """A leg cannot reach its platform attachment point A_i."""

    def __init__(self, leg: int, t: float, margin: float, sample: int) -> None:
        self.leg, self.t, self.margin, self.sample = leg, t, margin, sample
        super().__init__(
            f"leg {leg} cannot reach A_{leg} at t = {t!r} s (sample {sample}): the horizontal distance "
            f"from B_{leg} to A_{leg} exceeds the rod length l1 by {margin:.6g} m"
        )


class ClosureError(InputError, RuntimeError):
    """The loop closure could not be satisfied (no assembly, or Newton did not converge)."""


class UndeterminedError(ClosureError):
    """The prescribed joints do not determine the state: the dependent joints' loop Jacobian has a null
    space (too few prescribed joints, or free motions such as a rod spinning between two balls)."""


class SingularityError(Pus3spError, RuntimeError):
    """A singular sample cannot be resolved (e.g. no motion law to take its continuous limit)."""


class OutputError(Pus3spError, OSError):
    """An output folder or file cannot be written (the message names the path)."""


class SimulationError(Pus3spError, RuntimeError):
    """A forward simulation cannot start or continue (too many events, no closure, divergence)."""


class StartStateError(SimulationError, ValueError):
    """The start state is not on the constraint manifold or is inconsistent with the joint law."""


class ServerError(Pus3spError, RuntimeError):
    """The meshcat server could not be started or stopped cleanly."""


#: Exit codes of the ``pus3sp`` command, first match wins (subclasses before their bases).
EXIT_CODES: tuple[tuple[type[BaseException], int], ...] = (
    (OutputError, 3),
    (StartStateError, 2),
    (InputError, 2),
    (SingularityError, 2),
    (SimulationError, 1),
    (Pus3spError, 1),
)
EXIT_INTERRUPTED = 130


def exit_code(exc: BaseException) -> int:
    """The ``pus3sp`` exit code of an error (1 for anything not in :data:`EXIT_CODES`)."""
    for cls, code in EXIT_CODES:
        if isinstance(exc, cls):
            return code
    return 1
