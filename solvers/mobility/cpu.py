"""The CPU backend: Numba O(N^2) sums of the pair formulas (pairs.py), free space and beside the wall.

In free space G is even in r, so free_space_sum computes each pair once and
adds it to both particles.  With a wall the image of b seen at a differs from
that of a seen at b, so wall_sum runs over all ordered pairs; but the full
Blake tensor (Oseen plus image) is reciprocal, G(a, b) = G(b, a)^T, so
wall_sum_reciprocal takes each unordered pair once and writes both terms
(pairs.blake_pair_both_x): the "reciprocal" sums, another rounding than
wall_sum's "ordered" ones (precision.Sums).  At a = b the
image expression is exactly the wall self term -3/(4h), so the image loop runs
over all b and the Oseen loop skips b = a.  The skip is done
without a branch (r^2 is lifted by 1 and the term multiplied by 0 on the
diagonal) so that the inner loop vectorizes; two distinct particles at the
same point still give inf, never a silently finite number.  In mixed precision
the reciprocal sum is cpu_tiles.wall_sum_reciprocal_tiles.
"""
from __future__ import annotations

import numpy as np
from numba import prange, uint64

from .._jit import kernel
from .cpu_tiles import TILE, TILE_CHUNKS, free_sum_tiles, tile_plan, wall_sum_reciprocal_tiles
from .pairs import (blake_pair_both_x, damped, free_pair, low_part, pair_diff, row_end, rpy_constants,
                    wall_pair)
from ..validation import InputError
from .precision import Layout, Sums, check_sums

BLOCK = 64  # pairs summed in the pair precision before adding to the float64 row sum
CHUNKS = 16  # fixed partition of the free-space pairs: the sum order is the same on any thread count

# The inner index is unsigned on purpose: with a signed index Numba emits its
# negative-index wraparound, LLVM cannot prove it dead, and the loop turns into
# four gathers per vector (vgatherqps) instead of contiguous loads; 20-40 %
# of the kernel's time on this machine.  tests/test_kernel_codegen.py checks
# the assembly for gathers.


@kernel(inline="always")
def _free_row(a, x, xl, y, yl, z, zl, one, c, part):
    """Pairs (a, b > a): G is even in r, so each pair term goes to both rows; b's share into part."""
    n = x.shape[0]
    xa, xla = x[a], low_part(xl, a)
    ya, yla = y[a], low_part(yl, a)
    za, zla = z[a], low_part(zl, a)
    ux = 0.0
    uy = 0.0
    uz = 0.0
    for b in range(uint64(a + 1), uint64(n)):
        dx = pair_diff(xa, xla, x, xl, b)
        dy = pair_diff(ya, yla, y, yl, b)
        dz = pair_diff(za, zla, z, zl, b)
        gx, gy, gz = free_pair(dx, dy, dz, one, c)
        ux += gx
        uy += gy
        uz += gz
        part[0, b] += gx
        part[1, b] += gy
        part[2, b] += gz
    part[0, a] += ux
    part[1, a] += uy
    part[2, a] += uz


@kernel(parallel=True)
def free_space_sum(x, xl, y, yl, z, zl, one, sc, scale, part, out):
    """out[a] = scale * sum_{b != a} G(r_a - r_b) . x_hat in free space, each pair computed once.

    x, y, z: contiguous coordinates, float64, or for mixed precision the
    float32 high parts with xl, yl, zl their float32 low parts (None for
    float64); `one` of the pair arithmetic's type (see precision.PRECISIONS); sc None for point
    forces (Oseen pairs), or the RPY constants (pairs.rpy_constants) for spheres.  All sums in float64.
    part: float64 scratch (CHUNKS, 3, n).  Chunk c takes the row pairs
    (p, n-1-p) for p = c, c + CHUNKS, ...: each row pair holds n - 1 pair
    terms, so the chunks carry equal work, and each accumulates into its own
    part[c]; the chunks are then summed in a fixed order.  Twice as fast as
    the full double loop (results/kernel_benchmark.md), and still
    bit-identical on any number of threads.
    """
    n = x.shape[0]
    half = n // 2
    for c in prange(CHUNKS):
        pc = part[c]
        pc[:] = 0.0
        for p in range(c, half, CHUNKS):
            _free_row(p, x, xl, y, yl, z, zl, one, sc, pc)
            _free_row(n - 1 - p, x, xl, y, yl, z, zl, one, sc, pc)
        if n % 2 == 1 and c == CHUNKS - 1:
            _free_row(half, x, xl, y, yl, z, zl, one, sc, pc)
    for a in prange(n):
        _chunk_total(part, a, 0.0, scale, out)


@kernel(inline="always")
def _chunk_total(part, a, sx, scale, out):
    """out[a] = scale * (the chunks' partial sums of row a, added in chunk order to (sx, 0, 0)): the one fixed
    order, whatever the thread count.  Over the constant CHUNKS: the stored free-space and reciprocal drops
    were made with this order (pairs.chunk_total, over a count read at run time, adds them otherwise)."""
    sy = 0.0
    sz = 0.0
    for c in range(CHUNKS):
        sx += part[c, 0, a]
        sy += part[c, 1, a]
        sz += part[c, 2, a]
    out[a, 0] = scale * sx
    out[a, 1] = scale * sy
    out[a, 2] = scale * sz


@kernel(parallel=True)
def wall_sum(x, xl, y, yl, z, zl, zabs, one, c, w, scale, out):
    """out[a] = scale * sum_b [G(r_a - r_b)(b != a) + image of b] . x_hat, wall at z = 0.

    Coordinates as for free_space_sum (float64, or float32 high parts x, y, z with low parts xl, yl,
    zl); heights from zabs, in the pair arithmetic's type, since z is centred.  c None and w None for point
    forces; for spheres the RPY constants and each sphere's damping (CpuSum: 1 unless within a of the wall).
    """
    n = x.shape[0]
    zero = one - one
    for a in prange(n):
        ua = uint64(a)
        xa, xla = x[a], low_part(xl, a)
        ya, yla = y[a], low_part(yl, a)
        za, zla = z[a], low_part(zl, a)
        ha = zabs[a]
        ux = 0.0
        uy = 0.0
        uz = 0.0
        for b0 in range(0, n, BLOCK):
            bx = zero
            by = zero
            bz = zero
            for b in range(uint64(b0), uint64(min(b0 + BLOCK, n))):
                same = one if ua == b else zero
                dx = pair_diff(xa, xla, x, xl, b)
                dy = pair_diff(ya, yla, y, yl, b)
                dz = pair_diff(za, zla, z, zl, b)
                wx, wy, wz = wall_pair(dx, dy, dz, ha, zabs[b], same, one, c)
                wx, wy, wz = damped(w, b, wx, wy, wz)
                bx += wx
                by += wy
                bz += wz
            ux += bx
            uy += by
            uz += bz
        ux, uy, uz = row_end(w, a, c, ux, uy, uz)
        out[a, 0] = scale * ux
        out[a, 1] = scale * uy
        out[a, 2] = scale * uz


@kernel(inline="always")
def _wall_row(a, x, xl, y, yl, z, zl, zabs, one, part):
    """Pairs (a, b > a) beside the wall, point forces: each unordered pair's two terms from one pass
    (pairs.blake_pair_both_x), b's into part."""
    n = x.shape[0]
    xa, xla = x[a], low_part(xl, a)
    ya, yla = y[a], low_part(yl, a)
    za, zla = z[a], low_part(zl, a)
    ha = zabs[a]
    ux = 0.0
    uy = 0.0
    uz = 0.0
    for b in range(uint64(a + 1), uint64(n)):
        dx = pair_diff(xa, xla, x, xl, b)
        dy = pair_diff(ya, yla, y, yl, b)
        dz = pair_diff(za, zla, z, zl, b)
        gx, gy, gza, gzb = blake_pair_both_x(dx, dy, dz, ha, zabs[b], one)
        ux += gx
        uy += gy
        uz += gza
        part[0, b] += gx
        part[1, b] += gy
        part[2, b] += gzb
    part[0, a] += ux
    part[1, a] += uy
    part[2, a] += uz


@kernel(parallel=True)
def wall_sum_reciprocal(x, xl, y, yl, z, zl, zabs, one, scale, part, out):
    """out[a] = scale * (sum_{b != a} G_Blake(a, b) . x_hat - 3 / (4 h_a)), wall at z = 0, point forces, each
    unordered pair computed once (the full Blake tensor is reciprocal: pairs.blake_pair_both_x).

    Arguments as wall_sum's, with part the float64 scratch (CHUNKS, 3, n) of free_space_sum: the same fixed
    partition of row pairs into chunks, each summed into its own part[c], then the chunks in a fixed order,
    so that the sum is bit-identical on any number of threads.  Another summation order than wall_sum's,
    so another rounding: the "reciprocal" sums (mobility.Sums), a drop setting of their own.
    """
    n = x.shape[0]
    half = n // 2
    for c in prange(CHUNKS):
        pc = part[c]
        pc[:] = 0.0
        for p in range(c, half, CHUNKS):
            _wall_row(p, x, xl, y, yl, z, zl, zabs, one, pc)
            _wall_row(n - 1 - p, x, xl, y, yl, z, zl, zabs, one, pc)
        if n % 2 == 1 and c == CHUNKS - 1:
            _wall_row(half, x, xl, y, yl, z, zl, zabs, one, pc)
    for a in prange(n):
        _chunk_total(part, a, -0.75 / float(zabs[a]), scale, out)  # from the wall self term -3/(4h)


class WallLift:
    """Spheres nearer the wall than a: summed at height a, their rows and columns damped by h/a (Swan &
    Brady's formulas hold for h >= a only; the blob-wall overlap rule of Usabiaga et al. 2016, J. Comput.
    Phys. 325, 180, Sec. 3.1, as in RigidMultiblobsWall).  The mobility stays symmetric positive definite and
    a sphere's velocity vanishes as its centre reaches the wall.  Buffers owned here: no allocation per call.
    Shared by the CPU and CUDA sums (the host's part of the rule)."""

    def __init__(self, n: int, radius: float, dtype):
        self.radius = float(radius)
        self.w = np.empty(n, dtype=dtype)  # the damping, in the pair arithmetic's type
        self.lifted = np.empty((n, 3))
        self._ratio = np.empty(n)

    def __call__(self, p: np.ndarray) -> np.ndarray:
        """The positions with heights below a lifted to a; the damping into self.w."""
        a, q, r = self.radius, self.lifted, self._ratio
        np.copyto(q, p)
        np.maximum(p[:, 2], a, out=q[:, 2])
        np.divide(p[:, 2], a, out=r)
        np.minimum(r, 1.0, out=r)
        np.copyto(self.w, r, casting="same_kind")
        return q


FLOAT64 = np.dtype(np.float64)  # the one dtype `out` may have


class CpuSum:
    """One pair sum ("free" or "wall") on the CPU: positions (N, 3) or flat -> velocities, into `out`.

    radius None: point forces; else spheres of that radius (D), RPY pairs, beside the wall with the
    WallLift rule for spheres within a of it.
    """

    backend = "cpu"

    def __init__(self, n: int, pairs: str, precision: str, scale: float, radius: float | None = None,
                 sums: str = "ordered"):
        self.n, self.pairs, self.precision, self.scale = int(n), pairs, precision, float(scale)
        self.layout = Layout(self.n, precision)
        self.one = self.layout.one
        # the wall's pairs visited once each (point forces only; make_kernel checks), into the same scratch; the
        # "tiles" sums are the reciprocal wall sum (tiled in mixed precision) and free space's tiles
        sums = check_sums(sums)
        self.reciprocal = sums.reciprocal_wall(pairs, radius)
        self.free_tiled = pairs == "free" and sums == Sums.TILES and radius is None and self.layout.mixed
        self.tiled = (self.reciprocal and self.layout.mixed) or self.free_tiled
        chunks = TILE_CHUNKS if self.tiled else CHUNKS
        self.part = np.empty((chunks, 3, self.n)) if pairs == "free" or self.reciprocal else None
        if self.tiled:  # the tile plan and each chunk's tile scratch, once
            self.plan = tile_plan(self.n)
            self.col = np.empty((TILE_CHUNKS, 3, TILE), dtype=type(self.one))
            self.buf = np.empty((TILE_CHUNKS, 4 if self.free_tiled else 5, TILE), dtype=type(self.one))
        self.c = None if radius is None else rpy_constants(radius, type(self.one))
        self.lift = WallLift(self.n, radius, type(self.one)) if radius is not None and pairs == "wall" else None

    def __call__(self, pos: np.ndarray, out: np.ndarray) -> np.ndarray:
        if out.dtype != FLOAT64:  # the compiled sum would truncate into an int array (~80 ns a call; not `is`:
            # an unpickled array's float64 is another dtype instance)
            raise InputError(f"out must be a float64 array of N * 3 = {3 * self.n} values, got dtype {out.dtype}")
        o = out.reshape(self.n, 3)
        p = pos.reshape(self.n, 3)
        w = None
        if self.lift is not None:
            p, w = self.lift(p), self.lift.w
        x, xl, y, yl, z, zl, zabs = self.layout(p)
        if self.free_tiled:
            free_sum_tiles(x, xl, y, yl, z, zl, self.one, self.scale, self.plan, self.col, self.buf, self.part, o)
        elif self.tiled:
            wall_sum_reciprocal_tiles(x, xl, y, yl, z, zl, zabs, self.one, self.scale, self.plan, self.col,
                                      self.buf, self.part, o)
        elif self.reciprocal:
            wall_sum_reciprocal(x, xl, y, yl, z, zl, zabs, self.one, self.scale, self.part, o)
        elif self.part is None:
            wall_sum(x, xl, y, yl, z, zl, zabs, self.one, self.c, w, self.scale, o)
        else:
            free_space_sum(x, xl, y, yl, z, zl, self.one, self.c, self.scale, self.part, o)
        return out
