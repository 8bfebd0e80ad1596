"""The pair formulas, written once: the x-column of the Oseen tensor and of Blake's image, and the coordinate
difference of a pair in either precision.

Both targets compile these same functions: the CPU kernels call them from Numba (inlined), the CUDA backend
compiles their Python source again as device functions (`py_func`).  Lengths in D; every tensor is times
8 pi eta.  Written without float literals so that float32 arithmetic stays float32.

    free space   G_i1(r) = delta_i1 / r + r_i r_1 / r^3,          r = r_a - r_b
    image        -G_i1(R) + 2h^2 (delta_i1/R^3 - 3 R_i R_1 / R^5)
                 - 2h (delta_i1 R_3/R^3 - delta_i3 R_1/R^3 - 3 R_i R_1 R_3 / R^5)
                 with R = r_a - (x_b, y_b, -h), h = z_b            (Blake 1971)

At a = b the image expression is exactly the wall self term -3/(4h).
"""
from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload

from .._jit import kernel


def pair_diff(hi_a, lo_a, hi, lo, b):
    """Coordinate difference of particles a and b: hi_a - hi[b] in float64, or, with float32 hi/lo parts,
    (hi_a - hi[b]) + (lo_a - lo[b]) (compiled only; see precision.PRECISIONS)."""
    raise NotImplementedError("pair_diff is only callable from compiled kernels")


@overload(pair_diff, inline="always")
def _pair_diff(hi_a, lo_a, hi, lo, b):
    if isinstance(lo, types.NoneType):
        return lambda hi_a, lo_a, hi, lo, b: hi_a - hi[b]
    return lambda hi_a, lo_a, hi, lo, b: (hi_a - hi[b]) + (lo_a - lo[b])


def low_part(lo, a):
    """lo[a], or 0 when there is no low part (float64)."""
    raise NotImplementedError("low_part is only callable from compiled kernels")


@overload(low_part, inline="always")
def _low_part(lo, a):
    if isinstance(lo, types.NoneType):
        return lambda lo, a: 0.0
    return lambda lo, a: lo[a]


@kernel(inline="always")
def oseen_x(dx, dy, dz, inv):
    """x-column of the Oseen tensor (times 8 pi eta) at separation (dx, dy, dz), given inv = 1/r."""
    c = dx * inv * inv * inv
    return inv + dx * c, dy * c, dz * c


@kernel(inline="always")
def image_x(dx, dy, rz, h, iR):
    """x-column of Blake's image of a source at height h, R = (dx, dy, rz), given iR = 1/R.

    Written without float literals (2h as h + h) so float32 stays float32.
    """
    iR2 = iR * iR
    iR3 = iR2 * iR
    t = (dx + dx + dx) * iR3 * iR2  # 3 R_1 / R^5
    hh = h + h
    s = -dx * iR3 - hh * t * (h - rz)
    return -iR + hh * iR3 * (h - rz) + dx * s, dy * s, hh * dx * iR3 + rz * s


@kernel(inline="always")
def wall_pair_x(dx, dy, dz, ha, h, same, one):
    """Oseen (skipped on the diagonal, same = 1) plus the image of a source at height h seen from height ha.

    1/r and 1/R come from two square roots and one division:
    q = 1/(sqrt(r2) sqrt(R2)), 1/r = sqrt(R2) q, 1/R = sqrt(r2) q.  On the diagonal r2 is lifted by 1 and
    the Oseen term multiplied by 0, without a branch, so that the loop vectorizes.
    """
    rz = ha + h
    rxy2 = dx * dx + dy * dy
    sr = np.sqrt(rxy2 + dz * dz + same)
    sR = np.sqrt(rxy2 + rz * rz)
    q = one / (sr * sR)
    gx, gy, gz = oseen_x(dx, dy, dz, (one - same) * sR * q)
    ix, iy, iz = image_x(dx, dy, rz, h, sr * q)
    return gx + ix, gy + iy, gz + iz
