"""Command line: `tables` runs an ensemble and writes Tables III-IV and figures; `report` rewrites them from a store.

Bad input gives a one-line message on stderr and exit status 2; Ctrl-C keeps
every finished drop (re-run the same command to resume) and exits 130, SIGTERM
likewise with 143.  A run drained by SIGUSR1 (it starts no new drop and finishes
those in flight) writes its report and exits 75 (EX_TEMPFAIL: run it again to go
on), so scripts can tell it from a finished run (0).
"""
from __future__ import annotations

import argparse
import os
import shlex
import sys
import traceback
from pathlib import Path

from .cli_common import (DRAINED,  # noqa: F401  (DRAINED: the exit status tests and users read from here)
                         PROG, Parser, UsageError, _check_workers, _dir_arg, _readme_file, _writable_dir)
from .cli_benchmark import add_benchmark_parser, run_benchmark
from .cli_check import add_check_parser, run_check
from .cli_studies import add_study_parsers, compact_stores, legacy_argv, run_study_command
from .docs_pages import write_pages
from .plugins import builtins_only
from .cli_tables import (PRESETS, _h_list, _say_missing, _settings, _status,  # noqa: F401  (as tests read them)
                         add_tables_parser, run_tables)
from .ensemble.status import store_status
from .ensemble.store import Store, VIEW_FORMATS, require_store
from .report import write_report
from .report.movie import FORMATS, draw_movie, pick_drop
from .report.pictures import draw, pick
from .validation import InputError


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: the drops in flight stop, the finished ones stay in the store."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _store_input(sp) -> None:
    """The store a command reads (report, movie, pictures, status): positional, or --out as before."""
    sp.add_argument("store", nargs="?", type=_dir_arg, help="the results store directory")
    sp.add_argument("--out", type=_dir_arg, dest="out_alias", help="the same store, as an option")


def _the_store(args) -> Path:
    """The one store asked, refused in one line unless it is a store (before anything is written to it)."""
    given = list(dict.fromkeys(p for p in (args.store, args.out_alias) if p is not None))
    if not given:
        raise UsageError(f"{args.command}: give the results store directory, e.g. "
                         f"python -m solvers {args.command} runs/smoke")
    if len(given) > 1:
        raise UsageError(f"{args.command}: two stores given ({given[0]} and --out {given[1]}); give one")
    return require_store(given[0])  # the one "not a store" refusal


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    add_tables_parser(sub)
    r = sub.add_parser("report", help="write Tables III-IV and figures from an existing store",
                       description="Rewrite the tables, fits and figures of a store without running any drop.")
    _store_input(r)
    r.add_argument("--readme", type=Path, metavar="PAGE",
                   help="also rewrite this store's generated blocks in PAGE: its whole block (docs/paper.md) and its Table IV (README.md), where PAGE has them")
    r.add_argument("--format", choices=VIEW_FORMATS, default=None,
                   help="also write every drop as one flat table beside the report: drops.csv or drops.parquet "
                        "(default: none; the store is its records, and load_store reads them)")
    add_study_parsers(sub)
    mov = sub.add_parser("movie", help="draw a drop breaking up (GIF or MP4) from its stored trajectory",
                         description="One drop of a store that kept its trajectory (tables --trajectory-seeds), "
                                     "drawn frame by frame from the stored positions: the wall, the body's "
                                     "fragments coloured, the tail grey.")
    _store_input(mov)
    mov.add_argument("--key", help="the drop (its record's key); default: the first drop with a trajectory")
    mov.add_argument("--seed", type=int, help="or the drop of this seed ...")
    mov.add_argument("--h-over-d", type=float, help="... at this h/D")
    mov.add_argument("--name", default="breakup.gif", help="file name in --out, .gif or .mp4 (default: breakup.gif)")
    mov.add_argument("--fps", type=int, default=12, help="frames per second (default: 12)")
    stp = sub.add_parser("status", help="what a store holds: drops done, failed, in flight, set aside, its settings",
                         description="Counts of a results store, read without changing it: finished drops "
                                     "(broken, unbroken by T_k, failed), drops in flight (live claims), records "
                                     "set aside in corrupt/, and the store's settings.")
    _store_input(stp)
    pic = sub.add_parser("pictures", help="draw broken drops of a store around T from their stored positions")
    _store_input(pic)
    pic.add_argument("--count", type=int, default=4, help="how many drops, spread over h/D (default: 4)")
    pic.add_argument("--fragments", type=int, default=2,
                     help="only drops that broke into at least this many fragments (default: 2)")
    pic.add_argument("--key", action="append", help="draw this drop (its record's key); repeatable")
    pic.add_argument("--name", default="breakup_snapshots.png",
                     help="file name of the picture in --out (default: breakup_snapshots.png)")
    cmp = sub.add_parser("compact", help="fold a finished store's per-drop files into records.parquet and "
                                         "snapshots.npz, verified bit for bit before any file is removed",
                         description="Write every record into one zstd Parquet and every stored position into "
                                     "one npz, read both back and compare each record and array with its "
                                     "per-drop file, and only then remove the per-drop files. The store reads, "
                                     "reports and resumes as before; drops run later land as per-drop files "
                                     "until it is compacted again.")
    cmp.add_argument("stores", nargs="+", type=Path, metavar="STORE",
                     help="results store directories, or a study's root (every store in it)")
    add_check_parser(sub)
    add_benchmark_parser(sub)
    sub.add_parser("docs", help="write the documentation's generated pages: docs/cli_reference.md (every command's "
                                "--help), docs/results.md (every store under results/, complete or not), the README's "
                                "study answers and each study page rendered from its template")
    return p


MAX_PICTURES = 24  # drops drawn in one picture: more is not a picture anyone can read
PICTURE_FORMATS = (".png", ".pdf", ".svg", ".jpg")


def _picture_name(name: str) -> None:
    """--name is a plain file name in the store, with a format matplotlib writes."""
    if not name or Path(name).name != name or name in (".", ".."):
        raise UsageError(f"--name must be a plain file name inside --out (no directories), got {name!r}")
    if Path(name).suffix.lower() not in PICTURE_FORMATS:
        raise UsageError(f"--name must end in one of {', '.join(PICTURE_FORMATS)}, got {name!r}")


def main(argv=None) -> int:
    """The command line: one line on stderr for every refusal, failure or warning."""
    import warnings

    with warnings.catch_warnings():
        seen: set = set()

        def one_line(message, category, filename, lineno, file=None, line=None):  # no source path, once each
            text = f"{PROG}: note: {category.__name__}: {message}"
            if text not in seen:
                seen.add(text)
                print(text, file=sys.stderr)

        warnings.showwarning = one_line
        rc = _main(argv)
    try:
        sys.stdout.flush()  # here, not at exit: a closed pipe is then ours to handle
    except BrokenPipeError:
        return _closed_pipe()
    return rc


def _closed_pipe() -> int:
    """The reader stopped reading (| head, | true): as CLI tools do, stop quietly with 128 + SIGPIPE."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nothing left to flush at exit
    except (OSError, ValueError):
        pass
    return 141


def _negative_values(argv: list[str]) -> list[str]:
    """--h-over-d -inf as --h-over-d=-inf: argparse reads a value that starts with '-' and is not a plain
    negative number as the next option, and would answer "expected one argument"; joined, the value reaches
    the option's own check, which says what is wrong with it."""
    out: list[str] = []
    for a in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and a[:1] == "-" and a[1:2] not in ("-", "") \
                and (a[1:2].isdigit() or a[1:2] == "." or a[1:].lower().startswith(("inf", "nan"))):
            out[-1] = f"{out[-1]}={a}"
        else:
            out.append(a)
    return out


def _main(argv=None) -> int:
    argv = _negative_values(sys.argv[1:] if argv is None else list(argv))
    command = PROG + " " + " ".join(shlex.quote(a) for a in argv)
    try:
        args = build_parser().parse_args(legacy_argv(argv))  # the command as typed stays in the provenance

        if args.command in ("report", "movie", "status", "pictures"):
            args.out = _the_store(args)
        _check_workers(getattr(args, "workers", None))
        if args.command == "report":
            _writable_dir(args.out, "--out")
            _readme_file(args.readme)
            store = Store(args.out)
            if args.format is not None:
                print(f"table of every drop written to {store.export(args.format)}")
            report = write_report(store, args.out, command, readme=args.readme)
            print(f"tables and figures written to {args.out}")
            _say_missing(report, args.out)
            return 0
        if args.command == "study":
            return run_study_command(args, command)
        if args.command == "movie":
            if not args.name or Path(args.name).name != args.name or Path(args.name).suffix.lower() not in FORMATS:
                raise UsageError(f"--name must be a plain file name ending in {' or '.join(FORMATS)}, got {args.name!r}")
            if not 1 <= args.fps <= 60:
                raise UsageError(f"--fps must be between 1 and 60, got {args.fps}")
            _writable_dir(args.out, "--out")
            store = Store(args.out)
            rec = pick_drop(store.records(), args.key, args.seed, args.h_over_d)
            print(f"movie written to {draw_movie(store, rec, args.out / args.name, args.fps)}")
            return 0
        if args.command == "compact":
            return compact_stores(args.stores)
        if args.command == "check":
            return run_check(args)
        if args.command == "benchmark":
            return run_benchmark(args, command)
        if args.command == "docs":
            with builtins_only():  # the reference page is the same whatever plugins this machine has
                parser = build_parser()
            for page in write_pages(parser):
                print(f"written {page}")
            return 0
        if args.command == "status":
            print(store_status(args.out))
            return 0
        if args.command == "pictures":
            if not 1 <= args.count <= MAX_PICTURES:
                raise UsageError(f"--count must be between 1 and {MAX_PICTURES} (drops in one picture), got {args.count}")
            if args.fragments < 2:
                raise UsageError(f"--fragments must be at least 2 (a break-up has two fragments or more), "
                                 f"got {args.fragments}")
            _picture_name(args.name)
            _writable_dir(args.out, "--out")
            store = Store(args.out)
            records = store.records()
            if args.key:
                by_key = {r.key: r for r in records}
                missing = [k for k in args.key if k not in by_key]
                if missing:
                    raise UsageError(f"--key: {', '.join(missing)} not in {args.out}")
                chosen = [by_key[k] for k in args.key]
            else:
                chosen = pick(records, args.count, args.fragments)
            if not chosen:
                raise UsageError(f"--out: {args.out} holds no broken drops with stored snapshots to draw")
            print(f"pictures written to {draw(store, chosen, args.out, command, args.name)}")
            return 0
        return run_tables(args, command)
    except (UsageError, InputError) as exc:  # bad input or environment: the user can fix it
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return _closed_pipe()
    except OSError as exc:  # the environment (a full disk, a read-only store, a name too long): one line
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"{PROG}: error: {exc.strerror or exc}{where} (finished drops are kept in the store)", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print("\ninterrupted: every finished drop is in the store; run the same command again to resume",
              file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    except Exception as exc:  # a defect, or e.g. a worker killed by the system: one line, no traceback
        where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        at = f" at {Path(where.filename).name}:{where.lineno}" if where else ""
        print(f"{PROG}: failed: {exc.__class__.__name__}: {exc}{at} (an internal failure, not your input: "
              "finished drops are kept in the store, so run the same command again to resume; please report it with "
              "the command)", file=sys.stderr)
        return 1


def cli() -> None:
    """The entry point of `python -m solvers` and of the `suspension-drops` console script."""
    import signal

    signal.signal(signal.SIGTERM, _on_sigterm)  # here, not in main(): main() is also called in-process
    sys.exit(main())


if __name__ == "__main__":
    cli()
