"""The model toward the experiments' particle count (issue 14): N = 1400, 2800, 7100 at h/D = inf and 1.77.
Its cells (cells.py), its tables (n_dependence.py), its figures and page (page.py), the report that writes them
(report.py) and the tolerance check at large N (tolerance_shift.py).

    python -m solvers study large-n run [--n 1400,2800] [--seeds S] [--workers 2 | --scheduler ADDR]
    python -m solvers study large-n report
"""
from __future__ import annotations

from pathlib import Path

from ..base import Study
from . import cli
from .cells import BASE_STORE, BY_N, LARGE_N_H, ROOT, SIZES, SNAPSHOT_SEEDS, size_cell  # noqa: F401
from . import report as _report
from .report import frames, tolerance_report  # noqa: F401


class LargeN(Study):
    help = "the particle-number study (N = 1400, 2800, 7100)"
    description = ("The paper's protocol at larger N, at h/D = inf and 1.77, resumable, each size in its own store "
                   "under --root; N = 700 comes from --base. Then n_dependence.md, power laws, the laboratory-frame "
                   "comparison and the figure in --root.")
    cli = cli
    what = "sizes'"
    scheduler = True
    page_file = "docs/large_n.md"

    def frames(self, root: Path | None = None) -> dict:
        return frames(self.cells, self.root if root is None else Path(root))

    def report(self, root: Path | None = None, command: str = "", readme: Path | None = None,
               write: bool = True) -> dict:
        return _report.report(SIZES, self.root if root is None else Path(root), command, readme=readme, write=write)


# the sizes in turn, each whole (one size's store complete before the next starts), as one stream of drops;
# computed in the arithmetic the command runs in (no store target: these stores predate it)
STUDY = LargeN("large-n", ROOT, SIZES, round=None, target=None)
