"""Machine, versions and command recorded beside every number written to results/."""
from __future__ import annotations

import datetime as _dt
import functools
import json
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

from ._jit import NATIVE_TARGET, TARGET, VECTOR_TUNING

PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "pandas", "pystokes", "dask", "distributed")


def cpu_model(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU's model: its name, and its family and model numbers where the name does not tell them (a
    drop's CPU time is comparable only with drops run on the same model).  A virtual machine may name two
    generations alike ('AMD EPYC' for Zen 1 and Zen 3), so the name alone does not identify one."""
    try:
        fields = dict(line.split(":", 1) for line in cpuinfo.read_text().split("\n\n")[0]
                      .splitlines() if ":" in line)
    except OSError:
        fields = {}
    fields = {k.strip(): v.strip() for k, v in fields.items()}
    name = fields.get("model name") or platform.processor() or "unknown"
    if "cpu family" in fields and "model" in fields:
        return f"{name} (family {fields['cpu family']}, model {fields['model']})"
    return name


UNRECORDED_ARITHMETIC = "unrecorded"  # a record older than its cpu and target fields


def native_on(cpu: str) -> str:
    """The name of a CPU's own arithmetic (no store target)."""
    return f"{NATIVE_TARGET} on {cpu}"


def arithmetic() -> str:
    """The arithmetic this process computes in, named as DropRecord.arithmetic names a drop's."""
    return TARGET if TARGET != NATIVE_TARGET else native_on(cpu_model())


def can_remake(record) -> bool:
    """Whether this process may remake a DropRecord bit for bit: it computes in the record's arithmetic, or
    the record is older than the fields that name one (then only a try tells)."""
    return record.arithmetic in (UNRECORDED_ARITHMETIC, arithmetic())


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """The commit this process runs, '-dirty' if a tracked file differed from it when first asked: asked once
    per process, so that the files a script writes (a .json before its .md) do not mark its own outputs dirty."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5,
            cwd=Path(__file__).resolve().parent,
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True,
            timeout=5, cwd=Path(__file__).resolve().parent,
        )
        return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except Exception:
        return "unknown"


def provenance(command: str | None = None) -> dict:
    """A JSON-able record: when, which command, which machine, which versions."""
    import numba

    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return {
        "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": command if command is not None else " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "git_commit": git_commit(),
        "machine": {
            "cpu": cpu_model(),
            "logical_cores": os.cpu_count(),
            "numba_threads": numba.get_num_threads(),
            "vector_tuning": VECTOR_TUNING,
            "platform": platform.platform(),
        },
        "versions": versions,
    }


def write_json(path: Path, payload: dict, command: str | None = None) -> Path:
    """Write `payload` with a `provenance` key, atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"provenance": provenance(command), **payload}
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")  # per process: concurrent runs write the same reports
    tmp.write_text(json.dumps(data, indent=2, default=float) + "\n")
    os.replace(tmp, path)
    return path


def markdown_footer(command: str | None = None) -> str:
    p = provenance(command)
    v = ", ".join(f"{k} {val}" for k, val in p["versions"].items())
    m = p["machine"]
    return (
        f"\n_Produced by `{p['command']}` at commit {p['git_commit']} on {p['date_utc']}; "
        f"{m['cpu']}, {m['logical_cores']} cores, {m['numba_threads']} Numba threads, "
        f"{m['vector_tuning']}; {v}._\n"
    )
