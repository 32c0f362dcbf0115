"""Batched 3-vector helpers.

``np.cross`` handles arbitrary axes through ``moveaxis`` and costs ~15 us per call on small batches;
the batched engine calls it tens of times per evaluation, so this plain version (last axis only) is
used instead: same result, about a third of the cost.
"""

from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b along the last axis (length 3), broadcasting the others."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)
