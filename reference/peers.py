"""Independent peers of the fast kernels, for benchmarks and cross-checks.

- `numpy_velocities`: the same sum, vectorized over all pairs with NumPy
  broadcasting (O(N^2) memory): the "obvious" fast-Python version.
- `pystokes_velocities`: pystokes' Rotne-Prager mobility for spheres of a small
  radius, moved to the frame of the isolated Stokes velocity.  At radius b the
  finite-size terms are O(b^2/r^2) between particles and O(b/h)^3 at the wall,
  so it agrees with point forces to about 1e-4 relative at b = 1e-4 D.
"""
from __future__ import annotations

import numpy as np


def numpy_velocities(positions: np.ndarray, wall: bool) -> np.ndarray:
    """Dimensionless drop velocities (D/tau), forces along -x, vectorized NumPy."""
    p = np.asarray(positions, dtype=float)
    n = len(p)
    d = p[:, None, :] - p[None, :, :]
    r2 = np.einsum("abk,abk->ab", d, d)
    np.fill_diagonal(r2, 1.0)
    inv = 1.0 / np.sqrt(r2)
    np.fill_diagonal(inv, 0.0)
    c = d[..., 0] * inv**3
    g = d * c[..., None]
    g[..., 0] += inv
    total = g.sum(axis=1)
    if wall:
        h = p[None, :, 2]
        R = d.copy()
        R[..., 2] = p[:, None, 2] + h
        iR = 1.0 / np.sqrt(np.einsum("abk,abk->ab", R, R))
        iR3 = iR**3
        q = 3.0 * R[..., 0] * iR3 * iR * iR
        s = -R[..., 0] * iR3 - 2.0 * h * h * q + 2.0 * h * q * R[..., 2]
        img = R * s[..., None]
        img[..., 0] += -iR + 2.0 * h * h * iR3 - 2.0 * h * R[..., 2] * iR3
        img[..., 2] += 2.0 * h * R[..., 0] * iR3
        total += img.sum(axis=1)
    return -(5.0 / (32.0 * n)) * total


class PystokesDrop:
    """pystokes' mobility for N spheres of radius `radius` (in D), as drop velocities in D/tau.

    Buffers are allocated once, so a benchmark times pystokes' own sum only.
    """

    def __init__(self, n: int, wall: bool, radius: float = 1e-4):
        import pystokes

        module = pystokes.wallBounded if wall else pystokes.unbounded
        self.n = n
        self.radius = radius
        self.rbm = module.Rbm(radius=radius, particles=n, viscosity=1.0)
        self.r = np.zeros(3 * n)
        self.force = np.zeros(3 * n)
        self.force[:n] = -1.0
        self.v = np.zeros(3 * n)

    def raw(self) -> None:
        """pystokes' own call on preloaded buffers (what a benchmark times)."""
        self.v[:] = 0.0
        self.rbm.mobilityTT(self.v, self.r, self.force)

    def load(self, positions: np.ndarray) -> None:
        p = np.asarray(positions, dtype=float)
        self.r[:] = p.T.ravel()  # pystokes stores x..., y..., z...

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        self.load(positions)
        self.raw()
        v = self.v.reshape(3, self.n).T.copy()
        v[:, 0] += 1.0 / (6.0 * np.pi * self.radius)  # to the frame of V0 = F/(6 pi eta b)
        # physical (F = eta = 1, lengths in D) -> D/tau: times 5 pi D eta/(4 N F) ... = 5*pi/(4N)
        return v * (5.0 * np.pi / (4.0 * self.n))
