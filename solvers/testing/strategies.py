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


def sphere_tolerance(p: np.ndarray, a: float, wall: bool) -> np.ndarray:
    """conditioning_tolerance for spheres of radius a: each RPY term is bounded by ~2/max(r, a) (the overlap
    form by 2/a), each finite-size wall term by ~30 a^2/R^3 + 40 a^4/R^5 beside Blake's 20/R; heights below
    a count as a (the lift)."""
    n = len(p)
    q = p.copy()
    if wall:
        q[:, 2] = np.maximum(q[:, 2], a)
    d = np.linalg.norm(q[:, None, :] - q[None, :, :], axis=-1)
    d[np.diag_indices(n)] = np.inf
    bound = (2.0 / np.maximum(d, a)).sum(axis=1) + 2.0 / a
    if wall:
        img = q.copy()
        img[:, 2] *= -1.0
        R = np.linalg.norm(q[:, None, :] - img[None, :, :], axis=-1)
        bound += (20.0 / R + 30.0 * a**2 / R**3 + 40.0 * a**4 / R**5).sum(axis=1)
    return 200.0 * np.finfo(float).eps * (5.0 / (32.0 * n)) * bound


@st.composite
def sphere_configurations(draw, min_n: int = 1, max_n: int = 16):
    """(positions, a): N spheres of radius a in [0.005, 0.2] D in a box a few a wide (so that pairs overlap,
    r < 2a, and some centres lie within a of the wall), pairwise separated by >= 1e-3 a, also once the
    heights below a are lifted to a (two spheres lifted onto one point are coincident: NaN, as for point
    forces)."""
    n = draw(st.integers(min_n, max_n))
    a = draw(st.floats(0.005, 0.2, allow_nan=False, allow_subnormal=False))
    spread = draw(st.floats(0.5, 20.0, allow_nan=False, allow_subnormal=False)) * a
    unit = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)
    xy = draw(hnp.arrays(np.float64, (n, 2), elements=unit)) * spread
    z = draw(hnp.arrays(np.float64, (n, 1), elements=st.floats(0.05, 1.0, allow_subnormal=False))) * 2 * spread
    p = np.ascontiguousarray(np.hstack([xy, z]))
    lifted = p.copy()
    lifted[:, 2] = np.maximum(lifted[:, 2], a)
    assume(min(min_separation(p), min_separation(lifted)) >= 1e-3 * a)
    return p, a
