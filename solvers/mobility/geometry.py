"""Geometry as a value: free space, or the no-slip wall z = 0 with the fluid at z > 0.

A geometry answers the questions a right-hand side used to answer by branching on a bool: which states it
cannot continue from (a particle at or through the wall), and what to say about a state after a failure.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NEAR = 1e-3  # D: closer than this to the wall or to another particle is reported after a failure


@dataclass(frozen=True)
class FreeSpace:
    """Unbounded fluid: every state is admissible."""

    has_wall = False

    def check_state(self, y: np.ndarray):
        return None

    def near_boundary(self, pos: np.ndarray):
        return None


@dataclass(frozen=True)
class Wall:
    """The no-slip plane z = 0, fluid at z > 0 (Blake 1971).  The wall is there whatever model sums the
    velocities, so a particle reaching it ends the run even under a model that ignores the images."""

    has_wall = True

    def check_state(self, y: np.ndarray):
        """None, or (particle, message) when a particle has reached the wall."""
        z = y[2::3]
        k = int(np.argmin(z))
        if z[k] <= 0.0:
            return k, f"particle {k} reached the wall (z = {float(z[k]):.3g} D)"
        return None

    def near_boundary(self, pos: np.ndarray):
        """(particle, message) for the particle nearest the wall if it is within NEAR, else None."""
        k = int(np.argmin(pos[:, 2]))
        if pos[k, 2] < NEAR:
            return k, f"particle {k} is {float(pos[k, 2]):.3g} D from the wall"
        return None


FREE_SPACE = FreeSpace()
WALL = Wall()


def geometry_for(wall: bool):
    """The geometry a scene with (True) or without (False) the wall lives in."""
    return WALL if wall else FREE_SPACE
