"""Where the committed stores live: in the repository beside this package, whatever the current directory.

A study reads its reference stores (results/ensemble_300, results/large_n/N2800) from here, so a report or a
run started from another directory reads the same drops; and it never writes to them unless they lie under
the root it was given (studies.base.Study.plan)."""
from __future__ import annotations

from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[1]


def committed(path) -> Path:
    """A committed store's path: a relative one is read from the repository, not the current directory."""
    p = Path(path)
    return p if p.is_absolute() else REPOSITORY / p


def under(path, root) -> bool:
    """Whether `path` lies in `root` (both resolved: a run's --root may be relative)."""
    return Path(path).resolve().is_relative_to(Path(root).resolve())


def shown(path) -> str:
    """A path as a report prints it: relative to the repository when it lies inside (a committed report must
    not carry the path of the machine that wrote it), else as given."""
    p = Path(path)
    try:
        return p.resolve().relative_to(REPOSITORY).as_posix()
    except ValueError:
        return p.as_posix()
