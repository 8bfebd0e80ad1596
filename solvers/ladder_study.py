"""The model ladder's statistical study (issue 29): where is a cheaper wall model enough?

Cells are model rungs at a distance, not integrator settings: each rung below full images ("none",
"drift") at h/D = 30, 10 and 5, seeds 0..299, the paper's protocol otherwise (ode113 at rtol 1e-3 / atol
1e-6, mixed precision, T_k = 3920 tau, the detector unchanged).  The reference is full images on the same
seeds, which results/ensemble_300 already holds (run with the detector variants; the main outcome does not
depend on them).  One store per rung under results/model_ladder/, interleaved by rounds of seeds so that a
run cut short leaves every cell at about the same power.

The margins are declared here, before any cell ran (report/ladder.py applies them):
- MARGIN_LENGTH, MARGIN_TIME: a rung is "equivalent within the margin" at h/D where the 90 % interval of
  its shift (two one-sided tests at 5 %) lies inside +-margin for both mean (L - V0 T)/D and the geometric
  mean T.  Chosen from what the reference's spread lets 300 unpaired drops per cell show (the standard
  error of a difference is 2.9 % in L and 4.5 % in T at these distances), so that a rung that shifts
  nothing is shown equivalent with >= 80 % power: margin = (1.645 + 0.84) SE, rounded up.  They are
  comparable to the paper's own row errors (its printed Table IV errors: median 13 % in L, 10 % in T), so
  "equivalent" means that no paper-sized ensemble could tell the rung from full images.
- MARGIN_FAILED: and where the rung loses no more drops to failures than full images do, beyond this
  many percentage points (one-sided 95 % upper bound of the difference of the failed fractions,
  Agresti-Caffo).  A model without images lets a tail particle drift through the wall, which ends its drop
  (the wall is still there): a rung that does that often is not enough, whatever its L and T.  This
  criterion was written after a first 40 drops showed such crossings under "none" (8 of 40), before any
  statistic of L or T was computed; its size, 2 points, is the largest failed fraction full images show
  at any distance of results/ensemble_300 (4 of 300, 1.3 %, at h/D = 0.75), rounded up: a rung may lose as
  many drops as the paper's model loses anywhere.
- STRICT_MARGINS: the tighter margins the issue gave as its example (+-5 % L, +-8 % T), reported beside
  them; at 300 drops per cell they can be met only by shifts well under 1 %.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ._jit import STORE_TARGET
from .integrators.control import Tolerance
from .protocol import PAPER_N, PAPER_T_MAX

TARGET = STORE_TARGET  # as the work-precision study: any drop can be rerun bit for bit on an AVX2 host
ROOT = Path("results") / "model_ladder"
REFERENCE_STORE = Path("results") / "ensemble_300"  # full images, the same seeds, the paper's protocol
RUNGS = ("none", "drift")
LADDER_H = (30.0, 10.0, 5.0)
LADDER_SEEDS = 300
ROUND = 25  # seeds per interleaved round
PRECISION = "mixed"
CONTROL = Tolerance()  # the paper's rtol 1e-3 / atol 1e-6
MARGIN_LENGTH = 0.08  # relative shift of mean (L - V0 T)/D
MARGIN_TIME = 0.12  # relative shift of the geometric mean T
MARGIN_FAILED = 0.02  # absolute difference of the failed fractions
STRICT_MARGINS = (0.05, 0.08)  # (L, T)
TOST_Z = 1.6448536269514722  # one-sided 5 %: the 90 % interval


@dataclass(frozen=True)
class LadderCell:
    rung: str
    h_over_d: float

    @property
    def name(self) -> str:
        return f"{self.rung}_h{self.h_over_d:g}"


CELLS = tuple(LadderCell(r, h) for r in RUNGS for h in LADDER_H)


def store_path(rung: str, root: Path = ROOT) -> Path:
    return Path(root) / rung


def specs(rung: str, seeds: int, n_particles: int = PAPER_N, t_max: float = PAPER_T_MAX, h_values=LADDER_H):
    from .ensemble import make_specs

    return make_specs(n_particles, list(h_values), seeds, "ode113", CONTROL, t_max, precision=PRECISION,
                      snapshot_seeds=0, model=rung)


def plan(rungs, seeds: int, root: Path = ROOT, **spec_kw) -> list:
    """(store, spec) pairs, every rung's round of seeds at every h/D before the next round."""
    per = [(store_path(r, root), specs(r, seeds, **spec_kw)) for r in rungs]
    return [(path, s) for lo in range(0, seeds, ROUND) for path, rung_specs in per
            for s in rung_specs if lo <= s.scene.seed < lo + ROUND]


def run(rungs, seeds: int, executor, root: Path = ROOT, progress: bool = True, **spec_kw) -> dict:
    """Run or extend each rung's store; resumable (finished drops are kept); returns {rung: counts}."""
    from .ensemble import run_plan

    counts = run_plan(plan(rungs, seeds, root, **spec_kw), executor, progress)
    return {r: counts[str(store_path(r, root))] for r in rungs}


