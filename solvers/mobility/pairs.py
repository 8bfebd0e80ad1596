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

Finite size (models.FiniteSize, radius a): the Rotne-Prager-Yamakawa tensor (Rotne & Prager 1969; Yamakawa
1970), with its standard overlap form for r < 2a (Rotne & Prager 1969, eq. 15), x-column times 8 pi eta:

    r >= 2a   (1 + 2a^2/(3 r^2)) delta_i1 / r + (1 - 2a^2/r^2) r_i r_1 / r^3
    r <  2a   (4/(3a)) [(1 - 9r/(32a)) delta_i1 + (3/(32a)) r_i r_1 / r]

and beside the wall Swan & Brady (2007), Phys. Fluids 19, 113306, eqs. (A5)-(A6) (the pair mobility
(1 + a^2/6 grad_a^2)(1 + a^2/6 grad_b^2) of Blake's tensor), written here as Blake's image (image_x, the
a -> 0 limit, exact) plus its a^2 and a^4 corrections (swan_brady_x); at a = b the same expression is
their self mobility, parallel 1 - 9x/16 + x^3/8 - x^5/16 and normal 1 - 9x/8 + x^3/2 - x^5/8 (x = a/h)
times 4/(3a), less the 4/(3a) of V0 (the frame, models.py).  The same formulas as libMobility's BottomWall
and RigidMultiblobsWall's single_wall mobility; ours are written for the force column along x only.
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


@kernel(inline="always")
def blake_pair_both_x(dx, dy, dz, ha, hb, one):
    """One unordered pair (a, b) of point forces beside the wall: the velocity at a from b's force and at b
    from a's, both x-columns of the full Blake tensor (Oseen plus image), from one pass.

    The full tensor is reciprocal, G(a, b) = G(b, a)^T, and with R = (dx, dy, ha + hb) the same for both
    (it depends on the heights only through their sum), image_x and oseen_x simplify with h - rz = -ha to

        sigma = 6 ha hb / R^5 - 1 / R^3,   kappa = 1 / r^3 + sigma
        X     = 1/r - 1/R - 2 ha hb / R^3 + dx^2 kappa        (the same for a and b)
        Y     = dx dy kappa                                   (the same for a and b)
        Z_a   = dx (dz / r^3 + rz sigma + 2 hb / R^3)
        Z_b   = dx (dz / r^3 - rz sigma - 2 ha / R^3)

    with (dx, dy, dz) = r_a - r_b.  About half the work of wall_pair_x twice: one 1/r, one 1/R (two square
    roots, one division) for two terms.  Coincident particles give inf, as before."""
    rz = ha + hb
    rxy2 = dx * dx + dy * dy
    sr = np.sqrt(rxy2 + dz * dz)
    sR = np.sqrt(rxy2 + rz * rz)
    q = one / (sr * sR)
    ir = sR * q
    iR = sr * q
    ir3 = ir * ir * ir
    iR2 = iR * iR
    iR3 = iR2 * iR
    hab = ha * hb
    six_hab = (hab + hab + hab) + (hab + hab + hab)
    sigma = six_hab * iR3 * iR2 - iR3
    kappa = ir3 + sigma
    t = dx * kappa
    x = ir - iR - (hab + hab) * iR3 + dx * t
    y = dy * t
    base = dz * ir3
    rs = rz * sigma
    za = dx * (base + rs + (hb + hb) * iR3)
    zb = dx * (base - rs - (ha + ha) * iR3)
    return x, y, za, zb


# The finite-size constants, one tuple in the pair arithmetic's type (no float literals in the pair code).
# Built by rpy_constants; the order is the unpacking order below.
RPY_FIELDS = ("four_a2", "two_thirds_a2", "two_a2", "k_self", "k_lin", "k_quad", "sb_a2", "sb_a4", "sb_2a2",
              "sb_10_3_a4", "sb_20_3_a4", "three", "five", "seven")


def rpy_constants(radius: float, dtype=np.float64) -> tuple:
    """The constants of rpy_x and swan_brady_x for spheres of radius a (D), each of `dtype`."""
    a = float(radius)
    a2, a4 = a * a, a ** 4
    values = (4.0 * a2, 2.0 * a2 / 3.0, 2.0 * a2, 4.0 / (3.0 * a), 3.0 / (8.0 * a2), 1.0 / (8.0 * a2),
              2.0 * a2 / 3.0, 2.0 * a4 / 3.0, 2.0 * a2, 10.0 * a4 / 3.0, 20.0 * a4 / 3.0, 3.0, 5.0, 7.0)
    return tuple(dtype(v) for v in values)


@kernel(inline="always")
def rpy_x(dx, dy, dz, r2, inv, one, c):
    """x-column of the RPY tensor (times 8 pi eta) at separation (dx, dy, dz), r2 = r^2, inv = 1/r (0 for a
    term to drop, with r2 lifted past 4a^2: the diagonal).  Far and overlap forms both computed and one
    selected by a 0/1 weight.  At r = 0 exactly (coincident spheres) the far form's inf makes the term NaN,
    which ends the run as coincident point forces do."""
    four_a2, two_thirds_a2, two_a2, k_self, k_lin, k_quad = c[0], c[1], c[2], c[3], c[4], c[5]
    inv2 = inv * inv
    inv3 = inv2 * inv
    c1_far = inv + two_thirds_a2 * inv3
    c2_far = inv3 - two_a2 * inv3 * inv2
    c1_near = k_self - k_lin * (r2 * inv)  # (4/(3a)) (1 - 9 r / (32 a))
    c2_near = k_quad * inv  # (4/(3a)) (3 / (32 a)) / r
    s = (r2 < four_a2) * (one - one + one)  # 1 where the spheres overlap, else 0, in the pair type
    far = one - s
    c1 = s * c1_near + far * c1_far  # exact for s in {0, 1}; a blend, not a branch, so the loop vectorizes
    c2 = s * c2_near + far * c2_far
    t = c2 * dx
    return c1 + t * dx, t * dy, t * dz


@kernel(inline="always")
def swan_brady_x(dx, dy, rz, iR, one, c):
    """The a^2 and a^4 terms of Swan & Brady's wall correction, x-column, R = (dx, dy, rz), iR = 1/R.

    In their variables (lengths in a, times 8 pi eta a) the column is (f1 + f2 ex^2, f2 ex ey,
    f2 ex ez + f4 ex) with e = R/R; the parts of f1, f2 and f4 of order a^0 are Blake's image (image_x), the
    rest, in D:
        f1: -(2/3)(1 - 3 ez^2) a^2/R^3 + (2/3)(1 - 5 ez^2) a^4/R^5
        f2:  2 (1 - 5 ez^2) a^2/R^3 - (10/3)(1 - 7 ez^2) a^4/R^5
        f4: -(20/3) ez a^4/R^5
    """
    sb_a2, sb_a4, sb_2a2, sb_10_3_a4, sb_20_3_a4 = c[6], c[7], c[8], c[9], c[10]
    three, five, seven = c[11], c[12], c[13]
    ex = dx * iR
    ey = dy * iR
    ez = rz * iR
    ez2 = ez * ez
    iR2 = iR * iR
    iR3 = iR2 * iR
    iR5 = iR3 * iR2
    f1 = -sb_a2 * (one - three * ez2) * iR3 + sb_a4 * (one - five * ez2) * iR5
    f2 = sb_2a2 * (one - five * ez2) * iR3 - sb_10_3_a4 * (one - seven * ez2) * iR5
    f4 = -sb_20_3_a4 * ez * iR5
    t = f2 * ex
    return f1 + t * ex, t * ey, (t * ez + f4 * ex)


@kernel(inline="always")
def rpy_wall_pair_x(dx, dy, dz, ha, h, same, one, c):
    """RPY (skipped on the diagonal, same = 1) plus Swan & Brady's image of a sphere at height h seen from
    height ha: Blake's image and its finite-size terms.  Square roots as in wall_pair_x."""
    rz = ha + h
    rxy2 = dx * dx + dy * dy
    r2 = rxy2 + dz * dz + same
    sr = np.sqrt(r2)
    sR = np.sqrt(rxy2 + rz * rz)
    q = one / (sr * sR)
    iR = sr * q
    gx, gy, gz = rpy_x(dx, dy, dz, r2, (one - same) * sR * q, one, c)
    ix, iy, iz = image_x(dx, dy, rz, h, iR)
    sx, sy, sz = swan_brady_x(dx, dy, rz, iR, one, c)
    return gx + ix + sx, gy + iy + sy, gz + iz + sz


@kernel(inline="always")
def rpy_free_x(dx, dy, dz, one, c):
    """Free-space RPY x-column of a distinct pair."""
    r2 = dx * dx + dy * dy + dz * dz
    return rpy_x(dx, dy, dz, r2, one / np.sqrt(r2), one, c)


def free_pair(dx, dy, dz, one, c):
    """The free-space pair term: Oseen for point forces (c None), RPY for spheres (compiled only)."""
    raise NotImplementedError("free_pair is only callable from compiled kernels")


@overload(free_pair, inline="always")
def _free_pair(dx, dy, dz, one, c):
    if isinstance(c, types.NoneType):
        return lambda dx, dy, dz, one, c: oseen_x(dx, dy, dz, one / np.sqrt(dx * dx + dy * dy + dz * dz))
    return lambda dx, dy, dz, one, c: rpy_free_x(dx, dy, dz, one, c)


def wall_pair(dx, dy, dz, ha, h, same, one, c):
    """The wall pair term: Oseen and Blake for point forces (c None), RPY and Swan & Brady for spheres."""
    raise NotImplementedError("wall_pair is only callable from compiled kernels")


@overload(wall_pair, inline="always")
def _wall_pair(dx, dy, dz, ha, h, same, one, c):
    if isinstance(c, types.NoneType):
        return lambda dx, dy, dz, ha, h, same, one, c: wall_pair_x(dx, dy, dz, ha, h, same, one)
    return lambda dx, dy, dz, ha, h, same, one, c: rpy_wall_pair_x(dx, dy, dz, ha, h, same, one, c)


def damped(w, b, gx, gy, gz):
    """A pair term times the source's damping w[b] (spheres nearer the wall than a), or as it is (w None)."""
    raise NotImplementedError("damped is only callable from compiled kernels")


@overload(damped, inline="always")
def _damped(w, b, gx, gy, gz):
    if isinstance(w, types.NoneType):
        return lambda w, b, gx, gy, gz: (gx, gy, gz)
    return lambda w, b, gx, gy, gz: (gx * w[b], gy * w[b], gz * w[b])


def row_end(w, a, c, ux, uy, uz):
    """A row's finished sum: as it is for point forces; for spheres times the target's damping w[a], and the
    self term's damped part, (w[a]^2 - 1) 4/(3a) along x (zero unless the sphere is within a of the wall)."""
    raise NotImplementedError("row_end is only callable from compiled kernels")


@overload(row_end, inline="always")
def _row_end(w, a, c, ux, uy, uz):
    if isinstance(w, types.NoneType):
        return lambda w, a, c, ux, uy, uz: (ux, uy, uz)

    def end(w, a, c, ux, uy, uz):
        wa = float(w[a])
        return wa * ux + (wa * wa - 1.0) * float(c[3]), wa * uy, wa * uz

    return end


@kernel(inline="always")
def chunk_total(part, a, sx, scale, out):
    """out[a] = scale * (the chunks' partial sums of row a, added in chunk order to (sx, 0, 0)): the one fixed
    order, whatever the thread count.  The count is part's own (the mixed tiles' TILE_CHUNKS; on the GPU the
    reciprocal sum's tile count, cuda._build_reciprocal).  Not for
    cpu.py's sums: over their compile-time CHUNKS LLVM orders the adds otherwise, and their stored drops
    rerun bit for bit only with that order (cpu._chunk_total)."""
    sy = 0.0
    sz = 0.0
    for c in range(part.shape[0]):
        sx += part[c, 0, a]
        sy += part[c, 1, a]
        sz += part[c, 2, a]
    out[a, 0] = scale * sx
    out[a, 1] = scale * sy
    out[a, 2] = scale * sz
