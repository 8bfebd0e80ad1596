"""What every command of the command line shares: the one-line refusal, the program's name, the checks of
a directory, a worker count, a README and a study's cell list, and the exit status of a drained run."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

# the name the user typed: the console script or the module
PROG = "suspension-drops" if os.path.basename(sys.argv[0] or "") == "suspension-drops" else "python -m solvers"


DRAINED = 75  # exit status of a drained run: its report is written, some drops were not started


def _status(counts: dict) -> int:
    """0 for a run that did every drop it was asked for, DRAINED for one stopped early by SIGUSR1."""
    per = counts.values() if counts and all(isinstance(v, dict) for v in counts.values()) else [counts]
    return DRAINED if any(c.get("left") for c in per) else 0


class UsageError(Exception):
    pass


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise UsageError(message)


def _names(text: str | None, flag: str, what: str) -> list[str] | None:
    """A study's comma list of cell names: None (the option left out) for every cell; a list of no names
    ("," or "") is refused, not read as every cell."""
    if text is None:
        return None
    names = [v.strip() for v in text.split(",") if v.strip()]
    if not names:
        raise UsageError(f"{flag}: give at least one {what} (leave the option out for every {what})")
    return names


def _study_options(sp, root: Path, what: str, scheduler: bool = False) -> None:
    """The options every study command shares (studies.base.Study): where its stores go, the workers, report-only,
    the README block, the progress bar."""
    sp.add_argument("--root", type=_dir_arg, default=root,
                    help=f"where the {what} stores and the report go (default: {root})")
    sp.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    if scheduler:
        sp.add_argument("--scheduler", metavar="ADDRESS", help="send the drops to this dask.distributed scheduler")
    sp.add_argument("--report-only", action="store_true", help="no drops: rebuild the report from the stores")
    sp.add_argument("--readme", type=Path, metavar="PAGE",
                    help="also rewrite this study's generated block in PAGE (its docs page, docs/NAME.md; a "
                         "study with a page template rewrites the page whole)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")


def positive_int_arg(text: str) -> int:
    """An argparse type for a count (--seeds): a positive integer, checked once, at parsing."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _dir_arg(text: str) -> Path:
    """A directory option's value: never empty (Path("") is the current directory, written into unasked)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("give a directory name (an empty one would write into the current "
                                         "directory)")
    return Path(text)


def _check_workers(workers: int | None) -> None:
    """--workers for every command that runs drops: positive; more than the cores only shares them (the pool
    never starts more processes than there are drops to run), so say so."""
    if workers is None:
        return
    if workers < 1:
        raise UsageError(f"--workers must be a positive integer, got {workers!r}")
    cores = os.cpu_count() or 1
    if workers > cores:
        print(f"{PROG}: note: --workers {workers} is more than this machine's {cores} cores: at most one process per "
              "drop to run is started, and they share the cores (no faster than --workers "
              f"{cores})", file=sys.stderr)


def _writable_dir(path: Path, option: str) -> None:
    """--out must be a directory we can write (or creatable): say so in one line, before any work."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"{option}: {path} is a file, not a directory")
    probe = path if path.exists() else next((q for q in path.parents if q.exists()), Path("."))
    if not probe.is_dir():  # --out file/sub: a file stands where a directory would have to be made
        raise UsageError(f"{option}: {probe} is a file, so {path} cannot be made a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise UsageError(f"{option}: {probe} is not writable; choose another directory")


def _readme_file(path: Path | None) -> None:
    """--readme names an existing README whose generated block is rewritten: refuse anything else up front."""
    if path is not None and not path.is_file():
        raise UsageError(f"--readme: {path} is not a file")
