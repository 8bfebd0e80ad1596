"""Finite size (issue 30, and issue 41's balanced 2 x 2): do RPY spheres, at the paper's two radius rules, move
the statistics toward the experiments, and is it the spheres' size or their start?  Its cells (cells.py), its
comparison with point forces on paired seeds and its page (report.py), the start x model design
(balanced.py).

    python -m solvers study finite-size run [--phases NAME,...] [--seeds S] [--workers 2]
    python -m solvers study finite-size report
"""
from __future__ import annotations

from pathlib import Path

from ..base import Study
from . import cli
from .cells import (BALANCED_PHASES, CONTROL, H_VALUES, PHASES, POINT_STORES, PRECISION, ROOT, ROUND,  # noqa: F401
                    SEEDS, SIZES, SPHERE_PHASES, TARGET, phase)
from . import report as _report


class FiniteSizeStudy(Study):
    help = "the finite-size study (RPY spheres, the paper's models I and II)"
    description = ("Spheres of the paper's radius rules (solvers/studies/finite_size/cells.py) at N = 700 and 2800, "
                   "h/D = inf and 1.77, resumable, on the seeds of the point-force stores they pair with; model I "
                   "at N = 700 first.")
    cli = cli
    what = "phases'"
    page_file = "docs/finite_size.md"

    def report(self, root: Path | None = None, command: str = "", readme: Path | None = None,
               write: bool = True) -> dict:
        return _report.report(self.root if root is None else Path(root), command, readme=readme, write=write)


STUDY = FiniteSizeStudy("finite-size", ROOT, PHASES, ROUND, TARGET)
