"""Right-hand sides: dy/dt for a flat state y = positions.ravel() (x0, y0, z0, x1, ...).

A right-hand side is a callable rhs(t, y) -> new array, as SciPy expects
(SciPy's solvers keep references to returned arrays, so a fresh one is
returned).  Our own integrators call `rhs.into(t, y, out)` instead, which
writes into a buffer they own and allocates nothing.  `rhs.check_state(y)`
reports a state the model cannot continue from (a particle at or through
the wall), or None.
"""
from __future__ import annotations

import numpy as np

from . import kernels

NEAR = 1e-3  # D: closer than this to the wall or to another particle is reported after a failure


class DropRHS:
    """N identical point forces along -x, free space or beside the wall z = 0, in D and tau."""

    def __init__(self, n_particles: int, wall: bool, precision: str = "float64", backend: str = "cpu"):
        self.n = int(n_particles)
        self.wall = bool(wall)
        self.precision = precision
        self.backend = backend
        self._kernel = kernels.VelocityKernel(self.n, self.wall, precision, backend=backend)

    def into(self, t: float, y: np.ndarray, out: np.ndarray) -> np.ndarray:
        return self._kernel(y, out)

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        return self.into(t, y, np.empty_like(y))

    def check_state(self, y: np.ndarray):
        """None, or (particle, message) when a particle has reached the wall."""
        if not self.wall:
            return None
        z = y[2::3]
        k = int(np.argmin(z))
        if z[k] <= 0.0:
            return k, f"particle {k} reached the wall (z = {float(z[k]):.3g} D)"
        return None

    def diagnose(self, y: np.ndarray):
        """After a failure: the particle nearest the wall if it is very close, or the closest pair."""
        pos = y.reshape(self.n, 3)
        if self.wall:
            k = int(np.argmin(pos[:, 2]))
            if pos[k, 2] < NEAR:
                return k, f"particle {k} is {float(pos[k, 2]):.3g} D from the wall"
        if self.n > 1:
            d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
            np.fill_diagonal(d, np.inf)
            a, b = np.unravel_index(int(np.argmin(d)), d.shape)
            if d[a, b] < NEAR:
                return int(a), f"particles {a} and {b} are {float(d[a, b]):.3g} D apart"
        return None
