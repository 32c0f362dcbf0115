"""``pus3sp mjcf``: a closed chain as MJCF, for MuJoCo (and back into Pinocchio).

Without ``--urdf``: the 3PUS-S(P) of a parameter set in one configuration, through
:func:`mechanism_mjcf`. With ``--urdf FILE``: any closed chain pus3sp can load (a URDF with
``<loop_joint>`` cuts, or an MJCF file), exported as it is.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pus3sp.closedchain.formats import load_closed_chain
from pus3sp.closedchain.formats.mjcf_write import MIN_BODY_INERTIA, MIN_BODY_MASS, JointSpring, chain_to_mjcf
from pus3sp.commands.common import run_config
from pus3sp.errors import InputError
from pus3sp.model.mechanism import SLIDE_JOINT, Mechanism, build_mechanism
from pus3sp.output.atomic import write_text_atomic

CONFIGURATIONS = (1, 2)


def mechanism_mjcf(
    mech: Mechanism,
    configuration: int = 1,
    *,
    min_mass: float = MIN_BODY_MASS,
    min_inertia: float = MIN_BODY_INERTIA,
    timestep: float | None = None,
    solref: tuple[float, float] | None = None,
    solimp: tuple[float, ...] | None = None,
) -> str:
    """The 3PUS-S(P) as MJCF in one configuration.

    * configuration 1: the middle slide locked at d = d0 by ``<equality><joint joint1="slide">``
      (its force is the locking force Fw);
    * configuration 2: the slide free, with the spring F_spring = F_pre + K (d0 - d) as a joint
      spring on it: ``stiffness = K``, ``springref = F_pre / K`` (the slide's joint value is d - d0,
      so MuJoCo's -K (q - springref) is F_pre + K (d0 - d) along +w on the platform). The end stop
      at F_max and the force-triggered switch between the configurations (paper Fig. 2) are not
      expressible in MJCF; ``pus3sp simulate`` has them.

    Actuators: motors on P1..P3 (the control is the driving force Fd_i [N] along +z_O). Other
    arguments: see :func:`pus3sp.closedchain.formats.mjcf_write.chain_to_mjcf`.

    Raises:
        InputError: a configuration other than 1 or 2.
    """
    if configuration not in CONFIGURATIONS:
        raise InputError(f"configuration = {configuration!r}: choose 1 (slide locked) or 2 (slide free, spring)")
    p = mech.params
    locked: tuple[str, ...]
    springs: dict[str, JointSpring]
    if configuration == 1:
        locked, springs, what = (SLIDE_JOINT,), {}, f"slide locked at d0 = {p.d0!r} m"
    else:
        locked, springs = (), {SLIDE_JOINT: JointSpring(p.K, p.F_pre / p.K)}
        what = f"slide free with the spring K = {p.K!r} N/m, F_pre = {p.F_pre!r} N as a joint spring"
    return chain_to_mjcf(
        mech.chain,
        name="pus3sp",
        locked=locked,
        springs=springs,
        min_mass=min_mass,
        min_inertia=min_inertia,
        timestep=timestep,
        solref=solref,
        solimp=solimp,
        comment=f"The 3PUS-S(P) in configuration {configuration}: {what}; motors on P1..P3 (control = Fd_i [N]).",
    )


def run_mjcf_command(args: argparse.Namespace) -> int:
    if args.urdf is not None:
        if args.configuration is not None:
            raise InputError(
                "--configuration applies to the 3PUS-S(P) built from --config; a --urdf chain is exported as it is"
            )
        chain = load_closed_chain(Path(args.urdf), loops=getattr(args, "loops", None))
        text = chain_to_mjcf(
            chain, min_mass=args.min_mass, min_inertia=args.min_inertia, base=getattr(args, "base", "fixed")
        )
    else:
        if getattr(args, "base", "fixed") != "fixed":
            raise InputError("--base free applies to a chain given by --urdf; the 3PUS-S(P) is exported on its base")
        mech = build_mechanism(run_config(args.config).mechanism)
        text = mechanism_mjcf(mech, args.configuration or 1, min_mass=args.min_mass, min_inertia=args.min_inertia)
    if args.output == "-":
        sys.stdout.write(text)
    else:
        print(f"wrote {write_text_atomic(Path(args.output), text)}")
    return 0
