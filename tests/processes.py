"""Finding a run's worker processes and waiting for them to go (Linux /proc; tests skip elsewhere)."""
from __future__ import annotations

import time
from pathlib import Path

HAVE_PROC = Path("/proc/self/stat").exists()


def descendants(pid: int) -> set[int]:
    """Live descendants of pid (Linux /proc), e.g. the worker processes and their resource tracker."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - out
        out |= frontier
    return out


def alive(pids) -> set[int]:
    return {p for p in pids if Path(f"/proc/{p}").exists() and "zombie" not in _state(p)}


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:", 1)[1].split("\n", 1)[0].lower()
    except (OSError, IndexError):
        return "zombie"


def wait_gone(pids, timeout: float = 10.0) -> set[int]:
    deadline = time.time() + timeout
    while alive(pids) and time.time() < deadline:
        time.sleep(0.05)
    return alive(pids)
