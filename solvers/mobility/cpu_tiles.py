"""The CPU's mixed-precision tile sums, over square tiles of pairs (issue 42): the reciprocal wall sum, and
free space's sum in the "tiles" sums (precision.Sums.TILES).

In mixed precision the reciprocal sum runs over square tiles of pairs
(wall_sum_reciprocal_tiles): float32 terms summed in float32 within a tile
(a row over at most TILE columns, a column over at most TILE_FLUSH rows),
then in float64; each row's pass split in two, the inverse square roots
first (rsqrt with a Newton step: RSQRT_FASTMATH), the rest of the pair
second, so that no pass waits on one long chain of dependent operations
(results/reciprocal_sums.md measures it against the untiled form).
free_sum_tiles is the same plan for the Oseen pairs of free space: there the
sum already took each pair once (cpu.free_space_sum), but accumulated each
column's float32 terms in float64, four lanes at a time; the tiles keep them in
float32 up to the flush, eight lanes wide.
"""
from __future__ import annotations

import numpy as np
from numba import prange, uint64

from .._jit import FASTMATH, kernel
from .pairs import chunk_total, low_part, pair_diff

# The mixed reciprocal sum's tiles: TILE x TILE pairs; a column's float32 partial goes to float64 every
# TILE_FLUSH rows (the ordered sum's BLOCK: float32 sums of at most 64 terms, its error level); the tiles are
# dealt to TILE_CHUNKS fixed chunks by tile_plan, so the order is the same on any thread count.
TILE = 256
TILE_FLUSH = 64
TILE_CHUNKS = 4
# Approximate reciprocal square roots (vrsqrtps and one Newton step, ~23 bits) for the float32 tile pass only.
# _jit leaves afn/arcp out because 1/sqrt(0) turns into NaN through the Newton step; the tile pass never
# pairs a particle with itself, and two coincident particles give NaN, as non-finite as the inf they gave.
RSQRT_FASTMATH = FASTMATH | {"afn", "arcp"}


def tile_plan(n: int, tile: int = TILE, chunks: int = TILE_CHUNKS) -> np.ndarray:
    """The mixed reciprocal sum's tiles (a0, a1, b0, b1), rows a0..a1 against columns b0..b1 >= a0, dealt to
    `chunks` chunks: (chunks, most tiles a chunk has, 4), unused slots a1 = a0.  Largest first to the chunk
    with the least work (a diagonal tile holds half the pairs), then each chunk's tiles in tile order: the
    same plan for every N, so the same rounding on any thread count."""
    edges = list(range(0, n, tile)) + [n]
    tiles = [(edges[i], edges[i + 1], edges[j], edges[j + 1])
             for i in range(len(edges) - 1) for j in range(i, len(edges) - 1)]
    work = [(a1 - a0) * (b1 - b0) // (2 if a0 == b0 else 1) for a0, a1, b0, b1 in tiles]
    load = [0] * chunks
    dealt = [[] for _ in range(chunks)]
    for t in sorted(range(len(tiles)), key=lambda t: (-work[t], t)):
        c = min(range(chunks), key=lambda c: (load[c], c))
        load[c] += work[t]
        dealt[c].append(t)
    plan = np.zeros((chunks, max(1, max(len(d) for d in dealt)), 4), dtype=np.int64)
    for c, d in enumerate(dealt):
        for k, t in enumerate(sorted(d)):
            plan[c, k] = tiles[t]
    return plan


@kernel(inline="always")
def _clear_columns(col, width, zero):
    for k in range(width):
        col[0, k] = zero
        col[1, k] = zero
        col[2, k] = zero


@kernel(inline="always")
def _flush_columns(pc, col, b0, width, zero):
    """A tile's float32 column partials into the chunk's float64 ones, then cleared."""
    for k in range(width):
        pc[0, b0 + k] += col[0, k]
        pc[1, b0 + k] += col[1, k]
        pc[2, b0 + k] += col[2, k]
        col[0, k] = zero
        col[1, k] = zero
        col[2, k] = zero


@kernel(inline="always")
def _row_end(pc, col, a, a0, a1, b0, b1, ux, uy, uz, zero):
    """Row a's own sum into the chunk's float64 partials; the columns' every TILE_FLUSH rows and at the end."""
    pc[0, a] += ux
    pc[1, a] += uy
    pc[2, a] += uz
    if (a - a0) % TILE_FLUSH == TILE_FLUSH - 1 or a == a1 - 1:
        _flush_columns(pc, col, b0, b1 - b0, zero)


@kernel(inline="always")
def _row_start(a, b0):
    """Where row a's pass over a tile starts: a multiple of 8 columns into it, so that the passes run whole
    vectors; the few pairs before a + 1 are zeroed in the buffer and add exactly nothing."""
    return b0 + (a + 1 - b0) // 8 * 8 if a + 1 > b0 else b0


@kernel(fastmath=RSQRT_FASTMATH)
def _wall_tile(a0, a1, b0, b1, x, xl, y, yl, z, zl, zabs, one, col, buf, pc):
    """The pairs (a, b > a) of one tile beside the wall, point forces, both terms of each (as
    pairs.blake_pair_both_x), added to the chunk's float64 partials pc.  col: the tile's column partials,
    buf: one row's differences and inverse distances, both (3 | 5, TILE) in the pair type."""
    zero = one - one
    two = one + one
    six = two + two + two
    _clear_columns(col, b1 - b0, zero)
    for a in range(a0, a1):
        xa, xla = x[a], low_part(xl, a)
        ya, yla = y[a], low_part(yl, a)
        za, zla = z[a], low_part(zl, a)
        ha = zabs[a]
        first = _row_start(a, b0)
        for b in range(uint64(first), uint64(b1)):
            k = b - uint64(b0)
            dx = pair_diff(xa, xla, x, xl, b)
            dy = pair_diff(ya, yla, y, yl, b)
            dz = pair_diff(za, zla, z, zl, b)
            rz = ha + zabs[b]
            rxy2 = dx * dx + dy * dy
            buf[0, k] = dx
            buf[1, k] = dy
            buf[2, k] = dz
            buf[3, k] = one / np.sqrt(rxy2 + dz * dz)
            buf[4, k] = one / np.sqrt(rxy2 + rz * rz)
        for b in range(first, min(a + 1, b1)):  # the pairs (a, b <= a): no term at all
            k = b - b0
            buf[0, k] = zero
            buf[1, k] = zero
            buf[2, k] = zero
            buf[3, k] = zero
            buf[4, k] = zero
        ux = zero
        uy = zero
        uz = zero
        two_ha = ha + ha
        for b in range(uint64(first), uint64(b1)):
            k = b - uint64(b0)
            hb = zabs[b]
            dx, dy, dz, ir, iR = buf[0, k], buf[1, k], buf[2, k], buf[3, k], buf[4, k]
            ir3 = ir * ir * ir
            iR2 = iR * iR
            iR3 = iR2 * iR
            hab = ha * hb
            sigma = six * hab * iR3 * iR2 - iR3
            t = dx * (ir3 + sigma)
            gx = ir - iR - two * hab * iR3 + dx * t
            gy = dy * t
            base = dz * ir3
            rs = (ha + hb) * sigma
            gza = dx * (base + rs + (hb + hb) * iR3)
            gzb = dx * (base - rs - two_ha * iR3)
            ux += gx
            uy += gy
            uz += gza
            col[0, k] += gx
            col[1, k] += gy
            col[2, k] += gzb
        _row_end(pc, col, a, a0, a1, b0, b1, ux, uy, uz, zero)


@kernel(parallel=True)
def wall_sum_reciprocal_tiles(x, xl, y, yl, z, zl, zabs, one, scale, plan, col, buf, part, out):
    """wall_sum_reciprocal's sum in mixed precision, over the tiles of tile_plan: chunk c sums its tiles into
    part[c] (float64, (TILE_CHUNKS, 3, n)), then the chunks are added in a fixed order.  col and buf: each
    chunk's tile scratch, (TILE_CHUNKS, 3 | 5, TILE) in the pair type."""
    n = x.shape[0]
    for c in prange(plan.shape[0]):
        pc = part[c]
        pc[:] = 0.0
        for k in range(plan.shape[1]):
            a0, a1, b0, b1 = plan[c, k, 0], plan[c, k, 1], plan[c, k, 2], plan[c, k, 3]
            if a1 > a0:
                _wall_tile(a0, a1, b0, b1, x, xl, y, yl, z, zl, zabs, one, col[c], buf[c], pc)
    for a in prange(n):
        chunk_total(part, a, -0.75 / float(zabs[a]), scale, out)  # from the wall self term -3/(4h)


@kernel(fastmath=RSQRT_FASTMATH)
def _free_tile(a0, a1, b0, b1, x, xl, y, yl, z, zl, one, col, buf, pc):
    """The pairs (a, b > a) of one tile in free space, point forces: the Oseen x-column, even in r, so the same
    term for both particles (as cpu._free_row), added to the chunk's float64 partials pc.  col (3, TILE) and
    buf (4, TILE): as _wall_tile's, buf holding a row's differences and inverse distances."""
    zero = one - one
    _clear_columns(col, b1 - b0, zero)
    for a in range(a0, a1):
        xa, xla = x[a], low_part(xl, a)
        ya, yla = y[a], low_part(yl, a)
        za, zla = z[a], low_part(zl, a)
        first = _row_start(a, b0)
        for b in range(uint64(first), uint64(b1)):
            k = b - uint64(b0)
            dx = pair_diff(xa, xla, x, xl, b)
            dy = pair_diff(ya, yla, y, yl, b)
            dz = pair_diff(za, zla, z, zl, b)
            buf[0, k] = dx
            buf[1, k] = dy
            buf[2, k] = dz
            buf[3, k] = one / np.sqrt(dx * dx + dy * dy + dz * dz)
        for b in range(first, min(a + 1, b1)):  # the pairs (a, b <= a): no term at all
            k = b - b0
            buf[0, k] = zero
            buf[1, k] = zero
            buf[2, k] = zero
            buf[3, k] = zero
        ux = zero
        uy = zero
        uz = zero
        for b in range(uint64(first), uint64(b1)):
            k = b - uint64(b0)
            dx, dy, dz, ir = buf[0, k], buf[1, k], buf[2, k], buf[3, k]
            c = dx * ir * ir * ir
            gx = ir + dx * c
            gy = dy * c
            gz = dz * c
            ux += gx
            uy += gy
            uz += gz
            col[0, k] += gx
            col[1, k] += gy
            col[2, k] += gz
        _row_end(pc, col, a, a0, a1, b0, b1, ux, uy, uz, zero)


@kernel(parallel=True)
def free_sum_tiles(x, xl, y, yl, z, zl, one, scale, plan, col, buf, part, out):
    """cpu.free_space_sum's sum of point forces in the "tiles" sums, over the tiles of tile_plan (as
    wall_sum_reciprocal_tiles, without the wall's self term): bit-identical on any thread count."""
    n = x.shape[0]
    for c in prange(plan.shape[0]):
        pc = part[c]
        pc[:] = 0.0
        for k in range(plan.shape[1]):
            a0, a1, b0, b1 = plan[c, k, 0], plan[c, k, 1], plan[c, k, 2], plan[c, k, 3]
            if a1 > a0:
                _free_tile(a0, a1, b0, b1, x, xl, y, yl, z, zl, one, col[c], buf[c], pc)
    for a in prange(n):
        chunk_total(part, a, 0.0, scale, out)
