"""Finite size (issue 30): do RPY spheres, at the paper's two radius rules, move the statistics toward the
experiments?

Cells are (size rule, N, h/D): the paper's models I and II (mobility.SIZE_RULES) at N = 700 and 2800, at
h/D = inf and 1.77 (the experiments' nearest distance with orientations), the paper's protocol otherwise
(ode113 at rtol 1e-3 / atol 1e-6, mixed precision, T_k = 3920 tau, the detector unchanged, no detector
variants).  Seeds are those of the point-force stores they pair with: results/ensemble_300 (N = 700,
seeds 0..299) and results/large_n (N = 2800, seeds 0..49).  One store per (size, N) under
results/finite_size/; the plan runs model I at N = 700 first, then model II at N = 700, then N = 2800, each
in rounds of seeds over both distances, so a run cut short leaves whole rounds (studies.base.Study).

The margins are the ones every study here uses, declared before any cell of this study ran
(solvers/report/equivalence.py): "not distinguishable from point forces within the margin" is claimed only
where a two one-sided test passes them.
"""
from __future__ import annotations

from pathlib import Path

from ..._jit import STORE_TARGET
from ...ensemble.spec import UNIFORM_START
from ...mobility import POINT_SIZE
from ...paths import committed
from ..base import PROTOCOL_CONTROL, PROTOCOL_PRECISION, Cell
from ..base import ROUND as STUDY_ROUND

TARGET = STORE_TARGET  # as every study: any drop can be rerun bit for bit on an AVX2 host
ROOT = Path("results") / "finite_size"
SIZES = ("I", "II")  # the paper's radius rules, model I first
H_VALUES = (float("inf"), 1.77)
SEEDS = {700: 300, 2800: 50}  # per N, as the point-force stores they pair with
POINT_STORES = {700: committed("results/ensemble_300"), 2800: committed("results/large_n/N2800")}  # read only
ROUND = STUDY_ROUND
PRECISION = PROTOCOL_PRECISION
CONTROL = PROTOCOL_CONTROL


def phase(size: str, n_particles: int, stage: int = 0, start: str = UNIFORM_START) -> Cell:
    """One store: a size rule (or point forces) at one N, over H_VALUES, from the paper's uniform points, "hard"
    (no two spheres closer than 2a) or "hard-I" (model I's hard clouds); `stage` orders the phases."""
    name = f"{size}_N{n_particles}" + ("" if start == UNIFORM_START else f"_{start}")
    return Cell(name, H_VALUES, SEEDS[n_particles], n_particles=n_particles, size=size, start=start, stage=stage)


# the order the issue asks: model I at N = 700, model II at N = 700, then N = 2800, each phase complete
# before the next; then model I from non-overlapping clouds (random sequential addition at 2a), because
# the paper's uniform points leave half of model I's spheres overlapping a neighbour (README "Finite size");
# then issue 41's balanced 2 x 2 (start {uniform, hard} x model {point, spheres I}): point forces from
# exactly model I's hard clouds at N = 700, then at N = 2800 both hard cells, interleaved by rounds
SPHERE_PHASES = tuple(phase(size, n, k, start) for k, (size, n, start) in enumerate(
    (("I", 700, "uniform"), ("II", 700, "uniform"), ("I", 2800, "uniform"), ("II", 2800, "uniform"),
     ("I", 700, "hard"))))
BALANCED_PHASES = (phase(POINT_SIZE, 700, 5, "hard-I"), phase("I", 2800, 6, "hard"),
                   phase(POINT_SIZE, 2800, 6, "hard-I"))
PHASES = SPHERE_PHASES + BALANCED_PHASES
