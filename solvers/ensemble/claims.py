"""Who holds a drop: a claim file names its owner by pid, start time and boot, so that a dead, reused or
copied owner is told from a live one; and which temporary files a live writer still owns."""
from __future__ import annotations

import os
from pathlib import Path


def claim_token(path: Path) -> str | None:
    try:
        return path.read_text().strip()
    except OSError:
        return None


def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return "-"


def _start_time(pid: int) -> str:
    """The process's start in clock ticks since boot (/proc/<pid>/stat field 22): with the pid and the boot it
    names one process, where a pid alone is reused; "-" where /proc cannot say."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return "-"
    return stat.rsplit(")", 1)[1].split()[19]  # after the command name, which may hold spaces


def owner_token(pid: int | None = None) -> str:
    """"pid start boot": what a claim file holds, proof of one process on one boot."""
    pid = os.getpid() if pid is None else pid
    return f"{pid} {_start_time(pid)} {_boot_id()}"


def claim_alive(token: str | None) -> bool:
    """Whether a claim's owner is provably running: its pid alive with the same start time on this boot.  A
    bare pid (an older claim, or one typed by hand) proves nothing and is stale."""
    parts = (token or "").split()
    if len(parts) != 3 or not parts[0].isdigit():
        return False
    pid = int(parts[0])
    return alive(pid) and owner_token(pid) == token


def writer_pid(name: str) -> int | None:
    """The pid in a temporary name .<file>.<pid>.tmp[.npz]."""
    parts = name.split(".")
    for i in range(len(parts) - 1, 0, -1):
        if parts[i] == "tmp" and parts[i - 1].isdigit():
            return int(parts[i - 1])
    return None


def alive(pid: int | None) -> bool:
    if pid is None:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
