"""Numbers in input files, read one strict way for every format (URDF, MJCF, SDF, motion and joint-value CSV
tables, loads TOML).

A number in an input file is a plain decimal number: an optional sign, digits with at most one point,
an optional exponent (``0.6``, ``-1.5e-3``, ``.5``, ``3.``). Python's ``float`` takes more, and each of
those has been a wrong model read without a word: ``1_0`` (a Python literal: 10), ``nan``, ``inf``,
``infinity``, digits of other scripts (``١``), and a comma for the point (``0,6``, which urdfdom drops).
:func:`parse_number` and :func:`parse_numbers` refuse them, naming where the value stands; TOML's own
parser takes ``1_0`` (TOML allows it), :func:`toml_underscored_numbers` finds such numbers in the text.
"""

from __future__ import annotations

import math
import re

from pus3sp.errors import InputError

#: A plain decimal number (ASCII digits only): the one syntax of numbers in input files.
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: What a number must look like, for error messages.
PLAIN_NUMBER = "a plain decimal number such as 0.6 or -1.5e-3 (a point, not a comma; no nan, inf or 1_0)"


def plain_number(text: str) -> float | None:
    """The value of ``text`` (surrounding blanks ignored) if it is a finite plain decimal number, else None."""
    token = text.strip()
    if NUMBER.fullmatch(token) is None:
        return None
    x = float(token)
    return x if math.isfinite(x) else None


def not_a_number(text: str) -> str:
    """Why ``text`` is refused as a number, for an error message: ``'x' is not a number (...)``."""
    token = text.strip()
    try:
        x = float(token)
    except ValueError:
        return f"{token!r} is not a number ({PLAIN_NUMBER})"
    if not math.isfinite(x):
        return f"{token!r} is not a finite number ({PLAIN_NUMBER})"
    return f"{token!r} is not {PLAIN_NUMBER}"


def parse_number(text: str, where: str, error: type[InputError] = InputError) -> float:
    """``text`` as a float, or ``error`` naming ``where`` (file, line, element or column) and the value.

    Raises:
        error: ``text`` is not a finite plain decimal number (module docstring).
    """
    x = plain_number(text)
    if x is None:
        raise error(f"{where}: {not_a_number(text)}")
    return x


def parse_numbers(
    text: str, where: str, counts: tuple[int, ...] | None = None, error: type[InputError] = InputError
) -> tuple[float, ...]:
    """The blank-separated numbers of ``text``; ``counts``, if given, the numbers of values allowed.

    Raises:
        error: a value that is not a finite plain decimal number, or a count not in ``counts``.
    """
    tokens = text.split()
    values = [plain_number(t) for t in tokens]
    if not tokens or any(v is None for v in values):
        raise error(f"{where}: {text!r} is not a list of numbers, each {PLAIN_NUMBER}")
    if counts is not None and len(tokens) not in counts:
        want = " or ".join(str(c) for c in counts)
        raise error(f"{where}: {text!r} has {len(tokens)} numbers, expected {want}")
    return tuple(float(v) for v in values if v is not None)


_TOML_STRING = re.compile(r'"(?:[^"\\]|\\.)*"|\'[^\']*\'')
_TOML_NUMBER = re.compile(r"(?<![\w.])[+-]?[0-9][0-9_]*(?:\.[0-9_]+)?(?:[eE][+-]?[0-9_]+)?")


def toml_underscored_numbers(text: str) -> list[tuple[int, str]]:
    """(line, number) of every number written with an underscore (``1_0``) among the values of a TOML text
    (keys, strings and comments are not looked at)."""
    out = []
    for line, raw in enumerate(text.splitlines(), start=1):
        body = _TOML_STRING.sub('""', raw).split("#", 1)[0]
        values = body.split("=", 1)[1] if "=" in body else body  # a key's digits follow a letter or _: no match
        out += [(line, m.group(0)) for m in _TOML_NUMBER.finditer(values) if "_" in m.group(0)]
    return out
