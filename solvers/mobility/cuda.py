"""The velocity sums on an NVIDIA GPU (Numba's CUDA target): the same pair formulas as the CPU backend (pairs.py), one drop per launch.

Design, from the shape of the sum.  Every target a needs every source b: an
all-pairs sum of ~N^2 independent pair terms with O(N) data, so it is
arithmetic-bound once the sources are reused from on-chip memory.  One
thread per target; the block's threads load TILE sources into shared memory
together, each thread sums its target against the tile, then the next tile
(the classic all-pairs N-body layout).  The pair formulas are the CPU
kernel's own (pairs.oseen_x, pairs.image_x, compiled again as device
functions), and the diagonal b = a is removed without a branch as on the CPU.

Precision as on the CPU: "float64" everywhere; "mixed" takes float-float
coordinates (float32 high and low parts), forms each difference as
(hi_a - hi_b) + (lo_a - lo_b) in float32, does the pair arithmetic in
float32, sums each tile in float32 and the tiles in float64.  Float64 is used
only where the float-float scheme needs it: the running sum per target.

Expected limit before measuring (H100 SXM): a wall pair costs about 60
floating-point operations, two square roots and one division (~75 flop-
equivalents); at ~60 Tflop/s float32 (FMA) that is ~8e11 pairs/s in mixed
precision, and at ~30 Tflop/s float64 ~4e11 pairs/s, before occupancy and
the special-function units (sqrt, division) take their share; free-space
pairs are about half the work.  At N = 700 one launch is too small to fill
the GPU (700 threads on 132 SMs), so there the launch and the copies, not the
pairs, set the time: batching drops per launch is the way past that.

The state is copied host -> device and back at each evaluation (7 N numbers
in, 3 N out: at N = 7100 about 0.4 MB in float64 each way).

The reciprocal wall sum (sums "reciprocal", point forces: the CPU's
wall_sum_reciprocal restructured for the GPU).  The full Blake tensor is
reciprocal, so each unordered pair is computed once (pairs.blake_pair_both_x,
the CPU's own formula) and written to both particles.  On a GPU the second
write is the hard part: many threads would add into one source.  Atomics
would make the sum's order, hence its rounding, change from run to run, so
the sum is built in two fixed-order steps instead:
  1. one block (one warp, RTILE threads) per pair of tiles (I, J), I <= J.
     Thread t holds target I*RTILE + t in registers and tile J's sources
     are in shared memory; at step s it takes source j = (t + s) mod RTILE,
     so that at one step every thread adds into a different source's
     shared accumulator, and a barrier ends each step.  The target's sum
     over tile J and each source's sum over tile I go to part[J, :, a] and
     part[I, :, b]: every entry of part is written by exactly one block.
  2. out[a] = scale * (-3/(4 h_a) + part[0, :, a] + part[1, :, a] + ...).
Both orders are fixed, so the sum is the same bits on every run (not the
CPU's bits: another order of the terms, so another arithmetic, keyed by the
backend).  Its speed against the ordered GPU sum is measured by
bench/device_check.sh on a GPU; without one it is verified, not timed.
Expected before measuring: it does the ordered sum's two square roots and
one division once per unordered pair instead of twice (results/cuda_static.md
counts them in the PTX), at the price of three shared-memory adds and a
one-warp barrier per pair; in float64, where the square root and division are
long instruction sequences, that should be near 2x at large N; in mixed
precision less, the barrier and the shared adds weighing more against float32
arithmetic; at N = 700 neither fills the GPU.
"""
from __future__ import annotations

import math
import types

import numpy as np

from ..validation import InputError
from . import pairs
from .pairs import rpy_constants
from .precision import Layout, check_sums
from .cpu import WallLift

TILE = 128  # threads per block = sources per shared-memory tile
RTILE = 32  # the reciprocal wall sum's tile: one warp per block, so each step's barrier is a warp's
SOURCE_ROWS = 7  # x, xl, y, yl, z, zl, h: a source's coordinates as the reciprocal pair needs them


try:  # a module global: the CUDA simulator swaps it inside kernels (NUMBA_ENABLE_CUDASIM=1)
    from numba import cuda
except ImportError as _exc:  # pragma: no cover - numba without its CUDA target
    cuda = None
    _IMPORT_ERROR = str(_exc)


def cuda_module():
    """numba.cuda, or an InputError saying what to install or that there is no GPU."""
    if cuda is None:  # pragma: no cover
        raise InputError(f"backend 'cuda' needs Numba's CUDA target: pip install -e '.[cuda]' ({_IMPORT_ERROR})")
    if not cuda.is_available():
        raise InputError("backend 'cuda': no CUDA GPU is available on this machine (numba.cuda.is_available() "
                         "is False); use the default CPU backend")
    return cuda


_COMPILED: dict = {}


def _device(fn, **names):
    """A CPU pair function's own source compiled as a CUDA device function, with the names it calls
    (`names`) bound to their device versions: np.sqrt becomes math.sqrt, a pair function its device twin."""
    py = fn.py_func
    scope = dict(py.__globals__, **names)
    return cuda.jit(device=True)(types.FunctionType(py.__code__, scope, py.__name__, py.__defaults__,
                                                    py.__closure__))


def _build(wall: bool, mixed: bool, spheres: bool = False):
    """Compile (once) the kernel for a scene, a precision and a model (point forces or RPY spheres)."""
    key = (wall, mixed, spheres)
    if key in _COMPILED:  # built lazily: Numba compiles at the first launch (or cuda_ptx, for no device)
        return _COMPILED[key]
    from numba import float32, float64

    pair_t = float32 if mixed else float64
    # the CPU kernel's pair formulas, compiled again as device functions (NVVM inlines them)
    oseen = _device(pairs.oseen_x)
    image = _device(pairs.image_x)
    wall_pair = _device(pairs.wall_pair_x, oseen_x=oseen, image_x=image, np=math)
    rpy = _device(pairs.rpy_x)
    rpy_free = _device(pairs.rpy_free_x, rpy_x=rpy, np=math)
    rpy_wall = _device(pairs.rpy_wall_pair_x, rpy_x=rpy, image_x=image, swan_brady_x=_device(pairs.swan_brady_x),
                       np=math)

    @cuda.jit(fastmath=False)
    def velocity_sum(coords, one, c, scale, out):
        # coords rows: x, xl, y, yl, z, zl (centred; lo rows zero in float64), zabs (heights), w (the damping
        # of spheres within a of the wall, 1 elsewhere and for point forces); c: the RPY constants (spheres)
        n = coords.shape[1]
        a = cuda.grid(1)
        t = cuda.threadIdx.x
        sh = cuda.shared.array((8, TILE), dtype=pair_t)
        zero = one - one
        inside = a < n
        xa = zero
        xla = zero
        ya = zero
        yla = zero
        za = zero
        zla = zero
        ha = zero
        wa = one
        if inside:
            xa = coords[0, a]
            xla = coords[1, a]
            ya = coords[2, a]
            yla = coords[3, a]
            za = coords[4, a]
            zla = coords[5, a]
            ha = coords[6, a]
            wa = coords[7, a]
        ux = 0.0
        uy = 0.0
        uz = 0.0
        for t0 in range(0, n, TILE):
            b = t0 + t
            if b < n:
                for k in range(8):
                    sh[k, t] = coords[k, b]
            cuda.syncthreads()
            if inside:
                m = n - t0 if n - t0 < TILE else TILE  # not min(): the CUDA target's min of two ints fails to type
                bx = zero
                by = zero
                bz = zero
                for j in range(m):
                    same = one if t0 + j == a else zero
                    dx = (xa - sh[0, j]) + (xla - sh[1, j])
                    dy = (ya - sh[2, j]) + (yla - sh[3, j])
                    dz = (za - sh[4, j]) + (zla - sh[5, j])
                    if wall and spheres:
                        wx, wy, wz = rpy_wall(dx, dy, dz, ha, sh[6, j], same, one, c)
                        wb = sh[7, j]
                        bx += wx * wb
                        by += wy * wb
                        bz += wz * wb
                    elif wall:
                        wx, wy, wz = wall_pair(dx, dy, dz, ha, sh[6, j], same, one)
                        bx += wx
                        by += wy
                        bz += wz
                    elif spheres:
                        keep = one - same
                        gx, gy, gz = rpy_free(dx, dy, dz + same, one, c)  # the diagonal lifted, then dropped
                        bx += gx * keep
                        by += gy * keep
                        bz += gz * keep
                    else:
                        inv = (one - same) / math.sqrt(dx * dx + dy * dy + dz * dz + same)
                        gx, gy, gz = oseen(dx, dy, dz, inv)
                        bx += gx
                        by += gy
                        bz += gz
                ux += bx
                uy += by
                uz += bz
            cuda.syncthreads()
        if inside:
            if wall and spheres:  # pairs.row_end: the target's damping and the damped part of its self term
                w64 = float64(wa)
                ux = w64 * ux + (w64 * w64 - 1.0) * float64(c[3])
                uy = w64 * uy
                uz = w64 * uz
            out[a, 0] = scale * ux
            out[a, 1] = scale * uy
            out[a, 2] = scale * uz

    _COMPILED[key] = velocity_sum
    return velocity_sum


def _build_reciprocal(mixed: bool):
    """Compile (once) the two kernels of the reciprocal wall sum of point forces (the module's docstring)."""
    key = ("reciprocal", mixed)
    if key in _COMPILED:
        return _COMPILED[key]
    from numba import float32, float64

    pair_t = float32 if mixed else float64
    both = _device(pairs.blake_pair_both_x, np=math)

    @cuda.jit(fastmath=False)
    def tile_pair(coords, one, tiles, part):
        # block k sums the pairs of tiles (I, J) = tiles[:, k]; I == J: the pairs (a, b > a) inside tile I
        n = coords.shape[1]
        ti = tiles[0, cuda.blockIdx.x]
        tj = tiles[1, cuda.blockIdx.x]
        t = cuda.threadIdx.x
        src = cuda.shared.array((SOURCE_ROWS, RTILE), dtype=pair_t)
        acc = cuda.shared.array((3, RTILE), dtype=pair_t)
        zero = one - one
        a = ti * RTILE + t
        b = tj * RTILE + t
        for k in range(SOURCE_ROWS):
            src[k, t] = coords[k, b] if b < n else zero
        acc[0, t] = zero
        acc[1, t] = zero
        acc[2, t] = zero
        inside = a < n
        xa = coords[0, a] if inside else zero
        xla = coords[1, a] if inside else zero
        ya = coords[2, a] if inside else zero
        yla = coords[3, a] if inside else zero
        za = coords[4, a] if inside else zero
        zla = coords[5, a] if inside else zero
        ha = coords[6, a] if inside else zero
        ux = zero
        uy = zero
        uz = zero
        cuda.syncthreads()
        for s in range(RTILE):
            j = (t + s) % RTILE  # one source per thread at this step: no two threads add into one acc[:, j]
            if inside and tj * RTILE + j < n and (ti != tj or j > t):
                dx = (xa - src[0, j]) + (xla - src[1, j])
                dy = (ya - src[2, j]) + (yla - src[3, j])
                dz = (za - src[4, j]) + (zla - src[5, j])
                gx, gy, gza, gzb = both(dx, dy, dz, ha, src[6, j], one)
                ux += gx
                uy += gy
                uz += gza
                acc[0, j] += gx
                acc[1, j] += gy
                acc[2, j] += gzb
            cuda.syncthreads()
        if ti == tj:  # a's pairs with the later sources, then its pairs with the earlier ones
            if inside:
                part[ti, 0, a] = float64(ux) + float64(acc[0, t])
                part[ti, 1, a] = float64(uy) + float64(acc[1, t])
                part[ti, 2, a] = float64(uz) + float64(acc[2, t])
        else:
            if inside:
                part[tj, 0, a] = float64(ux)
                part[tj, 1, a] = float64(uy)
                part[tj, 2, a] = float64(uz)
            if b < n:
                part[ti, 0, b] = float64(acc[0, t])
                part[ti, 1, b] = float64(acc[1, t])
                part[ti, 2, b] = float64(acc[2, t])

    chunk_total = _device(pairs.chunk_total)

    @cuda.jit(fastmath=False)
    def tile_total(coords, part, scale, out):
        # the wall self term -3/(4h), then the tiles' partial sums in tile order (the CPU tiles' own step)
        a = cuda.grid(1)
        if a < out.shape[0]:
            chunk_total(part, a, -0.75 / float64(coords[6, a]), scale, out)

    _COMPILED[key] = (tile_pair, tile_total)
    return _COMPILED[key]


def tile_pairs(n: int) -> np.ndarray:
    """The reciprocal sum's blocks: every pair of RTILE-wide tiles (I, J) with I <= J, as rows (I, J) of an
    int32 (2, T (T + 1) / 2) array, T the tile count."""
    t = (int(n) + RTILE - 1) // RTILE
    i, j = np.triu_indices(t)
    return np.ascontiguousarray(np.stack([i, j]).astype(np.int32))


class CudaSum:
    """One pair sum ("free" or "wall") on the GPU: the host centres and splits the coordinates (the CPU's
    Layout, and for spheres beside the wall the CPU's WallLift), the device sums.  A sibling of cpu.CpuSum
    with the same call."""

    backend = "cuda"

    def __init__(self, n: int, pairs: str, precision: str, scale: float, radius: float | None = None,
                 sums: str = "ordered"):
        self._cuda = cuda_module()
        self.n, self.pairs, self.precision, self.scale = int(n), pairs, precision, float(scale)
        self.layout = Layout(self.n, precision)
        self.one = self.layout.one
        self._dtype = np.float32 if self.layout.mixed else np.float64
        # point forces pass a placeholder radius's constants: one kernel signature, never read there
        self._c = rpy_constants(0.1 if radius is None else radius, self._dtype)
        self.lift = WallLift(self.n, radius, self._dtype) if radius is not None and pairs == "wall" else None
        self._host = np.zeros((8, self.n), dtype=self._dtype)  # lo rows stay zero in float64
        self._host[7] = 1.0  # the damping row: 1 unless a sphere is within a of the wall
        self._device = self._cuda.to_device(self._host)
        self._out = self._cuda.device_array((self.n, 3), dtype=np.float64)
        self._sum = _build(pairs == "wall", self.layout.mixed, radius is not None)
        self._blocks = (self.n + TILE - 1) // TILE
        # each unordered wall pair once (point forces only; make_kernel checks, as for the CPU's)
        self.reciprocal = check_sums(sums).reciprocal_wall(pairs, radius)
        if self.reciprocal:
            self._pair_kernels = _build_reciprocal(self.layout.mixed)
            tiles = tile_pairs(self.n)
            self._tiles = self._cuda.to_device(tiles)
            self._part = self._cuda.device_array(((self.n + RTILE - 1) // RTILE, 3, self.n), dtype=np.float64)

    def __call__(self, pos: np.ndarray, out: np.ndarray) -> np.ndarray:
        self.load(pos)
        self.launch()
        self._out.copy_to_host(out.reshape(self.n, 3))
        return out

    def load(self, pos: np.ndarray) -> None:
        """The positions, centred and split on the host, into the device's coordinate rows."""
        p = pos.reshape(self.n, 3)
        if self.lift is not None:
            p = self.lift(p)
        x, xl, y, yl, z, zl, zabs = self.layout(p)
        h = self._host
        h[0], h[2], h[4], h[6] = x, y, z, zabs
        if xl is not None:
            h[1], h[3], h[5] = xl, yl, zl
        if self.lift is not None:
            h[7] = self.lift.w
        self._device.copy_to_device(h)

    def launch(self) -> None:
        """The sum of the loaded positions into the device's velocity array, without copies (asynchronous: a
        timing synchronizes after it)."""
        if self.reciprocal:
            pair, total = self._pair_kernels
            pair[self._tiles.shape[1], RTILE](self._device, self.one, self._tiles, self._part)
            total[self._blocks, TILE](self._device, self._part, self.scale, self._out)
        else:
            self._sum[self._blocks, TILE](self._device, self.one, self._c, self.scale, self._out)
