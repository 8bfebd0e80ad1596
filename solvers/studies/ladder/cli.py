"""The model ladder's options and its run: `study ladder run|report`."""
from __future__ import annotations

import sys

from ...cli_common import _names, _readme_file, _status, _writable_dir, positive_int_arg
from ...ensemble import LocalExecutor, counts_line
from .cells import LADDER_SEEDS, TARGET
from .report import report


def add_arguments(sp, study) -> None:
    sp.add_argument("--seeds", type=positive_int_arg, default=LADDER_SEEDS,
                    help=f"seeds 0..S-1 per rung and h/D (default: the study's {LADDER_SEEDS})")
    sp.add_argument("--rungs", help="comma list of rungs (default: none,drift)")


def command(study, args, line: str, report_only: bool) -> int:
    rungs = study.named(_names(args.rungs, "--rungs", "rung"))
    _writable_dir(args.root, "--root")
    _readme_file(args.readme)
    counts = {}
    if not report_only:
        counts = study.run(LocalExecutor(args.workers, target=TARGET), rungs, args.seeds, args.root,
                           progress=not args.no_progress)
        for name, c in counts.items():
            print(f"{name}: {counts_line(c)}", file=sys.stderr)
    report(args.seeds, args.root, line, readme=args.readme)
    print(f"model-ladder report written to {args.root}")
    return 0 if report_only else _status(counts)
