"""The package's one error tree: every exception pus3sp raises on purpose derives from Pus3spError.

The source is read as Python syntax (``ast``): each ``raise Name(...)`` must name a class of
``pus3sp.errors``, and no module but ``errors.py`` defines an exception class. The built-in ones
left are those a Python protocol asks for, listed in ``PROTOCOL`` with the reason, and
``AssertionError("unreachable")`` after a call that always raises.
"""

from __future__ import annotations

import ast
import builtins
from pathlib import Path

import pytest

import pus3sp.errors as errors

SRC = Path(__file__).resolve().parents[1] / "src" / "pus3sp"
PROTOCOL = {
    ("__init__.py", "AttributeError"): "a module __getattr__ for an unknown name",
    ("viewer/__init__.py", "AttributeError"): "a module __getattr__ for an unknown name",
    ("deprecation.py", "AttributeError"): "the moved-names module __getattr__ for an unknown name",
    ("interrupts.py", "KeyboardInterrupt"): "the signal handler (SIGTERM as Ctrl-C; cli.main maps it to exit 130) "
    "and a recorded Ctrl-C/SIGTERM re-raised at an output folder's swap",
    ("dynamics/_kernel.py", "ImportError"): "PUS3SP_NUMBA=0 takes the numba-missing branch; caught there",
    ("output/atomic.py", "OSError"): "the renameat2 wrapper fails as os.rename would; OutputFolder names the folder",
    ("closedchain/systems.py", "KeyError"): "a Mapping's __getitem__ (the joints' cut-force maps) for a joint it lacks",
}
BUILTIN_EXCEPTIONS = {
    n
    for n in dir(builtins)
    if isinstance(getattr(builtins, n), type) and issubclass(getattr(builtins, n), BaseException)
}


def _modules() -> list[tuple[str, ast.Module]]:
    return [(str(p.relative_to(SRC)), ast.parse(p.read_text(encoding="utf-8"))) for p in sorted(SRC.rglob("*.py"))]


def _raised_names(tree: ast.Module) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise) and node.exc is not None:
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(exc, ast.Name):
                found.append((node.lineno, exc.id))
    return found


def test_every_raised_builtin_exception_is_one_a_python_protocol_asks_for():
    offenders = [
        f"{rel}:{line} raises {name}"
        for rel, tree in _modules()
        for line, name in _raised_names(tree)
        if name in BUILTIN_EXCEPTIONS and (rel, name) not in PROTOCOL and name != "AssertionError"
    ]
    assert offenders == []


def test_every_raised_class_of_the_package_derives_from_pus3sp_error():
    tree_classes = {n for n, c in vars(errors).items() if isinstance(c, type) and issubclass(c, BaseException)}
    for name in tree_classes:
        assert issubclass(getattr(errors, name), errors.Pus3spError), name


def test_no_module_but_errors_defines_an_exception_class():
    defined = []
    for rel, tree in _modules():
        if rel == "errors.py":
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                bases = {b.id for b in node.bases if isinstance(b, ast.Name)} | {
                    b.attr for b in node.bases if isinstance(b, ast.Attribute)
                }
                if bases & (BUILTIN_EXCEPTIONS | {"Pus3spError"}) or any(b.endswith("Error") for b in bases):
                    defined.append(f"{rel}:{node.lineno} class {node.name}")
    assert defined == []


@pytest.mark.parametrize(
    ("cls", "code"),
    [
        (errors.InputError, 2),
        (errors.OutputError, 3),
        (errors.SimulationError, 1),
        (errors.StartStateError, 2),
        (errors.SingularityError, 2),
    ],
)
def test_each_cause_has_its_documented_exit_code(cls, code):
    assert errors.exit_code(cls("x")) == code


def test_input_errors_stay_value_errors_for_callers_that_catch_those():
    assert issubclass(errors.InputError, ValueError)
    assert issubclass(errors.OutputError, OSError)
