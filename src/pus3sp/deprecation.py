"""Names that moved: the old import places keep working for one release, with a DeprecationWarning.

A module whose names moved defines ``__getattr__ = moved(__name__, {"OldName": "new.module", ...})``:
reading ``old_module.OldName`` imports ``new.module``, warns once per access and returns the very
object (``is``-identical) that ``new.module.OldName`` is. The target is imported only when a moved
name is read, so a shim never forms an import circle.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable, Mapping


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
