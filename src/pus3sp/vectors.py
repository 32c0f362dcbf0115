"""Batched 3-vector helpers.

Two layouts. :func:`cross` takes vectors along the last axis (shape (..., 3)), as the public arrays
of the package hold them. The batched engine computes in the *component-major* layout instead:
a vector of every sample is an array of shape (3, N) (or (3, ..., N)) whose rows are the x, y and z
components, each contiguous, so that every operation is one contiguous ufunc call over the samples
(:func:`cross_c`, :func:`dot_c`). ``np.cross`` handles arbitrary axes through ``moveaxis`` and
``np.stack`` copies once more; both cost more than the arithmetic on small batches.
"""

from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b along the last axis (length 3), broadcasting the others."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def cross_c(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for component-major vectors (the first axis of length 3), broadcasting the others."""
    a0, a1, a2 = a[0], a[1], a[2]
    b0, b1, b2 = b[0], b[1], b[2]
    out = np.empty((3, *np.broadcast_shapes(a0.shape, b0.shape)))
    np.subtract(a1 * b2, a2 * b1, out=out[0])
    np.subtract(a2 * b0, a0 * b2, out=out[1])
    np.subtract(a0 * b1, a1 * b0, out=out[2])
    return out


def dot_c(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a . b for component-major vectors (the first axis of length 3), broadcasting the others."""
    out = a[0] * b[0]
    out += a[1] * b[1]
    out += a[2] * b[2]
    return out
