"""Direct O(N^2) velocity sums for N identical point forces along -x.

Scene (DESIGN.md): wall z = 0, fluid z > 0, gravity along -x, frame moving
with the Stokes velocity V0 of one isolated particle, so the free-space self
term vanishes.  For a field particle a and a source b the x-column of the
Green tensor, times 8*pi*eta, is

    free space   G_i1(r) = delta_i1 / r + r_i r_1 / r^3,          r = r_a - r_b
    image        -G_i1(R) + 2h^2 (delta_i1/R^3 - 3 R_i R_1 / R^5)
                 - 2h (delta_i1 R_3/R^3 - delta_i3 R_1/R^3 - 3 R_i R_1 R_3 / R^5)
                 with R = r_a - (x_b, y_b, -h), h = z_b            (Blake 1971)

At a = b the image expression is exactly the wall self term -3/(4h), so the
image loop runs over all b and the Oseen loop skips b = a.  The skip is done
without a branch (r^2 is lifted by 1 and the term multiplied by 0 on the
diagonal) so that the inner loop vectorizes; two distinct particles at the
same point still give inf, never a silently finite number.

Dimensionless velocity in D/tau with lengths in D:  v = -(5 / (32 N)) * sum.
"""
from __future__ import annotations

import numpy as np
from numba import prange

from ._jit import kernel
from .validation import positions_array

__all__ = ["velocities", "point_force_velocities", "drop_scale", "free_space_sum", "wall_sum"]


def drop_scale(n: int) -> float:
    """Factor from 8*pi*eta*u/F (lengths in D) to D/tau for a force along -x."""
    return -5.0 / (32.0 * n)


@kernel(parallel=True)
def free_space_sum(pos, scale, out):
    """out[a] = scale * sum_{b != a} G(r_a - r_b) . x_hat, free space."""
    n = pos.shape[0]
    for a in prange(n):
        xa = pos[a, 0]
        ya = pos[a, 1]
        za = pos[a, 2]
        ux = 0.0
        uy = 0.0
        uz = 0.0
        for b in range(n):
            same = 1.0 if a == b else 0.0
            dx = xa - pos[b, 0]
            dy = ya - pos[b, 1]
            dz = za - pos[b, 2]
            inv = (1.0 - same) / np.sqrt(dx * dx + dy * dy + dz * dz + same)
            inv3 = inv * inv * inv
            c = dx * inv3
            ux += inv + dx * c
            uy += dy * c
            uz += dz * c
        out[a, 0] = scale * ux
        out[a, 1] = scale * uy
        out[a, 2] = scale * uz


@kernel(parallel=True)
def wall_sum(pos, scale, out):
    """out[a] = scale * sum_b [G(r_a - r_b)(b != a) + image of b] . x_hat, wall at z = 0."""
    n = pos.shape[0]
    for a in prange(n):
        xa = pos[a, 0]
        ya = pos[a, 1]
        za = pos[a, 2]
        ux = 0.0
        uy = 0.0
        uz = 0.0
        for b in range(n):
            same = 1.0 if a == b else 0.0
            dx = xa - pos[b, 0]
            dy = ya - pos[b, 1]
            h = pos[b, 2]
            dz = za - h
            rxy2 = dx * dx + dy * dy
            # Oseen part, skipped on the diagonal
            inv = (1.0 - same) / np.sqrt(rxy2 + dz * dz + same)
            inv3 = inv * inv * inv
            c = dx * inv3
            ux += inv + dx * c
            uy += dy * c
            uz += dz * c
            # image part: R = (dx, dy, za + h)
            rz = za + h
            iR = 1.0 / np.sqrt(rxy2 + rz * rz)
            iR2 = iR * iR
            iR3 = iR2 * iR
            iR5 = iR3 * iR2
            q = 3.0 * dx * iR5  # 3 R_1 / R^5
            # i-independent pieces: -G_i1 + 2h^2(-3 R_i R_1/R^5) + 2h(3 R_i R_1 R_3/R^5)
            s = -dx * iR3 - 2.0 * h * h * q + 2.0 * h * q * rz
            ux += -iR + 2.0 * h * h * iR3 - 2.0 * h * rz * iR3 + dx * s
            uy += dy * s
            uz += 2.0 * h * dx * iR3 + rz * s
        out[a, 0] = scale * ux
        out[a, 1] = scale * uy
        out[a, 2] = scale * uz


def _sum(pos: np.ndarray, wall: bool, scale: float, out: np.ndarray) -> np.ndarray:
    (wall_sum if wall else free_space_sum)(pos, scale, out)
    return out


def velocities(positions, wall: bool) -> np.ndarray:
    """Dimensionless velocities (D/tau) of N identical point forces along -x.

    positions: (N, 3) float64 in units of D, wall at z = 0 (fluid z > 0).
    wall: include Blake's image system; with False no image term is computed.
    Frame moving with V0: one particle far from walls has velocity 0, one at
    height h moves with +15/(128 h) along x.
    """
    wall = bool(wall)
    pos = positions_array(positions, wall)
    out = np.empty_like(pos)
    return _sum(pos, wall, drop_scale(pos.shape[0]), out)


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
        raise ValueError(f"force must be a finite 3-vector, got {force!r}")
    if wall and f[2] != 0.0:
        raise ValueError(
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
