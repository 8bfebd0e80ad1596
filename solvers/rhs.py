"""Right-hand sides: dy/dt for a flat state y = positions.ravel() (x0, y0, z0, x1, ...).

A right-hand side is a callable rhs(t, y) -> new array, as SciPy expects
(SciPy's solvers keep references to returned arrays, so a fresh one is
returned).  Our own integrators call `rhs.into(t, y, out)` instead, which
writes into a buffer they own and allocates nothing.  `rhs.check_state(y)`
reports a state the geometry cannot continue from (a particle at or through
the wall), or None.
"""
from __future__ import annotations

import numpy as np

from .mobility import NEAR, POINT_FORCES, FiniteSize, PointForces, Sums, geometry_for, make_kernel


class DropRHS:
    """N identical point forces along -x, free space or beside the wall z = 0, in D and tau."""

    def __init__(self, n_particles: int, wall: bool, precision: str = "float64", backend: str = "cpu",
                 model: PointForces | FiniteSize = POINT_FORCES, sums: str = Sums.ORDERED):
        self.n = int(n_particles)
        self.geometry = geometry_for(bool(wall))
        self.model = model
        self.precision = precision
        self.backend = backend
        self.sums = sums
        self._kernel = make_kernel(self.n, self.geometry, model, precision, backend, sums=sums)

    @property
    def wall(self) -> bool:
        return self.geometry.has_wall

    def into(self, t: float, y: np.ndarray, out: np.ndarray) -> np.ndarray:
        return self._kernel(y, out)

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        return self.into(t, y, np.empty_like(y))

    def check_state(self, y: np.ndarray):
        """None, or (particle, message) when the geometry cannot go on from y (a particle at the wall)."""
        return self.geometry.check_state(y)

    def diagnose(self, y: np.ndarray):
        """After a failure: the particle nearest a boundary if it is very close, or the closest pair."""
        pos = y.reshape(self.n, 3)
        found = self.geometry.near_boundary(pos)
        if found is not None:
            return found
        if self.n > 1:
            # the closest pair by a k-d tree: O(N) memory (a dense N x N matrix is 1.2 GB at N = 7100); the
            # first particle of the pair is the lower index, as the dense argmin gave
            from scipy.spatial import cKDTree

            dist, nearest = cKDTree(pos).query(pos, k=2)
            a = int(np.argmin(dist[:, 1]))
            b = int(nearest[a, 1]) if int(nearest[a, 1]) != a else int(nearest[a, 0])  # coincident points
            d = float(np.linalg.norm(pos[a] - pos[b]))
            if d < NEAR:
                return a, f"particles {a} and {b} are {d:.3g} D apart"
        return None
