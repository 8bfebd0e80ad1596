"""One type for every ensemble study: a grid of cells, each one store of drops, and the order they fill in.

The statistical work-precision study (work_precision/), the model ladder (ladder/), the particle-number
study (large_n/) and the finite-size study (finite_size/) differ in which setting their cells vary (the
integrator, the wall rung, N, the radius rule and the start) and share everything else, decided here once:

- a cell (`Cell`, the one type) is one store of drops of one setting: a `name`, a store `path(root)`, its
  drops `specs(seeds, **changes)` (seeds None: the cell's own count; changes: fields of the cell replaced
  for this call, as a command's --t-max or --backend) and a `stage`;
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
  for bit on an AVX2 host);
- what a study offers beyond its plan (`Study`'s protocol): `frames(root)`, its drops as one frame per cell
  through the one cell reader (ensemble.frames.cut_frame); `report(root, command, readme)`, its tables,
  figures and page written from the stores; `page(root)`, the Markdown its documentation shows (the README
  block is one use of it); `status(root)`, what each cell's store holds of its plan; `compact(root)`.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import pandas as pd

from .._jit import STORE_TARGET
from ..ensemble import make_specs, run_plan
from ..ensemble.spec import UNIFORM_START
from ..ensemble.status import store_status
from ..ensemble.frames import cut_frame
from ..ensemble.store import Store, is_store
from ..integrators.control import Control, FixedStep, Tolerance
from ..limits import check_plan
from ..mobility import DEFAULT_WALL_MODEL, POINT_SIZE
from ..paths import committed, under
from ..protocol import PAPER_N, PAPER_T_MAX
from ..validation import InputError

# The paper's protocol as the studies whose cells are not integrator settings run it: ode113 at the paper's
# rtol 1e-3 / atol 1e-6 in mixed precision (the work-precision study's cell ode113_rtol1e-3_mixed, equivalent
# to float64 within its margins: README "Which setting reproduces the statistics").
PROTOCOL_METHOD = "ode113"
PROTOCOL_CONTROL = Tolerance()
PROTOCOL_PRECISION = "mixed"
ROUND = 25  # seeds per interleaved round


@dataclass(frozen=True)
class Cell:
    """One store of drops of one setting over its distances and seeds 0..seeds-1 (every study's cell)."""

    name: str
    h_values: tuple[float, ...]
    seeds: int  # the planned seeds per h/D
    n_particles: int = PAPER_N
    method: str = PROTOCOL_METHOD
    control: Control = PROTOCOL_CONTROL
    precision: str = PROTOCOL_PRECISION
    model: str = DEFAULT_WALL_MODEL  # the wall rung (mobility.WALL_MODELS)
    size: str = POINT_SIZE  # point forces, or one of the paper's radius rules
    start: str = UNIFORM_START  # the initial cloud (ensemble.spec.STARTS)
    sensitivity: bool = False  # also the detector variants (in the key; the main outcome does not depend on it)
    snapshot_seeds: int = 0  # seeds below this keep their positions around the event (pictures)
    t_max: float = PAPER_T_MAX
    backend: str = "cpu"
    sums: str = "ordered"  # how the wall sum visits the pairs (mobility.Sums)
    stage: int = 0  # the plan fills stage 0 first
    store: str | None = None  # another store holding these drops (relative to the repository root): an input
    # the store holding this cell's free-space drops (another cell's name under the same root, or a path in the
    # repository): the same drops, under the same keys, when the two differ only in what free space does not
    # see (the wall sum's order), so they are computed once; this cell's own store holds its drops at the wall
    free_from: str | None = None

    def path(self, root: Path) -> Path:
        return committed(self.store) if self.store else Path(root) / self.name

    def own_specs(self, seeds: int | None = None, **changes) -> list:
        """The drops this cell's own store is to hold (its specs less those another cell's store holds)."""
        specs = self.specs(seeds, **changes)
        return [s for s in specs if s.scene.wall] if self.free_from else specs

    def frame(self, root: Path, seeds: int | None = None, h_values=None) -> pd.DataFrame:
        """The cell's drops at h_values (None: its own) with seeds below `seeds` (None: its own count), through
        the one cell reader; its free-space drops from the free_from cell's store."""
        h_values = self.h_values if h_values is None else h_values
        seeds = self.seeds if seeds is None else seeds
        own = cut_frame(self.path(root), h_values, seeds)
        if not self.free_from:
            return own
        free = cut_frame(self._free_path(root), [h for h in h_values if h == float("inf")], seeds)
        parts = [df for df in (own, free) if not df.empty]
        return pd.concat(parts, ignore_index=True) if len(parts) > 1 else (parts[0] if parts else own)

    def _free_path(self, root: Path) -> Path:
        return committed(self.free_from) if "/" in self.free_from else Path(root) / self.free_from

    def held_keys(self, root: Path) -> set[str]:
        """The keys of the drops the cell's stores hold."""
        paths = [self.path(root)] + ([self._free_path(root)] if self.free_from else [])
        return {r["key"] for path in paths if is_store(path) for r in Store(path).stored()}

    def specs(self, seeds: int | None = None, **changes) -> list:
        """The cell's drops at seeds 0..seeds-1 (None: its own count); changes replace its fields for this call."""
        c = replace(self, **changes) if changes else self
        return make_specs(c.n_particles, list(c.h_values), c.seeds if seeds is None else seeds, c.method, c.control,
                          c.t_max, sensitivity=c.sensitivity, precision=c.precision, snapshot_seeds=c.snapshot_seeds,
                          backend=c.backend, model=c.model, size=c.size, start=c.start, sums=c.sums)

    @property
    def fixed_step(self) -> bool:
        return isinstance(self.control, FixedStep)

    @property
    def level(self) -> float:
        """The cell's accuracy knob: rtol, or dt for a fixed-step method."""
        return self.control.dt if self.fixed_step else self.control.rtol

    @property
    def label(self) -> str:
        """The knob as the charts print it."""
        return f"dt {self.level:g}" if self.fixed_step else f"rtol {self.level:g}"


@dataclass(frozen=True)
class Study:
    name: str  # as the command line names it
    root: Path  # where its stores go unless told otherwise
    cells: tuple  # registry order: the order within a round
    round: int | None = ROUND  # None: each cell whole, in turn
    target: str | None = STORE_TARGET  # None: the arithmetic of the process that runs it
    # what the command line says of it (`study NAME --help`); a study whose drops a Dask cluster may run says so
    help = ""
    description = ""
    what = "cells'"
    scheduler = False
    cli = None  # the study package's cli module: add_arguments(parser, study), command(study, args, line, report_only)
    # the documentation page rendered whole from the package's page.md (None: a page with a generated block only)
    page_file = None  # a path relative to the repository, as "docs/model_ladder.md"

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
        for stage in sorted({c.stage for c in cells}):
            per_cell = [(c.path(root), c.own_specs(seeds, **spec_kw)) for c in cells if c.stage == stage]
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

    # ---- the protocol every study offers beyond its plan; a study's package overrides frames, report, page

    def frames(self, root: Path | None = None) -> dict[str, pd.DataFrame]:
        """Each cell's drops at its distances and planned seeds (a shared store gives only those rows)."""
        root = self.root if root is None else Path(root)
        out = {c.name: c.frame(root) for c in self.cells}
        return {name: df for name, df in out.items() if not df.empty}

    def report(self, root: Path | None = None, command: str = "", readme: Path | None = None, **options) -> dict:
        """Its tables, figures and page from the stores under root; returns them, the page as "page"."""
        raise NotImplementedError(f"study {self.name} has no report")

    def add_arguments(self, parser) -> None:
        """Its own options on the command line, beside the ones every study shares (cli_common): its package's
        cli.add_arguments."""
        self.cli.add_arguments(parser, self)

    def command(self, args, line: str, report_only: bool) -> int:
        """`study NAME run|report`: check its options, run or extend its stores unless report_only, report (its
        package's cli.command)."""
        return self.cli.command(self, args, line, report_only)

    def page(self, root: Path | None = None, command: str = "") -> str:
        """The Markdown the study's documentation shows, from its stores under root (its report's page); a study
        with a page template renders it without writing a file (its report's write=False)."""
        if self.page_file:
            return self.report(root, command, write=False)["page"]
        return self.report(root, command)["page"]

    def status(self, root: Path | None = None) -> str:
        """One line per cell: how many of its planned drops its store holds, and its state."""
        root = self.root if root is None else Path(root)
        lines = [f"study {self.name} under {root}:"]
        writable = {c.name for c in self.writable(self.cells, root)}
        for cell in self.cells:
            path = cell.path(root)
            role = "" if cell.name in writable else " (a committed reference, read only)"
            planned = {s.key for s in cell.specs()}  # the cell's own seed count, every distance
            held = len(planned & cell.held_keys(root))
            state = store_status(path).splitlines()[0].split(": ", 1)[1] if is_store(path) else "no drops yet"
            lines.append(f"  {cell.name}{role}: {held} of {len(planned)} planned drops; {state}")
        return "\n".join(lines)

    def compact(self, root: Path | None = None) -> list[dict]:
        """Compact each of the study's stores under root; one with a run in flight is left, with a note."""
        root = self.root if root is None else Path(root)
        stores = [c.path(root) for c in self.writable(self.cells, root) if is_store(c.path(root))]
        if not stores:
            raise InputError(f"study {self.name}: no store under {root} to compact")
        done = []
        for path in stores:
            try:
                done.append({"store": path, **Store(path).compact()})
            except InputError as exc:
                if "in flight" not in str(exc):
                    raise
                print(f"note: {path}: left as it is ({exc})", file=sys.stderr)
        return done
