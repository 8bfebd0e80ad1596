"""`python -m solvers benchmark NAME`: run NAME's statistical work-precision cells beside the paper setting and
write the verdict against the committed reference (solvers/benchmark.py)."""
from __future__ import annotations

import sys
from pathlib import Path

from . import benchmark as bm
from .cli_check import _kind
from .cli_common import UsageError, _dir_arg, _status, _writable_dir, positive_int_arg
from .cli_tables import _h_list
from .ensemble import LocalExecutor, counts_line
from .mobility import PRECISIONS
from .provenance import markdown_footer


def _levels(text: str | None, flag: str) -> list:
    if text is None:
        return []
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"{flag} must be a comma list of numbers, got {text!r}") from None
    if not values or any(not v > 0 for v in values):
        raise UsageError(f"{flag} must list positive numbers, got {text!r}")
    return values


def add_benchmark_parser(sub) -> None:
    PRESETS = bm.PRESETS
    b = sub.add_parser("benchmark", help="the statistical verdict on a method or backend (yours too): its cells "
                                         "against the committed 300-drop reference, and its cost against ode113",
                       description="Run NAME's statistical work-precision cells on the reference seeds (resumable, "
                                   "in --out), beside ode113 rtol 1e-3 on the same seeds for the cost ratio, and "
                                   "write the verdict against results/ensemble_300 under the declared margins: "
                                   "benchmark.md, benchmark.csv, benchmark_by_h.csv and the chart.")
    b.add_argument("name", metavar="NAME", help="a method or a backend: registered, a plugin's, or package.module:Class")
    b.add_argument("--kind", choices=("backend", "method"), default=None, help="which NAME is, where it is both")
    b.add_argument("--preset", choices=tuple(PRESETS), default="quick",
                   help="; ".join(f"{k}: h/D {','.join(f'{h:g}' for h in p.h_values)}, {p.seeds} seeds, {p.says}"
                                  for k, p in PRESETS.items()) + " (default: quick)")
    b.add_argument("--rtol", metavar="LIST", help="a method's tolerances, one cell each (default: 1e-3; atol = 1e-3 rtol)")
    b.add_argument("--dt", metavar="LIST", help="a fixed-step method's steps in tau, one cell each (required there)")
    b.add_argument("--h-over-d", metavar="LIST", help="distances (default: the preset's); any the reference holds")
    b.add_argument("--seeds", type=positive_int_arg, help="seeds 0..S-1 per cell and h/D (default: the preset's)")
    b.add_argument("--precision", choices=PRECISIONS, default="float64", help="kernel arithmetic (default: float64)")
    b.add_argument("--out", type=_dir_arg, help="where the stores and the verdict go (default: runs/benchmark/NAME)")
    b.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    b.add_argument("--report-only", action="store_true", help="no drops: the verdict from the stores in --out")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_benchmark(args, command: str) -> int:
    kind = _kind(args.name, args.kind)
    preset = bm.PRESETS[args.preset]
    h_values = _h_list(args.h_over_d) if args.h_over_d else list(preset.h_values)
    seeds = args.seeds or preset.seeds
    if kind == "backend" and (args.rtol or args.dt):
        raise UsageError("benchmark: a backend runs under ode113 at rtol 1e-3; --rtol and --dt are a method's")
    levels = _levels(args.dt, "--dt") or _levels(args.rtol, "--rtol")
    out = args.out or Path("runs") / "benchmark" / args.name.replace(":", "-")
    _writable_dir(out, "--out")
    cells = bm.benchmark_cells(args.name, kind, levels, args.precision, h_values, seeds)
    counts = {}
    if not args.report_only:
        study = bm.benchmark_study(cells, out)
        counts = study.run(LocalExecutor(args.workers, target=bm.TARGET), progress=not args.no_progress)
        for name, c in counts.items():
            print(f"{name}: {counts_line(c)}", file=sys.stderr)
    table, rows = bm.verdicts(cells, out)
    text = bm.page(args.name, table, rows, command, markdown_footer(command), seeds)
    (out / "benchmark.md").write_text(text)
    rows.to_csv(out / "benchmark.csv", index=False)
    table.to_csv(out / "benchmark_by_h.csv", index=False)
    shown = [h for h in table["h_over_d"].unique() if h != "inf"] or list(table["h_over_d"].unique())
    for h in shown:
        bm.chart(table, bm.builtin_positions(h_values), out / f"benchmark_h{h}.png", h)
    print(text)
    print(f"verdict written to {out / 'benchmark.md'}")
    return _status(counts) if counts else 0
