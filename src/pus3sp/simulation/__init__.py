"""Forward simulation of the 3PUS-S(P) with the force-triggered middle slide (issue 5).

Modules: :mod:`~pus3sp.model.slide_law` (the slide's law and the check of inverse-dynamics
samples against it), :mod:`~pus3sp.simulation.loads` (load profiles and drives),
:mod:`~pus3sp.simulation.integrators` (RK4, Dormand-Prince 5(4)), :mod:`~pus3sp.simulation.forward`
(constraint dynamics, events, projection), :mod:`~pus3sp.simulation.scenarios` (replay, shock),
:mod:`~pus3sp.simulation.report` (CSV, JSON, plots) and :mod:`~pus3sp.simulation.command`
(the ``simulate`` subcommand).
"""
