"""Forward simulation of the 3PUS-S(P) with the force-triggered middle slide.

Modules: :mod:`~pus3sp.simulation.loads` (load profiles and drives),
:mod:`~pus3sp.simulation.integrators` (RK4, Dormand-Prince 5(4)), :mod:`~pus3sp.simulation.forward`
(constraint dynamics, events, projection), :mod:`~pus3sp.simulation.scenarios` (replay, shock) and
:mod:`~pus3sp.simulation.report` (its tables and event list). The slide's law is
:mod:`pus3sp.model.slide_law`; the ``simulate`` command is :mod:`pus3sp.commands.simulate`.

Any closed chain: :mod:`~pus3sp.simulation.closed_chain` (the constrained dynamics on the closed-chain engine,
RK4 with the loop drift projected away, forces interpolated between samples and the deviation they allow),
used by ``simulate --replay`` (:mod:`pus3sp.commands.replay`).
"""
