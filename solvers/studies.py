"""One type for every ensemble study: a grid of cells, each one store of drops, and the order they fill in.

The statistical work-precision study (study.py), the model ladder (ladder_study.py), the particle-number
study (large_n.py) and the finite-size study (finite_size.py) differ in what a cell is (an integrator
setting, a wall rung, a size, a radius rule) and share everything else, decided here once:

- a cell has a `name`, a store `path(root)`, its drops `specs(seeds, **kw)` (seeds None: the cell's own
  count) and a `stage` (0 unless it says otherwise);
- the plan runs the stages in order; within a stage the cells fill in interleaved rounds of `round` seeds
  (every cell has the round's seeds at every h/D before any starts the next), or, with round None, each
  cell whole in turn; a run cut short thus leaves whole rounds, and the caller's registry order decides
  the order within a round;
- one stream of drops for the whole plan (ensemble.run_plan): one pool, each drop into its cell's store,
  resumable, each store refusing drops of other settings;
- a cell whose store lies outside the root (a committed reference such as results/ensemble_300, read from the
  repository: paths.committed) is an input: read by the report, never planned, so a run writes only under
  its root;
- the arithmetic the drops are computed in (`target`: the store target, so that any drop can be rerun bit
  for bit on an AVX2 host).

The prose and figures of each study live with its report module (solvers/report/).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, Sequence

from ._jit import STORE_TARGET
from .integrators.control import Tolerance
from .paths import under
from .validation import InputError
from .ensemble import run_plan
from .limits import check_plan

# The paper's protocol as the studies whose cells are not integrator settings run it: ode113 at the paper's
# rtol 1e-3 / atol 1e-6 in mixed precision (the work-precision study's cell ode113_rtol1e-3_mixed, equivalent
# to float64 within its margins: README "Which setting reproduces the statistics").
PROTOCOL_METHOD = "ode113"
PROTOCOL_CONTROL = Tolerance()
PROTOCOL_PRECISION = "mixed"
ROUND = 25  # seeds per interleaved round


class StudyCell(Protocol):
    name: str

    def path(self, root: Path) -> Path: ...

    def specs(self, seeds: int | None = None, **spec_kw) -> list: ...


@dataclass(frozen=True)
class Study:
    name: str  # as the command line names it
    root: Path  # where its stores go unless told otherwise
    cells: tuple  # registry order: the order within a round
    round: int | None = ROUND  # None: each cell whole, in turn
    target: str | None = STORE_TARGET  # None: the arithmetic of the process that runs it

    def named(self, names: Sequence[str] | None) -> list:
        """The cells of these names, in the order asked (None or empty: every cell, in registry order)."""
        if not names:
            return list(self.cells)
        by = {c.name: c for c in self.cells}
        unknown = [n for n in names if n not in by]
        if unknown:
            raise InputError(f"unknown {', '.join(unknown)}; the {self.name} cells are {', '.join(by)}")
        return [by[n] for n in dict.fromkeys(names)]

    def plan(self, cells=None, seeds: int | None = None, root: Path | None = None, **spec_kw) -> list:
        """(store, spec) pairs: stage by stage, each stage's cells interleaved by rounds of seeds."""
        root = self.root if root is None else Path(root)
        cells = self.writable(self.cells if cells is None else cells, root)
        out = []
        for stage in sorted({getattr(c, "stage", 0) for c in cells}):
            per_cell = [(c.path(root), c.specs(seeds, **spec_kw)) for c in cells if getattr(c, "stage", 0) == stage]
            if self.round is None:
                out += [(path, s) for path, ss in per_cell for s in ss]
                continue
            top = max((s.scene.seed for _, ss in per_cell for s in ss), default=-1) + 1
            out += [(path, s) for lo in range(0, top, self.round) for path, ss in per_cell
                    for s in ss if lo <= s.scene.seed < lo + self.round]
        return out

    def writable(self, cells, root: Path) -> list:
        """The cells whose stores lie under root: the others are inputs, read but never written."""
        return [c for c in cells if under(c.path(root), root)]

    def run(self, executor, cells=None, seeds: int | None = None, root: Path | None = None, progress: bool = True,
            **spec_kw) -> dict:
        """Run or extend every cell's store as one stream of drops; returns {cell name: counts}."""
        cells = list(self.cells if cells is None else cells)
        root = self.root if root is None else Path(root)
        plan = self.plan(cells, seeds, root, **spec_kw)
        check_plan([s for _, s in plan])  # the limits every command that runs drops goes through
        counts = run_plan(plan, executor, progress)
        return {c.name: counts[str(c.path(root))] for c in self.writable(cells, root)}
