"""The detector's parameters: the declared values, and the validity bound they imply (see the package's docstring)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..validation import InputError


LINK = 2.5  # link length in units of the snapshot's median nearest-neighbour distance
MIN_FRAGMENT = 0.1  # smallest fragment, as a fraction of N
BEND = 0.5  # bending amplitude (axial mode amplitude / axial thickness) that counts as "bent"
CONFIRM_TIME = 20.0  # tau a split must last to count (the drop moves ~10 D meanwhile)
MAX_GAP = 4.0  # tau: a reconnection or a bending dip this short is sampling flicker (module docstring)
SNAPSHOT_DT = 2.0  # tau between snapshots in the ensemble runs
# Sampling noise of the bending amplitude, times sqrt(N_body), measured on real runs (results/detector_gaps.md:
# ~2.2 on the initial sphere, ~3 over the early run).  The bending criterion means something only where the
# noise is at most half of BEND on a body that has kept about half the particles:
BEND_NOISE_SQRT_N = 3.0
VALID_BODY_FRACTION = 0.5
MIN_VALID_N = int(math.ceil((2 * BEND_NOISE_SQRT_N / BEND) ** 2 / VALID_BODY_FRACTION))  # 288
PRE_ONSET = 100.0  # tau before T of the earliest stored snapshot (pictures: the drop before it bends)
PATH_DT = 10.0  # tau between the points of the body's coarse path z(t) kept in each record


@dataclass(frozen=True)
class DetectorParameters:
    link: float = LINK
    min_fragment: float = MIN_FRAGMENT
    bend: float = BEND
    confirm_time: float = CONFIRM_TIME
    max_gap: float = MAX_GAP

    def __post_init__(self):
        for name in ("link", "min_fragment", "bend", "confirm_time"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a positive finite number, got {v!r}")
        if self.min_fragment >= 0.5:
            raise InputError(f"min_fragment must be < 0.5 (two fragments must fit), got {self.min_fragment!r}")
        g = self.max_gap
        if not (isinstance(g, (int, float)) and math.isfinite(g) and 0 <= g < self.confirm_time):
            raise InputError(f"max_gap must be a finite number in [0, confirm_time), got {g!r}")

    def min_size(self, n_particles: int) -> int:
        """The fewest particles a fragment may have in a drop of n_particles (at least 2)."""
        return max(2, int(math.ceil(self.min_fragment * n_particles)))


