"""The finite-size study's options and its run: `study finite-size run|report`."""
from __future__ import annotations

import sys

from ...cli_common import _names, _readme_file, _status, _writable_dir, positive_int_arg
from ...ensemble import LocalExecutor, counts_line
from .cells import TARGET
from .report import report


def add_arguments(sp, study) -> None:
    sp.add_argument("--phases", help="comma list of phases (default: every phase, in this order: %s)"
                                     % ",".join(c.name for c in study.cells))
    sp.add_argument("--seeds", type=positive_int_arg,
                    help="seeds 0..S-1 per phase and h/D (default: 300 at N = 700, 50 at 2800)")


def command(study, args, line: str, report_only: bool) -> int:
    phases = study.named(_names(args.phases, "--phases", "phase"))
    _writable_dir(args.root, "--root")
    _readme_file(args.readme)
    counts = {}
    if not report_only:
        counts = study.run(LocalExecutor(args.workers, target=TARGET), phases, args.seeds, args.root,
                           progress=not args.no_progress)
        for name, c in counts.items():
            print(f"{name}: {counts_line(c)}", file=sys.stderr)
    report(args.root, line, readme=args.readme)
    print(f"finite-size report written to {args.root}")
    return 0 if report_only else _status(counts)
