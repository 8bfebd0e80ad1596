"""The results store: one JSON file per finished drop, written atomically, and a CSV view.

A drop's file appears complete or not at all (write to a temporary name,
fsync, rename), so a run killed at any moment leaves only whole records.
Re-running skips drops whose record exists: nothing is recomputed or
doubled.  A record that cannot be read back (truncated, corrupt, or not what
its name promises) is moved aside to `corrupt/` and reported, never read as
data, and the drop is run again.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pandas as pd

RECORD_KEYS = ("key", "status", "reason")


class Store:
    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.drops = self.root / "drops"
        self.drops.mkdir(parents=True, exist_ok=True)
        self.corrupt = self.root / "corrupt"

    def path(self, key: str) -> Path:
        return self.drops / f"{key}.json"

    def write(self, record: dict) -> Path:
        path = self.path(record["key"])
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "w") as fh:
            json.dump(record, fh, indent=1, default=_jsonable)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        return path

    def _read(self, path: Path) -> dict | None:
        try:
            rec = json.loads(path.read_text())
            if not isinstance(rec, dict) or any(k not in rec for k in RECORD_KEYS) or rec["key"] != path.stem:
                raise ValueError("record is incomplete or does not match its file name")
            return rec
        except (OSError, ValueError) as exc:
            self.corrupt.mkdir(exist_ok=True)
            dest = self.corrupt / path.name
            os.replace(path, dest)
            print(f"store: {path.name} was unreadable ({exc.__class__.__name__}: {exc}); moved to {dest}, "
                  "the drop will be run again", file=sys.stderr)
            return None

    def records(self) -> list[dict]:
        for stale in self.drops.glob(".*.tmp"):  # a writer killed mid-write
            stale.unlink(missing_ok=True)
        out = []
        for path in sorted(self.drops.glob("*.json")):
            rec = self._read(path)
            if rec is not None:
                out.append(rec)
        return out

    def keys(self) -> set[str]:
        return {r["key"] for r in self.records()}

    def frame(self) -> pd.DataFrame:
        recs = self.records()
        if not recs:
            return pd.DataFrame()
        df = pd.json_normalize(recs, sep="/")
        return df.sort_values(["h_over_d", "seed", "key"], ascending=[False, True, True]).reset_index(drop=True)

    def export_csv(self) -> Path:
        path = self.root / "drops.csv"
        tmp = path.with_suffix(".csv.tmp")
        self.frame().to_csv(tmp, index=False)
        os.replace(tmp, path)
        return path


def _jsonable(v):
    try:
        import numpy as np

        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, np.ndarray):
            return v.tolist()
    except ImportError:
        pass
    raise TypeError(f"not JSON serializable: {type(v)}")
