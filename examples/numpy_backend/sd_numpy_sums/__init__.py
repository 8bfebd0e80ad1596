"""A backend plugin for suspension-drops: the point-force pair sums written as NumPy array expressions.

A deliberately different summation from the built-in Numba kernels (all N x N pairs at once, summed by NumPy's
pairwise reduction), written here from Blake's image system for a force along -x, to show what a backend
must offer: `NumpySum(n, pairs, precision, scale, radius=None)`, called as `sum(positions, out)`.
"""
from __future__ import annotations

import numpy as np

__version__ = "0.1.0"


class NumpySum:
    """Velocities of N point forces along -x: scale times, for each particle a, the sum over b of the x-column of
    8 pi eta times the Oseen tensor (b != a) and, beside the wall z = 0, Blake's image of b (b = a too)."""

    precisions = ("float64",)  # what it offers; the suite checks each

    def __init__(self, n, pairs, precision, scale, radius=None, **unused):
        if radius is not None:
            raise NotImplementedError("sd_numpy_sums sums point forces only (no spheres)")
        if pairs not in ("free", "wall"):
            raise ValueError(f"pairs must be 'free' or 'wall', got {pairs!r}")
        self.n, self.wall, self.scale = int(n), pairs == "wall", float(scale)

    def __call__(self, positions, out):
        p = np.asarray(positions, dtype=float).reshape(self.n, 3)
        d = p[:, None, :] - p[None, :, :]  # x_a - y_b
        r2 = np.einsum("abk,abk->ab", d, d)
        np.fill_diagonal(r2, np.inf)  # no self term in free space (the drop's frame)
        inv_r = 1.0 / np.sqrt(r2)
        inv_r3 = inv_r ** 3
        dx = d[..., 0]
        u = np.stack([inv_r + dx * dx * inv_r3, dx * d[..., 1] * inv_r3, dx * d[..., 2] * inv_r3], axis=-1)
        if self.wall:
            u += self._images(p)
        v = out.reshape(self.n, 3)
        v[:] = self.scale * u.sum(axis=1)
        return out

    @staticmethod
    def _images(p):
        """x-column of Blake's image of source b at field point a: -G(R) + 2h d/dR_x (h R/R^3 - G_.3(R)), with
        R = x_a - (y_b1, y_b2, -h), h = y_b3."""
        h = p[None, :, 2]
        big_r = p[:, None, :] - p[None, :, :] * np.array([1.0, 1.0, -1.0])
        rx, ry, rz = big_r[..., 0], big_r[..., 1], big_r[..., 2]
        inv = 1.0 / np.sqrt(rx * rx + ry * ry + rz * rz)
        inv3, inv5 = inv ** 3, inv ** 5
        gx = np.stack([inv + rx * rx * inv3, ry * rx * inv3, rz * rx * inv3], axis=-1)  # G(R) e_x
        comps = []
        for i, ri in enumerate((rx, ry, rz)):
            d_source = (i == 0) * inv3 - 3.0 * ri * rx * inv5  # d/dR_x (R_i / R^3)
            d_g3 = -(i == 2) * rx * inv3 + (i == 0) * rz * inv3 - 3.0 * ri * rz * rx * inv5  # d/dR_x G_i3(R)
            comps.append(2.0 * h * (h * d_source - d_g3))
        return -gx + np.stack(comps, axis=-1)
