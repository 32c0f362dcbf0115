"""The handlers of the ``pus3sp`` subcommands (:mod:`pus3sp.cli` builds the parser and imports one of
these modules only when its subcommand runs). Handlers return 0 or raise a
:class:`~pus3sp.errors.Pus3spError`; :func:`pus3sp.cli.main` maps errors to exit codes."""
