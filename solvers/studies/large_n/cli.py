"""The particle-number study's options and its run: `study large-n run|report`."""
from __future__ import annotations

import math
import sys
from pathlib import Path

from ...cli_common import UsageError, _readme_file, _status, _writable_dir, positive_int_arg
from ...ensemble import DaskExecutor, LocalExecutor, counts_line
from ...ensemble.store import is_store
from ...integrators import Tolerance
from ...mobility import BACKENDS
from ...protocol import PAPER_T_MAX
from .cells import BASE_STORE, BY_N, ROOT, SIZES, size_cell
from .report import report, tolerance_report


def add_arguments(sp, study) -> None:
    sp.add_argument("--n", help="comma list of N (default: 1400,2800,7100; see solvers/studies/large_n/cells.py)")
    sp.add_argument("--seeds", type=positive_int_arg,
                    help="seeds 0..S-1 per size and h/D (default: each size's planned count)")
    sp.add_argument("--base",
                    help="the store holding N = 700 at these distances, or 'none' (default: results/ensemble_300)")
    sp.add_argument("--backend", metavar="NAME", default="cpu",
                    help="where the velocity sums run: %s, or package.module:Class (default: cpu)" % ", ".join(BACKENDS))
    sp.add_argument("--t-max", type=float, default=PAPER_T_MAX, help="T_k in tau (default: %g)" % PAPER_T_MAX)
    sp.add_argument("--rtol", type=float, help="ode113's rtol, atol = 1e-3 rtol (default: the paper's 1e-3 / 1e-6); "
                                               "give such a run its own --root")
    sp.add_argument("--sensitivity", action="store_true",
                    help="also run the detector variants (each drop 60 tau past break-up); give such a run its own "
                         "--root, and the store target (SUSPENSION_DROPS_TARGET) of the stores it repeats")


def _sizes(text: str | None, seeds: int | None) -> list:
    if not text:
        return list(SIZES)
    try:
        wanted = [int(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--n: {text!r} is not a comma list of integers") from None
    if len(set(wanted)) < len(wanted):
        print(f"note: --n: {text} repeats a size; each is run once", file=sys.stderr)
        wanted = list(dict.fromkeys(wanted))
    if any(n < 2 for n in wanted):
        raise UsageError(f"--n: every N must be at least 2, got {text}")
    if seeds is None and any(n not in BY_N for n in wanted):
        raise UsageError(f"--n: {text} names a size without a planned seed count; give --seeds")
    return [BY_N.get(n, size_cell(n, seeds or 1)) for n in wanted]


def command(study, args, line: str, report_only: bool) -> int:
    sizes = _sizes(args.n, args.seeds)
    if not (math.isfinite(args.t_max) and args.t_max > 0):
        raise UsageError(f"--t-max must be a positive finite number, got {args.t_max!r}")
    _writable_dir(args.root, "--root")
    _readme_file(args.readme)
    base = BASE_STORE if args.base is None else None if args.base == "none" else Path(args.base)
    if base is not None and not is_store(base):
        raise UsageError(f"--base: {base} is not a results store (no drops/ folder); give the store holding "
                         "N = 700 at these distances, or 'none'")
    if args.scheduler and args.workers is not None:
        raise UsageError("--workers is not used with --scheduler: give the Dask workers their processes")
    counts = {}
    if not report_only:
        executor = DaskExecutor(args.scheduler) if args.scheduler else LocalExecutor(args.workers, target=study.target)
        changes = {"t_max": args.t_max, "backend": args.backend, "sensitivity": args.sensitivity}
        if args.rtol is not None:  # atol = 1e-3 rtol, as the work-precision study's cells move it
            changes["control"] = Tolerance(args.rtol, 1e-3 * args.rtol)
        counts = study.run(executor, sizes, args.seeds, args.root, progress=not args.no_progress, **changes)
        for name, c in counts.items():
            print(f"{name}: {counts_line(c)}", file=sys.stderr)
    # the report covers every planned size the root holds, not only the ones this call ran
    reported = list(SIZES) + [s for s in sizes if s.n_particles not in BY_N]
    report(reported, args.root, line, base, readme=args.readme)
    if args.rtol is not None and Path(args.root).resolve() != ROOT.resolve():
        tolerance_report(sizes, args.root, line)  # against the paper's tolerance
    print(f"particle-number report written to {args.root}")
    return 0 if report_only else _status(counts)
