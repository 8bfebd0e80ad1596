"""The particle-number study's cells (issue 14): one store per N = 1400, 2800, 7100 at h/D = inf and 1.77,
each with the seeds it is run to on a CPU (the issue's minimums), the paper's protocol otherwise."""
from __future__ import annotations

import math
from pathlib import Path

from ...paths import committed
from ..base import Cell

LARGE_N_H = (math.inf, 1.77)  # no wall, and the experiments' h = 2 mm
ROOT = Path("results") / "large_n"
BASE_STORE = committed("results/ensemble_300")  # N = 700 at these distances: computed once
SNAPSHOT_SEEDS = 5  # per size, the seeds that keep their positions around the event (pictures at large N)


def size_cell(n_particles: int, seeds: int) -> Cell:
    """One size's store: seeds 0..seeds-1 per h/D at the paper's protocol (ode113 at rtol 1e-3 / atol 1e-6, mixed
    precision, T_k = 3920 tau).  A command may change its control (issue 31's tolerance check at large N moves
    rtol with atol = 1e-3 rtol, as the work-precision study's cells do), its backend, T_k, or run the detector
    variants (issue 31's detector check: the same seeds again, in the arithmetic that made them, so that the
    main detector's outcome is the stored one)."""
    return Cell(f"N{n_particles}", LARGE_N_H, seeds, n_particles=n_particles, snapshot_seeds=SNAPSHOT_SEEDS)


SIZES = (size_cell(1400, 100), size_cell(2800, 50), size_cell(7100, 10))
BY_N = {s.n_particles: s for s in SIZES}
