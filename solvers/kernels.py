"""The public velocity functions: thin calls into the mobility interface (solvers.mobility).

    velocities(positions, wall, precision)          D/tau, forces along -x, the frame moving with V0
    point_force_velocities(positions, force, eta)   physical units, any force (parallel to the wall with one)

`VelocityKernel(n, wall, precision, scale, backend)` is `mobility.make_kernel` for the point-force model
with full images, for callers that think of the wall as a flag; new code asks make_kernel.
The pair sums themselves are in mobility/cpu.py and mobility/cuda.py, their formulas in mobility/pairs.py.
"""
from __future__ import annotations

import numpy as np

from .mobility import BACKENDS, PRECISIONS, POINT_FORCES, drop_scale, geometry_for, make_kernel
from .mobility.cpu import free_space_sum, wall_sum  # noqa: F401  (tests read their assembly)
from .validation import InputError, positions_array, positive_finite

__all__ = ["velocities", "point_force_velocities", "drop_scale", "VelocityKernel", "PRECISIONS", "BACKENDS"]


def VelocityKernel(n: int, wall: bool, precision: str = "float64", scale: float | None = None,  # noqa: N802
                   backend: str = "cpu"):
    """make_kernel for point forces with Blake's images (wall) or in free space."""
    return make_kernel(n, geometry_for(bool(wall)), POINT_FORCES, precision, backend, scale)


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
