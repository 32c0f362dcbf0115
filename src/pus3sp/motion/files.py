"""Motion tables read from CSV files, and the derivatives a spline gives them.

One reader for every motion file of the package (joint-space motions of ``pus3sp closed-chain``,
platform motions of ``pus3sp inverse-dynamics --motion``): :func:`read_motion_table` checks the
whole file before any number is used and names what is wrong (the file; the line, column and value
of a bad cell; the missing columns and the valid ones).

:func:`spline_derivatives` supplies first and second time derivatives of a sampled column with
scipy's interpolating B-spline of degree 5 (``scipy.interpolate.make_interp_spline(t, y, k=5)``),
whose default end conditions for an odd degree are "not-a-knot": the knots are the sample times
without the two nearest each end, so no derivative is imposed at the ends. Its error estimate is the
largest difference between the derivatives of the degree-5 and the degree-3 interpolating splines
(same samples, same end conditions): both converge to the true derivative, the cubic more slowly,
so the difference bounds the quintic's error from above wherever the motion is resolved by the
sampling.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from pus3sp.errors import InputError, MotionError

TIME_COLUMN = "t_s"
SPLINE_DEGREE = 5
#: Fewest samples the degree-5 spline (and its degree-3 error estimate) accepts.
MIN_SPLINE_SAMPLES = SPLINE_DEGREE + 1


def read_motion_table(
    path: str | Path,
    required: Sequence[str],
    optional: Sequence[str] = (),
    *,
    allow_extra: bool = False,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Read a CSV motion table with a header row, a ``t_s`` column and the named columns.

    Args:
        path: the CSV file (UTF-8, comma-separated, one header row; blank lines are skipped).
        required: columns that must be present besides ``t_s``.
        optional: columns that may be present.
        allow_extra: accept (and ignore) columns that are neither required nor optional; by default
            they are an error, so a misspelt optional column is not silently dropped.

    Returns:
        ``(t, columns)``: the times, shape (N,) [s], strictly increasing, and a dict from each
        required column and each optional column present to its values, shape (N,).

    Raises:
        InputError: the file cannot be read or is not UTF-8 (naming the file).
        MotionError: no header, a required column missing (naming the missing ones and listing the
            valid ones), an unknown or repeated column, a row with the wrong number of cells, a cell
            that is not a finite number (naming its line in the file, its column and the value), no
            data rows, or times not strictly increasing (naming the line).
    """
    path = Path(path)
    name = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read motion file {name!r}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"motion file {name!r} is not UTF-8 text (byte {exc.start}: {raw[exc.start : exc.start + 1]!r})"
        ) from None

    rows = [
        (line, row) for line, row in enumerate(csv.reader(io.StringIO(text)), start=1) if any(c.strip() for c in row)
    ]
    if not rows:
        raise MotionError(f"motion file {name!r} is empty: expected a header row with {TIME_COLUMN!r}")
    header_line, header_cells = rows[0]
    header = [c.strip() for c in header_cells]
    valid = [TIME_COLUMN, *required, *optional]
    _check_header(name, header_line, header, valid, required, allow_extra)
    data = rows[1:]
    if not data:
        raise MotionError(f"motion file {name!r} has a header but no data rows")

    values = np.empty((len(data), len(header)))
    for k, (line, row) in enumerate(data):
        if len(row) != len(header):
            raise MotionError(
                f"motion file {name!r}, line {line}: {len(row)} cells, but the header (line {header_line}) "
                f"has {len(header)} columns"
            )
        for j, cell in enumerate(row):
            values[k, j] = _finite(name, line, header[j], cell)

    col = {h: values[:, j] for j, h in enumerate(header)}
    t = col[TIME_COLUMN]
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0)) + 1
        raise MotionError(
            f"motion file {name!r}, line {data[k][0]}: {TIME_COLUMN} = {float(t[k])!r} does not exceed the previous "
            f"time {float(t[k - 1])!r} (line {data[k - 1][0]}): times must be strictly increasing"
        )
    wanted = [*required, *(c for c in optional if c in col)]
    return t.copy(), {c: col[c].copy() for c in wanted}


def _check_header(
    name: str, line: int, header: list[str], valid: list[str], required: Sequence[str], allow_extra: bool
) -> None:
    seen: set[str] = set()
    for h in header:
        if h in seen:
            raise MotionError(f"motion file {name!r}, line {line}: column {h!r} appears twice in the header")
        seen.add(h)
    if all(_is_number(h) for h in header):
        raise MotionError(
            f"motion file {name!r}, line {line}: no header row (the first row holds numbers); "
            f"expected column names, valid ones: {valid}"
        )
    missing = [c for c in (TIME_COLUMN, *required) if c not in seen]
    if missing:
        raise MotionError(f"motion file {name!r}: missing column(s) {missing}; valid columns: {valid}")
    if not allow_extra:
        unknown = [h for h in header if h not in valid]
        if unknown:
            raise MotionError(f"motion file {name!r}: unknown column(s) {unknown}; valid columns: {valid}")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _finite(name: str, line: int, column: str, cell: str) -> float:
    try:
        x = float(cell)
    except ValueError:
        raise MotionError(f"motion file {name!r}, line {line}, column {column!r}: {cell!r} is not a number") from None
    if not math.isfinite(x):
        raise MotionError(f"motion file {name!r}, line {line}, column {column!r}: {cell!r} is not a finite number")
    return x


class DerivativeErrors(NamedTuple):
    """Estimated errors of spline derivatives: the largest |d(k=5) - d(k=3)| over the samples, per column
    of y (shape ``y.shape[1:]``), for the first (``velocity``) and second (``acceleration``) derivative,
    in y's units per second and per second squared."""

    velocity: np.ndarray
    acceleration: np.ndarray


def spline_derivatives(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, DerivativeErrors]:
    """First and second time derivatives of samples y(t) from a quintic interpolating spline.

    Args:
        t: sample times [s], shape (N,), strictly increasing, N >= 6.
        y: samples, shape (N,) or (N, m).

    Returns:
        ``(dy, ddy, errors)``: the derivatives of ``make_interp_spline(t, y, k=5)`` at the samples
        (shapes as y), and :class:`DerivativeErrors` (the module docstring says how it is computed).

    Raises:
        MotionError: fewer than 6 samples, or t not strictly increasing.
    """
    from scipy.interpolate import make_interp_spline

    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or y.shape[:1] != t.shape:
        raise MotionError(f"spline_derivatives: t has shape {t.shape} and y {y.shape}; expected (N,) and (N, ...)")
    if t.size < MIN_SPLINE_SAMPLES:
        raise MotionError(
            f"{t.size} samples are too few for the degree-{SPLINE_DEGREE} spline that supplies the missing "
            f"derivatives: give at least {MIN_SPLINE_SAMPLES}, or the derivative columns themselves"
        )
    if np.any(np.diff(t) <= 0.0):
        raise MotionError("spline_derivatives: t must be strictly increasing")
    quintic = make_interp_spline(t, y, k=SPLINE_DEGREE)
    cubic = make_interp_spline(t, y, k=3)
    dy, ddy = quintic(t, 1), quintic(t, 2)
    errors = DerivativeErrors(
        velocity=np.max(np.abs(dy - cubic(t, 1)), axis=0),
        acceleration=np.max(np.abs(ddy - cubic(t, 2)), axis=0),
    )
    return dy, ddy, errors
