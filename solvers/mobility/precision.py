"""Precisions, checked once, and the host-side layout of the coordinates each one sums on.

"float64": everything in float64.
"mixed": pair arithmetic in float32, summed in float64, on centred coordinates held as float32 high and low
parts (x = hi + lo, the "float-float" positions of single-precision N-body codes).  A difference is
(hi_a - hi_b) + (lo_a - lo_b): for a close pair far from the centre hi_a - hi_b is exact (Sterbenz), so the
difference keeps float32 accuracy relative to itself wherever the pair is.  A first version rounded the
centred coordinates to float32 and differenced those: good to 5e-7 on a compact drop, but once a tail
stretches the cloud over hundreds of D the rounding, eps32 * extent, swamps the separations of close pairs
(1e-3 to 1.5e-2 relative error on late snapshots of real runs).  Differences formed in float64 fix that too,
at ~30 % more time; the hi/lo split costs ~10 % (results/kernel_benchmark.md).
"""
from __future__ import annotations

from enum import StrEnum

import numpy as np

from ..validation import InputError


class Precision(StrEnum):
    """A kernel arithmetic.  A str, so a record and a key spell it as before ("float64", "mixed")."""
    FLOAT64 = "float64"
    MIXED = "mixed"


PRECISIONS = tuple(p.value for p in Precision)


def check_precision(precision) -> Precision:
    try:
        return Precision(precision)
    except ValueError:
        raise InputError(f"precision must be one of {', '.join(PRECISIONS)}; got {precision!r}") from None


class Sums(StrEnum):
    """How a wall sum visits the pairs: another order of the same terms, so another rounding (a new arithmetic,
    a drop setting of its own).

    "ordered": every ordered pair (a, b), row by row (cpu.wall_sum): every stored drop before issue 42.
    "reciprocal": each unordered pair once, its two terms from one pass (the full Blake tensor is reciprocal:
    pairs.blake_pair_both_x; cpu.wall_sum_reciprocal), point forces on the CPU only.  In free space both are
    the same sum (free_space_sum already visits each pair once), so a free-space drop is the same drop.
    "tiles": mixed precision's float32 tile sums everywhere (cpu_tiles): beside the wall the reciprocal sum
    (which in mixed precision is already tiled, so the same drop bits, under another key), in free space
    free_sum_tiles, another rounding than free_space_sum's; point forces, mixed precision, on the CPU only
    (mobility.has_tile_sum)."""
    ORDERED = "ordered"
    RECIPROCAL = "reciprocal"
    TILES = "tiles"

    def reciprocal_wall(self, pairs: str, radius) -> bool:
        """Whether a backend's `pairs` sum ("free" or "wall") under these sums takes each unordered wall pair once:
        beside the wall, for point forces (radius None), in the reciprocal sums and the tiles (whose wall sum is
        the reciprocal one).  The one rule for every backend's sum class; make_kernel has checked the rest."""
        return pairs == "wall" and radius is None and self in (Sums.RECIPROCAL, Sums.TILES)


SUMS = tuple(s.value for s in Sums)


def check_sums(sums) -> Sums:
    try:
        return Sums(sums)
    except ValueError:
        raise InputError(f"sums must be one of {', '.join(SUMS)}; got {sums!r}") from None


class Layout:
    """Positions (N, 3) -> the coordinate arrays a kernel sums on, in buffers owned here (no allocation per
    call): x, xl, y, yl, z, zl centred on the cloud's mean (lo parts None in float64) and zabs, the heights
    above the wall, in the pair arithmetic's type."""

    def __init__(self, n: int, precision: str):
        self.n = int(n)
        self.mixed = check_precision(precision) == "mixed"
        self.one = np.float32(1.0) if self.mixed else np.float64(1.0)  # the pair arithmetic's type
        self.centred = np.empty((3, self.n))
        self.hi = np.empty((4, self.n), dtype=np.float32) if self.mixed else None  # x, y, z, height
        self.lo = np.empty((3, self.n), dtype=np.float32) if self.mixed else None
        self.height = None if self.mixed else np.empty(self.n)

    def __call__(self, p: np.ndarray):
        c = self.centred
        np.subtract(p.T, p.mean(axis=0)[:, None], out=c)  # centred: float64 results as before, hi parts small
        if self.hi is None:
            np.copyto(self.height, p[:, 2])
            return c[0], None, c[1], None, c[2], None, self.height
        hi, lo = self.hi, self.lo
        np.copyto(hi[:3], c, casting="same_kind")
        np.subtract(c, hi[:3], out=c)  # the rounding error, exact in float64 ...
        np.copyto(lo, c, casting="same_kind")  # ... and rounded once more
        hi[3] = p[:, 2]
        return hi[0], lo[0], hi[1], lo[1], hi[2], lo[2], hi[3]
