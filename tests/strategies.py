"""Hypothesis strategies for particle configurations (bounded, no subnormals)."""
from __future__ import annotations

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

coordinate = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)
height = st.floats(0.02, 3.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)

MIN_SEPARATION = 1e-3


def min_separation(p: np.ndarray) -> float:
    if len(p) < 2:
        return np.inf
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    d[np.diag_indices(len(p))] = np.inf
    return float(d.min())


@st.composite
def configurations(draw, min_n: int = 1, max_n: int = 20):
    """(N, 3) positions above the wall (z > 0.02), pairwise separated by >= 1e-3."""
    n = draw(st.integers(min_n, max_n))
    xy = draw(hnp.arrays(np.float64, (n, 2), elements=coordinate))
    z = draw(hnp.arrays(np.float64, (n, 1), elements=height))
    p = np.ascontiguousarray(np.hstack([xy, z]))
    assume(min_separation(p) >= MIN_SEPARATION)
    return p


def conditioning_tolerance(p: np.ndarray, wall: bool) -> np.ndarray:
    """Per-particle absolute tolerance: a few hundred eps times the sum of |terms|.

    Every term of the x-column is bounded by ~2/r (Oseen) or ~20/R (image,
    using h <= R_3 <= R), so rounding in either implementation stays below
    eps * scale * sum over b of those bounds.
    """
    n = len(p)
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=-1)
    d[np.diag_indices(n)] = np.inf
    bound = (2.0 / d).sum(axis=1)
    if wall:
        img = p.copy()
        img[:, 2] *= -1.0
        R = np.linalg.norm(p[:, None, :] - img[None, :, :], axis=-1)
        bound += (20.0 / R).sum(axis=1)
    return 200.0 * np.finfo(float).eps * (5.0 / (32.0 * n)) * bound
