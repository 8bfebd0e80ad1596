"""The model ladder's statistical study (issue 29): where is a cheaper wall model enough?  Its cells
(cells.py), its comparison with full images, verdicts, lost drops, chart and page (report.py).

    python -m solvers study ladder run [--seeds 300] [--rungs none,drift] [--workers 2]
    python -m solvers study ladder report
"""
from __future__ import annotations

from pathlib import Path

from ..base import Study
from . import cli
from .cells import (CELLS, CONTROL, LADDER_H, LADDER_SEEDS, PRECISION, REFERENCE_STORE, ROOT, ROUND,  # noqa: F401
                    RUNG_CELLS, RUNGS, TARGET, LadderCell, store_path)
from . import report as _report
from .report import frames  # noqa: F401


class Ladder(Study):
    help = "the model-ladder study (cheaper wall models at h/D = 30, 10, 5)"
    description = ("Each wall rung below full images (solvers/studies/ladder/cells.py) at h/D = 30, 10 and 5, "
                   "resumable, against full images on the same seeds (results/ensemble_300); then the verdicts "
                   "against the margins declared in solvers/report/equivalence.py.")
    cli = cli
    what = "rungs'"
    page_file = "docs/model_ladder.md"

    def report(self, root: Path | None = None, command: str = "", readme: Path | None = None,
               seeds: int = LADDER_SEEDS, write: bool = True) -> dict:
        return _report.report(seeds, self.root if root is None else Path(root), command, readme=readme, write=write)


STUDY = Ladder("ladder", ROOT, RUNG_CELLS, ROUND, TARGET)
