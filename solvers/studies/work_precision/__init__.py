"""The statistical work-precision study (issue 12): which method, tolerance and precision reproduce the
statistics, and at what cost.

One registry of cells (cells.py), each one integrator setting run at h/D = inf and 1 over seeds 0..299 into its
own resumable store under results/statistics/, except where another store already holds the same drops (the
ode113 rtol 1e-3 mixed cell is the 300-seed ensemble's rows: computed once).  `run` runs or extends every cell;
`report` (report.py) compares each with the reference, draws the statistical work-precision chart
(figures.py), writes the verdict table (each cell's tests as one family) and says what is left to run.

    python -m solvers study work-precision run [--seeds 300] [--cells NAME,...] [--workers 2 | --scheduler ADDR]
    python -m solvers study work-precision report
"""
from __future__ import annotations

from pathlib import Path

from ..base import Study
from . import cli
from .cells import (BY_NAME, CELLS, FAST_CELL, PAPER_CELL, PAPER_PRESET_CELL, REFERENCE, ROOT, STUDY_H,  # noqa: F401
                    STUDY_ROUND, STUDY_SEEDS, TARGET)
from . import report as _report
from .report import fastest_equivalent, frames  # noqa: F401


class WorkPrecision(Study):
    help = "the statistical work-precision study (integrator settings at h/D = inf and 1)"
    description = ("Every cell of the study (solvers/studies/work_precision/cells.py) at h/D = inf and 1, resumable, "
                   "then cells.md, verdicts.csv and the chart in --root.")
    cli = cli
    what = "cells'"
    scheduler = True
    page_file = "docs/work_precision.md"

    def report(self, root: Path | None = None, command: str = "", readme: Path | None = None,
               seeds: int = STUDY_SEEDS, cells=None, write: bool = True) -> dict:
        root = self.root if root is None else Path(root)
        return _report.report(seeds, root, command, CELLS if cells is None else cells, readme=readme, write=write)


# Every cell has the round's seeds at both h/D before any cell starts the next round (cells.py).
STUDY = WorkPrecision("work-precision", ROOT, CELLS, STUDY_ROUND, TARGET)
