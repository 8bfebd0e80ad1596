"""The work-precision study's options and its run: `study work-precision run|report`."""
from __future__ import annotations

import sys

from ...cli_common import UsageError, _names, _readme_file, _status, _writable_dir, positive_int_arg
from ...ensemble import DaskExecutor, LocalExecutor, counts_line
from ...ensemble.store import is_store
from ...protocol import PAPER_N, PAPER_T_MAX
from .cells import BY_NAME, REFERENCE, STUDY_SEEDS, TARGET
from .report import report


def add_arguments(sp, study) -> None:
    sp.add_argument("--seeds", type=positive_int_arg, default=STUDY_SEEDS,
                    help=f"seeds 0..S-1 per cell and h/D (default: {STUDY_SEEDS})")
    sp.add_argument("--cells", help="comma list of cell names (default: all; see solvers/studies/work_precision/"
                                    "cells.py)")
    sp.add_argument("--n-particles", type=positive_int_arg, default=PAPER_N,
                    help="particles per drop (default: %d)" % PAPER_N)
    sp.add_argument("--t-max", type=float, default=PAPER_T_MAX, help="T_k in tau (default: %g)" % PAPER_T_MAX)


def command(study, args, line: str, report_only: bool) -> int:
    if args.scheduler and args.workers is not None:
        raise UsageError("--workers is not used with --scheduler: give the Dask workers their processes")
    cells = study.named(_names(args.cells, "--cells", "cell name"))
    _writable_dir(args.root, "--root")
    _readme_file(args.readme)
    reference = BY_NAME[REFERENCE]
    if reference not in cells and not is_store(reference.path(args.root)):
        raise UsageError(f"--cells: every cell is compared with the reference cell {REFERENCE}, which "
                         f"has no drops under {args.root}; add it to --cells")
    counts = {}
    if not report_only:
        executor = DaskExecutor(args.scheduler) if args.scheduler else LocalExecutor(args.workers, target=TARGET)
        counts = study.run(executor, cells, args.seeds, args.root, progress=not args.no_progress,
                           n_particles=args.n_particles, t_max=args.t_max)
        for name, c in counts.items():
            print(f"{name}: {counts_line(c)}", file=sys.stderr)
        for cell in cells:
            if cell.name not in counts:
                print(f"{cell.name}: read from {cell.path(args.root)}, a committed store outside --root, "
                      "never written", file=sys.stderr)
    # every cell is compared with the reference: a --cells list without it still reads it (it is a store here)
    report(args.seeds, args.root, line, cells if reference in cells else [reference, *cells], readme=args.readme)
    print(f"study report written to {args.root}")
    return 0 if report_only else _status(counts)
