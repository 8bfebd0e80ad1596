"""The model ladder's statistical study (issue 29): where is a cheaper wall model enough?

Cells are model rungs at a distance, not integrator settings: each rung below full images ("none",
"drift") at h/D = 30, 10 and 5, seeds 0..299, the paper's protocol otherwise (ode113 at rtol 1e-3 / atol
1e-6, mixed precision, T_k = 3920 tau, the detector unchanged).  The reference is full images on the same
seeds, which results/ensemble_300 already holds (run with the detector variants; the main outcome does not
depend on them).  One store per rung under results/model_ladder/, interleaved by rounds of seeds so that a
run cut short leaves every cell at about the same power.

The margins are the ones every study here uses (solvers/report/equivalence.py, declared before any cell of
this study ran): a rung is "equivalent within the margin" at h/D where its shifts of mean L and of the
geometric mean T pass two one-sided tests against them and it loses no more drops to failures than full
images beyond equivalence.MARGIN_FAILED (a model without images lets a tail particle drift through the wall, which ends
its drop: the wall is still there).  The L and T margins were committed with this module (f9acca7) before
its cells ran; the failure criterion was written after the first 40 drops showed such crossings under
"none" (8 of 40), before any statistic of L or T was computed, and its size is not fitted to these cells.
The run order (rounds of ROUND seeds over every rung and h/D) is studies.base.Study's.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..._jit import STORE_TARGET
from ...paths import committed
from ..base import PROTOCOL_CONTROL, PROTOCOL_PRECISION, Cell
from ..base import ROUND as STUDY_ROUND

TARGET = STORE_TARGET  # as the work-precision study: any drop can be rerun bit for bit on an AVX2 host
ROOT = Path("results") / "model_ladder"
REFERENCE_STORE = committed("results/ensemble_300")  # full images, the same seeds, the paper's protocol
RUNGS = ("none", "drift")
LADDER_H = (30.0, 10.0, 5.0)
LADDER_SEEDS = 300
ROUND = STUDY_ROUND
PRECISION = PROTOCOL_PRECISION
CONTROL = PROTOCOL_CONTROL


@dataclass(frozen=True)
class LadderCell:
    rung: str
    h_over_d: float

    @property
    def name(self) -> str:
        return f"{self.rung}_h{self.h_over_d:g}"


# the report's rows, one per (rung, h/D): not stores (a rung's store holds every h/D)
CELLS = tuple(LadderCell(r, h) for r in RUNGS for h in LADDER_H)


# one store per rung: its drops at every h/D of the ladder
RUNG_CELLS = tuple(Cell(rung, LADDER_H, LADDER_SEEDS, model=rung) for rung in RUNGS)


def store_path(rung: str, root: Path = ROOT) -> Path:
    return Path(root) / rung
