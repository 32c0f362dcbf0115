"""The package version, in a module of its own: ``pus3sp --version`` reads it without importing
``importlib.metadata`` (50 ms). pyproject.toml reads it from here too (``[tool.setuptools.dynamic]``)."""

__version__ = "0.2.0"
