"""Module attributes served from elsewhere: names that moved, and a package's names loaded on first use.

Names that moved: the old import places keep working for one release, with a DeprecationWarning.

A module whose names moved defines ``__getattr__ = moved(__name__, {"OldName": "new.module", ...})``:
reading ``old_module.OldName`` imports ``new.module``, warns once per access and returns the very
object (``is``-identical) that ``new.module.OldName`` is. The target is imported only when a moved
name is read, so a shim never forms an import circle.

A package whose public names load on first use defines ``__getattr__, __dir__ = lazy(__name__, EXPORTS,
globals(), __all__)``: reading ``package.Name`` imports its module (``EXPORTS``: name -> submodule) then,
and keeps the object in the package's namespace.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any


def moved(
    old_module: str, targets: Mapping[str, str], renamed: Mapping[str, str] | None = None
) -> Callable[[str], object]:
    """A module ``__getattr__`` that serves the names in ``targets`` (name -> new module) from their new home.

    Args:
        old_module: the shim's ``__name__``.
        targets: old name -> the module that now holds it.
        renamed: old name -> its new name, where the name changed too.
    """
    renamed = dict(renamed or {})

    def __getattr__(name: str) -> object:
        if name not in targets:
            raise AttributeError(f"module {old_module!r} has no attribute {name!r}")
        new_name = renamed.get(name, name)
        warnings.warn(
            f"{old_module}.{name} moved to {targets[name]}.{new_name}; the old name is removed in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module(targets[name]), new_name)

    return __getattr__


def lazy(
    package: str, exports: Mapping[str, str], namespace: dict[str, Any], public: Sequence[str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package's ``__getattr__`` and ``__dir__``: each name of ``exports`` (name -> submodule of ``package``)
    is imported on first use and kept in ``namespace`` (the package's ``globals()``); ``dir()`` lists
    ``public`` (its ``__all__``), not the package's own helpers."""

    def __getattr__(name: str) -> Any:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{exports[name]}"), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(public)

    return __getattr__, __dir__
