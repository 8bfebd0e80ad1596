"""A scene: N point forces uniform in a ball of diameter 1 (units of D), h/D from the wall.

The configuration depends on the seed only: the same N points (relative to
the drop centre) are used at every h/D, as in the paper.  A scene with
h/D = inf has no wall and its right-hand side computes no image terms.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .protocol import PAPER_T_MAX
from .mobility import POINT_FORCES, FiniteSize, PointForces
from .rhs import DropRHS
from .validation import h_over_d as _check_h, nonnegative_int, positive_finite, positive_int
from .validation import InputError

# Height given to the centre of a drop with no wall.  Irrelevant to the
# dynamics (no image terms), it keeps snapshots and pictures comparable.
FREE_SPACE_CENTRE_Z = 0.0


def ball_points(n: int, seed: int, centre=(0.0, 0.0, 0.0), exclusion: float = 0.0) -> np.ndarray:
    """N points independent and uniform in the ball of diameter 1 about `centre` (seeded, PCG64).

    The one sampler of the suite: scenes, tests and benchmarks all draw their clouds here.  With
    `exclusion` > 0 (a minimum centre distance in D, 2a for spheres of radius a) the points are placed by
    random sequential addition: candidates drawn uniformly in turn, each kept only if it lies at least
    `exclusion` from every point kept before it, until N are kept; a different cloud from the same seed.
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    if exclusion > 0.0:
        points = _sequential_addition(rng, n, float(exclusion))
    else:
        points = _uniform_ball(rng, n)
    return points if not np.any(centre) else points + np.asarray(centre, dtype=float)


def _uniform_ball(rng, n: int) -> np.ndarray:
    direction = rng.standard_normal((n, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    radius = 0.5 * rng.random(n) ** (1.0 / 3.0)
    return direction * radius[:, None]


MAX_EXCLUSION_FRACTION = 0.3  # random sequential addition jams near 0.38; stop well before its slow end


def _sequential_addition(rng, n: int, exclusion: float) -> np.ndarray:
    fraction = n * (exclusion / 2.0) ** 3 / 0.125  # volume fraction of the spheres in the ball of diameter 1
    if fraction > MAX_EXCLUSION_FRACTION:
        raise InputError(f"{n} spheres of diameter {exclusion:g} D fill {fraction:.2f} of the drop; random sequential "
                         f"addition needs at most {MAX_EXCLUSION_FRACTION:g}")
    kept = np.empty((n, 3))
    count = 0
    e2 = exclusion * exclusion
    while count < n:
        for c in _uniform_ball(rng, max(64, n - count)):
            if count == 0 or np.min(np.sum((kept[:count] - c) ** 2, axis=1)) >= e2:
                kept[count] = c
                count += 1
                if count == n:
                    break
    return kept


@dataclass(frozen=True)
class Scene:
    """One drop.  Fields: n_particles, h_over_d (> 0.5 or inf), seed, t_max (tau), exclusion (the minimum
    centre distance of the initial cloud in D; 0: the paper's uniform points)."""

    n_particles: int = 700
    h_over_d: float = float("inf")
    seed: int = 0
    t_max: float = PAPER_T_MAX
    exclusion: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "n_particles", positive_int(self.n_particles, "n_particles"))
        object.__setattr__(self, "h_over_d", _check_h(self.h_over_d))
        object.__setattr__(self, "seed", nonnegative_int(self.seed, "seed"))
        object.__setattr__(self, "t_max", positive_finite(self.t_max, "t_max"))
        e = float(self.exclusion)
        if not (e >= 0.0 and np.isfinite(e)):
            raise InputError(f"exclusion must be a finite distance >= 0 D; got {self.exclusion!r}")
        object.__setattr__(self, "exclusion", e)

    @property
    def wall(self) -> bool:
        return math.isfinite(self.h_over_d)

    @property
    def centre(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.h_over_d if self.wall else FREE_SPACE_CENTRE_Z])

    def initial_positions(self) -> np.ndarray:
        """(N, 3) float64 positions in D, wall at z = 0."""
        return ball_points(self.n_particles, self.seed, exclusion=self.exclusion) + self.centre

    def y0(self) -> np.ndarray:
        return self.initial_positions().ravel()

    def rhs(self, precision: str = "float64", backend: str = "cpu",
            model: PointForces | FiniteSize = POINT_FORCES, sums: str = "ordered") -> DropRHS:
        return DropRHS(self.n_particles, self.wall, precision, backend, model, sums)

    def label(self) -> str:
        h = "inf" if not self.wall else f"{self.h_over_d:g}"
        return f"N{self.n_particles}_h{h}_seed{self.seed}"
