"""The study command, one handler for every study: `study NAME ACTION`.

NAME is a study of the registry (STUDIES: the work-precision study, the model ladder, finite size, the particle
number); ACTION is `run` (run or extend its stores, then write its report), `report` (the report from the
stores, no drops), `status` (what each of its stores holds) or `compact` (fold each finished store's per-drop
files into one Parquet and one npz).  The spellings before this command (`study`, `ladder`, `finite-size`,
`large-n`, each with `--report-only`) still work: `legacy_argv` reads them as the new one.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

from . import finite_size, ladder_study, large_n, study
from .cli_common import UsageError, _names, _status, _study_options, _writable_dir, _readme_file
from .ensemble.store import Store, is_store
from .finite_size import STUDY as FINITE_SIZE
from .ladder_study import LADDER_SEEDS
from .mobility import BACKENDS
from .protocol import PAPER_N, PAPER_T_MAX
from .validation import InputError
from .ensemble.status import store_status
from .report import ladder as ladder_report
from .report import finite_size as finite_size_report
from .ensemble import DaskExecutor, LocalExecutor, counts_line

ACTIONS = ("run", "report", "status", "compact")
# NAME -> the Study whose cells it runs (studies.Study), and the command's old spelling
STUDIES = {"work-precision": study.STUDY, "ladder": ladder_study.STUDY, "finite-size": finite_size.STUDY,
           "large-n": large_n.STUDY}
LEGACY = {"study": "work-precision", "ladder": "ladder", "finite-size": "finite-size", "large-n": "large-n"}


def legacy_argv(argv: list[str]) -> list[str]:
    """The command line as `study NAME ACTION ...`: `ladder ...`, `finite-size ...`, `large-n ...` and a
    `study ...` that names no study read as before (run, or report with --report-only)."""
    if not argv or argv[0] not in LEGACY:
        return argv
    if argv[0] == "study" and len(argv) > 1 and (not argv[1].startswith("-") or argv[1] in ("-h", "--help")):
        return argv  # a study named (or a name argparse will refuse, listing the study names), or help
    rest = argv[1:]
    action = "report" if "--report-only" in rest else "run"
    return ["study", LEGACY[argv[0]], action, *[a for a in rest if a != "--report-only"]]


def _common(sp, name: str, what: str, scheduler: bool = False) -> None:
    """What every study's parser has: the action, and the options every study shares, its root its Study's."""
    _action(sp)
    _study_options(sp, STUDIES[name].root, what, scheduler=scheduler)


def _action(sp) -> None:
    sp.add_argument("action", choices=ACTIONS,
                    help="run: run or extend the stores, then the report; report: the report alone; status: what "
                         "each store holds; compact: fold each finished store into records.parquet and snapshots.npz")


def add_study_parsers(sub) -> None:
    top = sub.add_parser("study", help="run, report, show or compact one study: study NAME ACTION "
                                       f"(NAME: {', '.join(STUDIES)})",
                         description="One command for every study. ACTION: " + ", ".join(ACTIONS) + ".")
    names = top.add_subparsers(dest="study", required=True, metavar="NAME", help="the study (its own --help lists its "
                                                                           "options)")
    st = names.add_parser("work-precision", help="the statistical work-precision study (solvers/study.py)",
                          description="Every cell of the study (solvers/study.py) at h/D = inf and 1, resumable, "
                                    "then cells.md, verdicts.csv and the chart in --root.")
    st.add_argument("--seeds", type=int, default=300, help="seeds 0..S-1 per cell and h/D (default: 300)")
    st.add_argument("--cells", help="comma list of cell names (default: all; see solvers/study.py)")
    _common(st, "work-precision", "cells'", scheduler=True)
    st.add_argument("--n-particles", type=int, default=PAPER_N, help="particles per drop (default: %d)" % PAPER_N)
    st.add_argument("--t-max", type=float, default=PAPER_T_MAX, help="T_k in tau (default: %g)" % PAPER_T_MAX)
    lad = names.add_parser("ladder", help="the model-ladder study (cheaper wall models at h/D = 30, 10, 5)",
                         description="Each wall rung below full images (solvers/ladder_study.py) at h/D = 30, 10 "
                                     "and 5, resumable, against full images on the same seeds (results/ensemble_300); "
                                     "then the verdicts against the margins declared in solvers/ladder_study.py.")
    lad.add_argument("--seeds", type=int, help="seeds 0..S-1 per rung and h/D (default: the study's %d)"
                                               % LADDER_SEEDS)
    lad.add_argument("--rungs", help="comma list of rungs (default: none,drift)")
    _common(lad, "ladder", "rungs'")
    fs = names.add_parser("finite-size", help="the finite-size study (RPY spheres, the paper's models I and II)",
                        description="Spheres of the paper's radius rules (solvers/finite_size.py) at N = 700 and "
                                    "2800, h/D = inf and 1.77, resumable, on the seeds of the point-force stores "
                                    "they pair with; model I at N = 700 first.")
    fs.add_argument("--phases", help="comma list of phases (default: every phase, in this order: %s)"
                                     % ",".join(c.name for c in FINITE_SIZE.cells))
    fs.add_argument("--seeds", type=int, help="seeds 0..S-1 per phase and h/D (default: 300 at N = 700, 50 at 2800)")
    _common(fs, "finite-size", "phases'")
    ln = names.add_parser("large-n", help="the particle-number study (N = 1400, 2800, 7100)",
                        description="The paper's protocol at larger N, at h/D = inf and 1.77, resumable, each size in "
                                    "its own store under --root; N = 700 comes from --base. Then n_dependence.md, "
                                    "power laws, the laboratory-frame comparison and the figure in --root.")
    ln.add_argument("--n", help="comma list of N (default: 1400,2800,7100; see solvers/large_n.py)")
    ln.add_argument("--seeds", type=int, help="seeds 0..S-1 per size and h/D (default: each size's planned count)")
    _common(ln, "large-n", "sizes'", scheduler=True)
    ln.add_argument("--base",
                    help="the store holding N = 700 at these distances, or 'none' (default: results/ensemble_300)")
    ln.add_argument("--backend", choices=tuple(BACKENDS), default="cpu", help="where the velocity sums run")
    ln.add_argument("--t-max", type=float, default=PAPER_T_MAX, help="T_k in tau (default: %g)" % PAPER_T_MAX)
    ln.add_argument("--rtol", type=float, help="ode113's rtol, atol = 1e-3 rtol (default: the paper's 1e-3 / 1e-6); "
                                               "give such a run its own --root")
    ln.add_argument("--sensitivity", action="store_true",
                    help="also run the detector variants (each drop 60 tau past break-up); give such a run its own "
                         "--root, and the store target (SUSPENSION_DROPS_TARGET) of the stores it repeats")


def run_study_command(args, command: str) -> int:
    """The one handler: status and compact the same for every study, run and report each study's own."""
    if args.action == "status":
        print(study_status(args.study, args.root))
        return 0
    if args.action == "compact":
        cells = STUDIES[args.study].writable(STUDIES[args.study].cells, args.root)
        stores = [c.path(args.root) for c in cells if is_store(c.path(args.root))]
        if not stores:
            raise UsageError(f"study {args.study}: no store under {args.root} to compact")
        return compact_stores(stores, within_study=True)
    report_only = args.action == "report" or args.report_only
    return RUNNERS[args.study](args, command, report_only)


def study_status(name: str, root: Path) -> str:
    """One line per cell: how many of its planned drops its store holds, and its state (status's first line)."""
    the_study = STUDIES[name]
    lines = [f"study {name} under {root}:"]
    writable = {c.name for c in the_study.writable(the_study.cells, root)}
    for cell in the_study.cells:
        path = cell.path(root)
        role = "" if cell.name in writable else " (a committed reference, read only)"
        planned = {s.key for s in cell.specs()}  # the cell's own seed count, every distance
        held = len(planned & {r["key"] for r in Store(path).stored()}) if is_store(path) else 0
        state = store_status(path).splitlines()[0].split(": ", 1)[1] if is_store(path) else "no drops yet"
        lines.append(f"  {cell.name}{role}: {held} of {len(planned)} planned drops; {state}")
    return "\n".join(lines)


def compact_stores(roots: list[Path], within_study: bool = False) -> int:
    """Compact each store; a study's root (a folder of stores) compacts every store in it; in a study, a
    store with a run in flight is left as it is, with a note."""
    plan = []
    for root in roots:
        if is_store(root):
            plan.append((root, within_study))
            continue
        inside = sorted(p.parent for p in root.rglob("drops") if p.is_dir() and is_store(p.parent)) if root.is_dir() else []
        if not inside:
            raise UsageError(f"{root} is not a results store (no drops/ folder and no records.parquet) and holds "
                             "none")
        plan += [(store, True) for store in inside]
    for root, in_study in plan:
        try:
            done = Store(root).compact()
        except InputError as exc:
            if not in_study or "in flight" not in str(exc):
                raise
            print(f"note: {root}: left as it is ({exc})", file=sys.stderr)
            continue
        print(f"{root}: {done['compacted']} per-drop record(s) folded in; {done['total']} drops in records.parquet")
    return 0


def _work_precision(args, command: str, report_only: bool) -> int:
    if args.scheduler and args.workers is not None:
        raise UsageError("--workers is not used with --scheduler: give the Dask workers their processes")
    cells = study.STUDY.named(_names(args.cells, "--cells", "cell name"))
    if args.seeds < 1:
        raise UsageError(f"--seeds must be a positive integer, got {args.seeds}")
    _writable_dir(args.root, "--root")
    _readme_file(args.readme)
    reference = study.BY_NAME[study.REFERENCE]
    if reference not in cells and not is_store(reference.path(args.root)):
        raise UsageError(f"--cells: every cell is compared with the reference cell {study.REFERENCE}, which "
                         f"has no drops under {args.root}; add it to --cells")
    if not report_only:
        executor = (DaskExecutor(args.scheduler) if args.scheduler
                    else LocalExecutor(args.workers, target=study.TARGET))
        counts = study.STUDY.run(executor, cells, args.seeds, args.root, progress=not args.no_progress,
                                 n_particles=args.n_particles, t_max=args.t_max)
        for name, c in counts.items():
            print(f"{name}: {counts_line(c)}", file=sys.stderr)
        for cell in cells:
            if cell.name not in counts:
                print(f"{cell.name}: read from {cell.path(args.root)}, a committed store outside --root, "
                      "never written", file=sys.stderr)
    study.report(args.seeds, args.root, command, cells, readme=args.readme)
    print(f"study report written to {args.root}")
    return 0 if report_only else _status(counts)


def _ladder(args, command: str, report_only: bool) -> int:
    rungs = ladder_study.STUDY.named(_names(args.rungs, "--rungs", "rung"))
    args.seeds = ladder_study.LADDER_SEEDS if args.seeds is None else args.seeds
    if args.seeds < 1:
        raise UsageError(f"--seeds must be a positive integer, got {args.seeds}")
    _writable_dir(args.root, "--root")
    _readme_file(args.readme)
    if not report_only:
        counts = ladder_study.STUDY.run(LocalExecutor(args.workers, target=ladder_study.TARGET), rungs,
                                        args.seeds, args.root, progress=not args.no_progress)
        for name, c in counts.items():
            print(f"{name}: {counts_line(c)}", file=sys.stderr)
    ladder_report.report(args.seeds, args.root, command, readme=args.readme)
    print(f"model-ladder report written to {args.root}")
    return 0 if report_only else _status(counts)


def _finite_size(args, command: str, report_only: bool) -> int:
    phases = finite_size.STUDY.named(_names(args.phases, "--phases", "phase"))
    if args.seeds is not None and args.seeds < 1:
        raise UsageError(f"--seeds must be a positive integer, got {args.seeds}")
    _writable_dir(args.root, "--root")
    _readme_file(args.readme)
    counts = {}
    if not report_only:
        counts = finite_size.STUDY.run(LocalExecutor(args.workers, target=finite_size.TARGET), phases,
                                       args.seeds, args.root, progress=not args.no_progress)
        for name, c in counts.items():
            print(f"{name}: {counts_line(c)}", file=sys.stderr)
    finite_size_report.report(args.root, command, readme=args.readme)
    print(f"finite-size report written to {args.root}")
    return 0 if report_only else _status(counts)


def _large_n(args, command: str, report_only: bool) -> int:
    sizes = list(large_n.SIZES)
    if args.n:
        try:
            wanted = [int(v) for v in args.n.split(",")]
        except ValueError:
            raise UsageError(f"--n: {args.n!r} is not a comma list of integers") from None
        if len(set(wanted)) < len(wanted):
            print(f"note: --n: {args.n} repeats a size; each is run once", file=sys.stderr)
            wanted = list(dict.fromkeys(wanted))
        if any(n < 2 for n in wanted):
            raise UsageError(f"--n: every N must be at least 2, got {args.n}")
        if args.seeds is None and any(n not in large_n.BY_N for n in wanted):
            raise UsageError(f"--n: {args.n} names a size without a planned seed count; give --seeds")
        sizes = [large_n.BY_N.get(n, large_n.Size(n, args.seeds or 1)) for n in wanted]
    if args.seeds is not None and args.seeds < 1:
        raise UsageError(f"--seeds must be a positive integer, got {args.seeds}")
    if not (math.isfinite(args.t_max) and args.t_max > 0):
        raise UsageError(f"--t-max must be a positive finite number, got {args.t_max!r}")
    _writable_dir(args.root, "--root")
    _readme_file(args.readme)
    base = (large_n.BASE_STORE if args.base is None else None if args.base == "none" else Path(args.base))
    if base is not None and not is_store(base):
        raise UsageError(f"--base: {base} is not a results store (no drops/ folder); give the store holding "
                         "N = 700 at these distances, or 'none'")
    if args.scheduler and args.workers is not None:
        raise UsageError("--workers is not used with --scheduler: give the Dask workers their processes")
    if not report_only:
        executor = (DaskExecutor(args.scheduler) if args.scheduler
                    else LocalExecutor(args.workers, target=large_n.STUDY.target))
        counts = large_n.STUDY.run(executor, sizes, args.seeds, args.root, progress=not args.no_progress,
                                   t_max=args.t_max, backend=args.backend, rtol=args.rtol,
                                   sensitivity=args.sensitivity)
        for name, c in counts.items():
            print(f"{name}: {counts_line(c)}", file=sys.stderr)
    # the report covers every planned size the root holds, not only the ones this call ran
    reported = list(large_n.SIZES) + [s for s in sizes if s.n_particles not in large_n.BY_N]
    large_n.report(reported, args.root, command, base, readme=args.readme)
    if args.rtol is not None and Path(args.root).resolve() != large_n.ROOT.resolve():
        large_n.tolerance_report(sizes, args.root, command)  # against the paper's tolerance
    print(f"particle-number report written to {args.root}")
    return 0 if report_only else _status(counts)


RUNNERS = {"work-precision": _work_precision, "ladder": _ladder, "finite-size": _finite_size, "large-n": _large_n}
