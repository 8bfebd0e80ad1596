"""The statistical work-precision study's cells (issue 12): one setting each, at h/D = inf and 1, in a store of
its own under results/statistics/ unless another store already holds the same drops.  The registry alone:
the comparisons and verdicts are in report.py, the charts in figures.py."""
from __future__ import annotations

import math
from pathlib import Path

from ..._jit import STORE_TARGET
from ...integrators.control import Control, FixedStep, Tolerance
from ..base import Cell

# every drop of the study in one arithmetic, whatever host a session is lent, so that any stored drop can
# be rerun bit for bit (the wall-crossing anatomy replays the failed ones).  The local executor's workers
# take it; Dask workers take theirs from their own environment (start them with _jit.TARGET_ENV set).
TARGET = STORE_TARGET
STUDY_H = (math.inf, 1.0)
STUDY_SEEDS = 300
STUDY_ROUND = 25  # seeds per round of the interleaved run (plan)
ROOT = Path("results") / "statistics"
# the single-trajectory work-precision sweep (pytest bench/test_work_precision.py), charted beside the
# study for contrast: errors of whole D by 50 tau at the paper's tolerance, where the statistics may agree
TRAJECTORY_WORK_PRECISION = Path("results") / "work_precision.json"
TRAJECTORY_SCENES = {"inf": "free", "1": "h1"}  # the study's h/D -> that sweep's scene
PAPER_CELL = "ode113_rtol1e-3_float64"  # the paper's setting (MATLAB ode113 at RelTol 1e-3, double precision)


def _cell(name: str, method: str, precision: str, control: Control, **kw) -> Cell:
    """A cell of the study: one integrator setting at STUDY_H over STUDY_SEEDS.  The fixed-step cells fill after
    the adaptive ones (stage 1: their own interleaved rounds, once the adaptive cells hold every seed): a drop
    that does not break runs to T_k at its full step count, so they cost the most per drop, and the adaptive
    cells answer the questions users ask first (rtol 1e-2, VODE-Adams, mixed precision).  Every cell still
    gets every seed; only the order changes."""
    kw.setdefault("stage", 1 if isinstance(control, FixedStep) else 0)
    return Cell(name, STUDY_H, STUDY_SEEDS, method=method, control=control, precision=precision, **kw)


CELLS = (
    _cell("ode113_rtol1e-5_float64", "ode113", "float64", Tolerance(1e-5, 1e-8)),  # the reference
    _cell("ode113_rtol1e-4_mixed", "ode113", "mixed", Tolerance(1e-4, 1e-7)),
    # another store holds these drops (run with the detector variants: the key includes them, the main outcome
    # does not depend on them)
    _cell("ode113_rtol1e-3_mixed", "ode113", "mixed", Tolerance(), store="results/ensemble_300", sensitivity=True),
    _cell("ode113_rtol1e-2_mixed", "ode113", "mixed", Tolerance(1e-2, 1e-5)),
    _cell(PAPER_CELL, "ode113", "float64", Tolerance()),  # isolates precision
    _cell("vode-adams_rtol1e-3_mixed", "vode-adams", "mixed", Tolerance()),
    _cell("vode-adams_rtol1e-2_mixed", "vode-adams", "mixed", Tolerance(1e-2, 1e-5)),
    _cell("abm4_dt0.1_mixed", "abm4", "mixed", FixedStep(0.1)),
    _cell("abm4_dt0.2_mixed", "abm4", "mixed", FixedStep(0.2)),
    # the paper's setting in the reciprocal wall sums (issue 42: each unordered pair once, another rounding):
    # beside the wall a store of its own; in free space the same sum, so the paper setting's drops
    _cell("ode113_rtol1e-3_float64_reciprocal", "ode113", "float64", Tolerance(), sums="reciprocal",
          free_from=PAPER_CELL),
    # issue 42's fewer-evaluations lever: a coarser tolerance in float64, in the reciprocal sums (shown
    # equivalent above); atol = 1e-3 rtol as every cell here.  Stage 2: after every cell before them
    _cell("ode113_rtol2e-3_float64_reciprocal", "ode113", "float64", Tolerance(2e-3, 2e-6), sums="reciprocal",
          stage=2),
    _cell("ode113_rtol5e-3_float64_reciprocal", "ode113", "float64", Tolerance(5e-3, 5e-6), sums="reciprocal",
          stage=2),
    # issue 42's PEC lever: ode113's method with one evaluation per step (the predicted point's slope kept), at
    # the paper's tolerance in the reciprocal sums.  Stage 3: after every cell before it
    _cell("ode113-pec_rtol1e-3_float64_reciprocal", "ode113-pec", "float64", Tolerance(), sums="reciprocal",
          stage=3),
    # issue 42's mixed reciprocal sum (float32 tiles, rsqrt: cpu_tiles.wall_sum_reciprocal_tiles), a new arithmetic
    # beside the wall.  At the paper's tolerance its free-space drops are the mixed cell's (the same free sum,
    # the same keys: hence the detector variants); at the coarser tolerance a store of its own.  Stage 4
    _cell("ode113_rtol1e-3_mixed_reciprocal", "ode113", "mixed", Tolerance(), sums="reciprocal", sensitivity=True,
          free_from="results/ensemble_300", stage=4),
    _cell("ode113_rtol2e-3_mixed_reciprocal", "ode113", "mixed", Tolerance(2e-3, 2e-6), sums="reciprocal",
          stage=4),
    # issue 42's float32 tiles in free space too (the "tiles" sums: cpu_tiles.free_sum_tiles), at the paper's
    # tolerance.  Beside the wall the tiles are the mixed reciprocal sum, so its h/D = 1 drops must repeat
    # ode113_rtol1e-3_mixed_reciprocal's bit for bit (hence the same detector variants); the new arithmetic is
    # its free space.  Stage 5
    _cell("ode113_rtol1e-3_mixed_tiles", "ode113", "mixed", Tolerance(), sums="tiles", sensitivity=True, stage=5),
)
REFERENCE = CELLS[0].name
BY_NAME = {c.name: c for c in CELLS}
# The `fast` preset's setting: the cheapest cell (median evaluations per drop) that the study shows equivalent to the
# reference within the declared margins.  Written from that verdict, never before it: a test holds it to the
# committed verdicts.csv and cells.csv (fastest_equivalent).
# (issue 42: from ode113_rtol1e-3_mixed to the coarser float64 tolerance in the reciprocal sums, once both
# new cells held every drop and the verdict named it)
FAST_CELL = "ode113_rtol2e-3_float64_reciprocal"
# The `paper` preset's setting: the paper's own (PAPER_CELL) in the cheaper wall sum, once the study showed that
# cell equivalent to the reference within the declared margins (a test holds it to the committed
# cell_verdicts.csv).  Only the rounding of the wall sum differs from PAPER_CELL.
# (issue 42: the reciprocal sum visits each unordered pair once; ordered stays a flag away, --sums ordered)
PAPER_PRESET_CELL = "ode113_rtol1e-3_float64_reciprocal"


# The run order (the study's Study, in __init__.py): every cell has the round's seeds at both h/D before any
# cell starts the next round: the study takes many sessions, and a run cut short (or drained) then leaves every
# cell at about the same power, not the first cells full and the last empty.  Within a round the cells go in
# registry order, the reference first.
