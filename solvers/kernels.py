"""Direct O(N^2) velocity sums for N identical point forces along -x.

Scene (README, "The model"): wall z = 0, fluid z > 0, gravity along -x, frame moving
with the Stokes velocity V0 of one isolated particle, so the free-space self
term vanishes.  For a field particle a and a source b the x-column of the
Green tensor, times 8*pi*eta, is

    free space   G_i1(r) = delta_i1 / r + r_i r_1 / r^3,          r = r_a - r_b
    image        -G_i1(R) + 2h^2 (delta_i1/R^3 - 3 R_i R_1 / R^5)
                 - 2h (delta_i1 R_3/R^3 - delta_i3 R_1/R^3 - 3 R_i R_1 R_3 / R^5)
                 with R = r_a - (x_b, y_b, -h), h = z_b            (Blake 1971)

In free space G is even in r, so free_space_sum computes each pair once and
adds it to both particles.  With a wall the image of b seen at a differs from
that of a seen at b, so wall_sum runs over all ordered pairs.  At a = b the
image expression is exactly the wall self term -3/(4h), so the image loop runs
over all b and the Oseen loop skips b = a.  The skip is done
without a branch (r^2 is lifted by 1 and the term multiplied by 0 on the
diagonal) so that the inner loop vectorizes; two distinct particles at the
same point still give inf, never a silently finite number.

Dimensionless velocity in D/tau with lengths in D:  v = -(5 / (32 N)) * sum.
"""
from __future__ import annotations

import numpy as np
from numba import prange, types, uint64
from numba.extending import overload

from ._jit import kernel
from .validation import InputError, positions_array

__all__ = ["velocities", "point_force_velocities", "drop_scale", "VelocityKernel", "PRECISIONS", "BACKENDS"]

BLOCK = 64  # pairs summed in the pair precision before adding to the float64 row sum

# The inner index is unsigned on purpose: with a signed index Numba emits its
# negative-index wraparound, LLVM cannot prove it dead, and the loop turns into
# four gathers per vector (vgatherqps) instead of contiguous loads; 20-40 %
# of the kernel's time on this machine.  tests/test_kernel_codegen.py checks
# the assembly for gathers.


def drop_scale(n: int) -> float:
    """Factor from 8*pi*eta*u/F (lengths in D) to D/tau for a force along -x."""
    return -5.0 / (32.0 * n)


def pair_diff(hi_a, lo_a, hi, lo, b):
    """Coordinate difference of particles a and b: hi_a - hi[b] in float64, or, with float32 hi/lo parts,
    (hi_a - hi[b]) + (lo_a - lo[b]) (compiled only; see PRECISIONS)."""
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
def _oseen_x(dx, dy, dz, inv):
    """x-column of the Oseen tensor (times 8 pi eta) at separation (dx, dy, dz), given inv = 1/r."""
    c = dx * inv * inv * inv
    return inv + dx * c, dy * c, dz * c


@kernel(inline="always")
def _image_x(dx, dy, rz, h, iR):
    """x-column of Blake's image of a source at height h, R = (dx, dy, rz), given iR = 1/R.

    Written without float literals (2h as h + h) so float32 stays float32.
    """
    iR2 = iR * iR
    iR3 = iR2 * iR
    t = (dx + dx + dx) * iR3 * iR2  # 3 R_1 / R^5
    hh = h + h
    s = -dx * iR3 - hh * t * (h - rz)
    return -iR + hh * iR3 * (h - rz) + dx * s, dy * s, hh * dx * iR3 + rz * s


CHUNKS = 16  # fixed partition of the free-space pairs: the sum order is the same on any thread count


@kernel(inline="always")
def _free_row(a, x, xl, y, yl, z, zl, one, part):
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
        gx, gy, gz = _oseen_x(dx, dy, dz, one / np.sqrt(dx * dx + dy * dy + dz * dz))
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
def free_space_sum(x, xl, y, yl, z, zl, one, scale, part, out):
    """out[a] = scale * sum_{b != a} G(r_a - r_b) . x_hat in free space, each pair computed once.

    x, y, z: contiguous coordinates, float64, or for mixed precision the
    float32 high parts with xl, yl, zl their float32 low parts (None for
    float64); `one` of the pair arithmetic's type (see PRECISIONS).  All sums
    in float64.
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
            _free_row(p, x, xl, y, yl, z, zl, one, pc)
            _free_row(n - 1 - p, x, xl, y, yl, z, zl, one, pc)
        if n % 2 == 1 and c == CHUNKS - 1:
            _free_row(half, x, xl, y, yl, z, zl, one, pc)
    for a in prange(n):
        sx = 0.0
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
def wall_sum(x, xl, y, yl, z, zl, zabs, one, scale, out):
    """out[a] = scale * sum_b [G(r_a - r_b)(b != a) + image of b] . x_hat, wall at z = 0.

    Coordinates as for free_space_sum (float64, or float32 high parts x, y, z with low parts xl, yl,
    zl); heights from zabs, in the pair arithmetic's type, since z is centred.
    1/r and 1/R come from two square roots and one division:
    q = 1/(sqrt(r2) sqrt(R2)), 1/r = sqrt(R2) q, 1/R = sqrt(r2) q.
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
                h = zabs[b]
                rz = ha + h
                rxy2 = dx * dx + dy * dy
                sr = np.sqrt(rxy2 + dz * dz + same)
                sR = np.sqrt(rxy2 + rz * rz)
                q = one / (sr * sR)
                gx, gy, gz = _oseen_x(dx, dy, dz, (one - same) * sR * q)
                ix, iy, iz = _image_x(dx, dy, rz, h, sr * q)
                bx += gx + ix
                by += gy + iy
                bz += gz + iz
            ux += bx
            uy += by
            uz += bz
        out[a, 0] = scale * ux
        out[a, 1] = scale * uy
        out[a, 2] = scale * uz


# "mixed": pair arithmetic in float32, summed in float64, on centred coordinates held as float32 high and low
# parts (x = hi + lo, the "float-float" positions of single-precision N-body codes).  A difference is
# (hi_a - hi_b) + (lo_a - lo_b): for a close pair far from the centre hi_a - hi_b is exact (Sterbenz), so the
# difference keeps float32 accuracy relative to itself wherever the pair is.  A first version rounded the
# centred coordinates to float32 and differenced those: good to 5e-7 on a compact drop, but once a tail
# stretches the cloud over hundreds of D the rounding, eps32 * extent, swamps the separations of close pairs
# (1e-3 to 1.5e-2 relative error on late snapshots of real runs).  Differences formed in float64 fix that too,
# at ~30 % more time; the hi/lo split costs ~10 % (results/kernel_benchmark.md).
PRECISIONS = ("float64", "mixed")


BACKENDS = ("cpu", "cuda")  # cuda: solvers/cuda_kernels.py, the same sums on an NVIDIA GPU


class VelocityKernel:
    """The fast path: positions (N, 3) or flat -> velocities, with its own SoA buffers (no allocation per call).

    backend "cpu" (default) runs the Numba CPU kernels here; "cuda" gives a CudaVelocityKernel, the
    same sums on a GPU behind the same call (an InputError where there is none).
    """

    backend = "cpu"

    def __new__(cls, n: int, wall: bool, precision: str = "float64", scale: float | None = None,
                backend: str = "cpu"):
        if backend not in BACKENDS:
            raise InputError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
        if backend == "cuda" and cls is VelocityKernel:
            from .cuda_kernels import CudaVelocityKernel

            return super().__new__(CudaVelocityKernel)  # Python then runs its __init__, once
        return super().__new__(cls)

    def __init__(self, n: int, wall: bool, precision: str = "float64", scale: float | None = None,
                 backend: str = "cpu"):
        if precision not in PRECISIONS:
            raise InputError(f"precision must be one of {', '.join(PRECISIONS)}; got {precision!r}")
        self.n, self.wall, self.precision = int(n), bool(wall), precision
        self.scale = drop_scale(self.n) if scale is None else float(scale)
        mixed = precision == "mixed"
        self.one = np.float32(1.0) if mixed else np.float64(1.0)  # the pair arithmetic's type
        self.centred = np.empty((3, self.n))
        self.hi = np.empty((4, self.n), dtype=np.float32) if mixed else None  # x, y, z, height
        self.lo = np.empty((3, self.n), dtype=np.float32) if mixed else None
        self.height = None if mixed else np.empty(self.n)
        self.part = None if self.wall else np.empty((CHUNKS, 3, self.n))

    def __call__(self, pos: np.ndarray, out: np.ndarray) -> np.ndarray:
        p = pos.reshape(self.n, 3)
        o = out.reshape(self.n, 3)
        c = self.centred
        np.subtract(p.T, p.mean(axis=0)[:, None], out=c)  # centred: float64 results as before, hi parts small
        if self.hi is None:
            np.copyto(self.height, p[:, 2])
            x, xl, y, yl, z, zl, zabs = c[0], None, c[1], None, c[2], None, self.height
        else:
            hi, lo = self.hi, self.lo
            np.copyto(hi[:3], c, casting="same_kind")
            np.subtract(c, hi[:3], out=c)  # the rounding error, exact in float64 ...
            np.copyto(lo, c, casting="same_kind")  # ... and rounded once more
            hi[3] = p[:, 2]
            x, xl, y, yl, z, zl, zabs = hi[0], lo[0], hi[1], lo[1], hi[2], lo[2], hi[3]
        self._launch(x, xl, y, yl, z, zl, zabs, o)
        return out

    def _launch(self, x, xl, y, yl, z, zl, zabs, o):
        if self.wall:
            wall_sum(x, xl, y, yl, z, zl, zabs, self.one, self.scale, o)
        else:
            free_space_sum(x, xl, y, yl, z, zl, self.one, self.scale, self.part, o)


def _sum(pos: np.ndarray, wall: bool, scale: float, out: np.ndarray, precision: str = "float64") -> np.ndarray:
    return VelocityKernel(len(pos), wall, precision, scale)(pos, out)


def velocities(positions, wall: bool, precision: str = "float64") -> np.ndarray:
    """Dimensionless velocities (D/tau) of N identical point forces along -x.

    positions: (N, 3) float64 in units of D, wall at z = 0 (fluid z > 0).
    wall: include Blake's image system; with False no image term is computed.
    Frame moving with V0: one particle far from walls has velocity 0, one at
    height h moves with +15/(128 h) along x.
    precision: "float64", or "mixed" (float32 pair arithmetic on float-float coordinates, float64 sums).
    """
    wall = bool(wall)
    pos = positions_array(positions, wall)
    out = np.empty_like(pos)
    return _sum(pos, wall, drop_scale(pos.shape[0]), out, precision)


def point_force_velocities(positions, force, eta: float = 1.0, wall: bool = True) -> np.ndarray:
    """Velocities of N point forces all equal to `force`, in physical units.

    Same sum as `velocities` (frame moving with the isolated Stokes velocity,
    self term only through the wall), u = sum T . F with T the Oseen/Blake
    tensor over 8*pi*eta.  With a wall the force must be parallel to it.
    Blake's image system is invariant under rotation about the wall normal,
    so a parallel force is rotated onto -x, summed by the fast kernel and
    rotated back.
    """
    from .validation import positive_finite

    wall = bool(wall)
    pos = positions_array(positions, wall)
    eta = positive_finite(eta, "eta")
    f = np.asarray(force, dtype=np.float64)
    if f.shape != (3,) or not np.all(np.isfinite(f)):
        raise InputError(f"force must be a finite 3-vector, got {force!r}")
    if wall and f[2] != 0.0:
        raise InputError(
            f"force must be parallel to the wall (z component 0) when wall=True, got {f.tolist()}"
        )
    out = np.empty_like(pos)
    fpar = float(np.hypot(f[0], f[1]))
    if not wall:
        fmag = float(np.linalg.norm(f))
        if fmag == 0.0:
            return np.zeros_like(pos)
        # any rotation taking -x to f/|f| works in free space
        e1 = -f / fmag
        helper = np.array([0.0, 0.0, 1.0]) if abs(e1[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e2 = np.cross(helper, e1)
        e2 /= np.linalg.norm(e2)
        e3 = np.cross(e1, e2)
        rot = np.stack([e1, e2, e3])  # rows: new axes in old coordinates
    else:
        if fpar == 0.0:
            return np.zeros_like(pos)
        fmag = fpar
        c, s = -f[0] / fpar, -f[1] / fpar  # new x axis = -f/|f|
        rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    local = np.ascontiguousarray(pos @ rot.T)
    _sum(local, wall, -fmag / (8.0 * np.pi * eta), out)
    return out @ rot
