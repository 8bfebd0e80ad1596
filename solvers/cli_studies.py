"""The study command, one handler for every study: `study NAME ACTION`.

NAME is a study of the registry (STUDIES: the work-precision study, the model ladder, finite size, the particle
number); ACTION is `run` (run or extend its stores, then write its report), `report` (the report from the
stores, no drops), `status` (what each of its stores holds) or `compact` (fold each finished store's per-drop
files into one Parquet and one npz).  The spellings before this command (`study`, `ladder`, `finite-size`,
`large-n`, each with `--report-only`) still work: `legacy_argv` reads them as the new one.
"""
from __future__ import annotations

import sys
from pathlib import Path

from .cli_common import UsageError, _study_options
from .ensemble.store import Store, is_store
from .studies.registry import STUDIES
from .validation import InputError

ACTIONS = ("run", "report", "status", "compact")
# the command's old spellings -> the study's name (studies.registry)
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
    for name, study in STUDIES.items():
        sp = names.add_parser(name, help=study.help, description=study.description)
        _action(sp)
        study.add_arguments(sp)
        _study_options(sp, study.root, study.what, scheduler=study.scheduler)


def run_study_command(args, command: str) -> int:
    """The one handler: status and compact the same for every study (studies.base.Study), run and report each
    study's own command."""
    study = STUDIES[args.study]
    if args.action == "status":
        print(study.status(args.root))
        return 0
    if args.action == "compact":
        try:
            done = study.compact(args.root)
        except InputError as exc:
            raise UsageError(str(exc)) from None
        for d in done:
            print(f"{d['store']}: {d['compacted']} per-drop record(s) folded in; {d['total']} drops in "
                  "records.parquet")
        return 0
    return study.command(args, command, args.action == "report" or args.report_only)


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
