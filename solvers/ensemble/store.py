"""The results store: one JSON file per finished drop, written atomically, and a CSV view.

A drop's file appears complete or not at all (write to a temporary name,
fsync, rename), so a run killed at any moment leaves only whole records.
Re-running skips drops whose record exists: nothing is recomputed or
doubled.  A drop that kept its positions around the event has them in
`<key>.npz` beside its record (float32, compressed), written before the
record, so a record that names its snapshots always finds them.  A record that cannot be read back (truncated, corrupt, or not what
its name promises) is moved aside to `corrupt/` and reported, never read as
data, and the drop is run again.
"""
from __future__ import annotations

import json
import fcntl
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from ..validation import InputError
from . import compact
from .claims import alive, claim_alive, claim_token, owner_token, writer_pid
from .record import RERUN_REASON, DropRecord, NewerRecordError, check_schema, frame, frame_of_texts

RECORD_KEYS = ("key", "status", "reason")


class Store:
    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        # a seed view (view.json) reads another store's drops of a seed range and writes nothing; `data` is
        # the store whose files hold them (the root itself for any other store)
        self.view = read_view(self.root)
        self.data = self.view.source if self.view else self.root
        self.drops = self.data / "drops"  # made by the first write or claim: reading a compacted store makes nothing
        if self.drops.exists() and not self.drops.is_dir():
            raise InputError(f"{self.drops} is a file, where the store keeps its drops: move it away or give "
                             "another --out")
        self.corrupt = self.root / "corrupt"
        self._compacted = (None, compact.Compacted.empty())

    def compacted(self) -> "compact.Compacted":
        """The records folded into records.parquet (read once per change of the file, verified)."""
        path = self.data / compact.RECORDS
        try:
            st = path.stat()
            stamp = (st.st_mtime_ns, st.st_size, st.st_ino)
        except FileNotFoundError:
            stamp = None
        if stamp != self._compacted[0]:
            held = compact.read(self.data) if stamp else compact.Compacted.empty()
            self._compacted = (stamp, held if not self.view else self.view.of(held))
        return self._compacted[1]

    def compact(self) -> dict:
        """Fold the per-drop files into records.parquet and snapshots.npz (see ensemble/compact.py)."""
        self.refuse_if_view("compacted")
        self._compacted = (None, compact.Compacted.empty())
        return compact.compact(self)

    def refuse_if_view(self, what: str) -> None:
        if self.view:
            raise InputError(f"{self.root} is a seed view of {self.view.source} ({VIEW}): it cannot be {what}; "
                             "run or compact the store it views")

    def _loose(self, rec: dict | None) -> bool:
        """Whether a per-drop record (None: unreadable) belongs to this store (all do, but outside a view's seeds)."""
        return rec is not None and (not self.view or self.view.holds(rec))

    def path(self, key: str) -> Path:
        return self.drops / f"{key}.json"

    def claim(self, key: str) -> bool:
        """Take the drop for this process: False if its record exists or a live process holds its claim.

        A claim is a file `.<key>.claim` holding the owner's identity (owner_token: pid, start time and
        boot), made with O_EXCL so two processes cannot both make it; a claim whose owner cannot be proved
        alive (dead, a reused pid, another boot, a copied store, a bare pid) is taken over.  It lets
        concurrent runs on one store share the drops instead of each computing all of them.

        Two races are closed.  A run that saw no record may win the claim just after another run wrote the
        record and let its claim go, so the record is looked for again once the claim is held (a record is
        always written before its claim goes).  And two runs taking over one stale claim could each unlink
        the claim the other had just made, so a takeover happens under an exclusive lock on drops/.
        """
        if self._finished(key):
            return False
        self.refuse_if_view("run into")
        path = self.drops / f".{key}.claim"
        for _ in range(3):
            try:
                self._make_claim(path)
            except FileNotFoundError:  # drops/ removed under a running run (a cleanup, a stash): remake it
                self.drops.mkdir(parents=True, exist_ok=True)
                continue
            except FileExistsError:
                token = claim_token(path)
                if token == owner_token():
                    return True
                if claim_alive(token):
                    return False
                self._take_over_stale(path)
                continue
            if self._finished(key):  # another run finished it between our look and our claim
                self.release(key)
                return False
            return True
        return False

    @staticmethod
    def _make_claim(path: Path) -> None:
        """Make the claim file whole or not at all: the token is written to a temporary file and hard-linked
        to the claim's name, which fails if the name exists.  A claim made by O_EXCL and then written would
        be empty for a moment, and an empty claim reads as stale to a run looking at it then."""
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(owner_token())
        try:
            os.link(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)

    def _take_over_stale(self, path: Path) -> None:
        """Remove a claim whose owner is not alive, deciding under the lock so that a claim made meanwhile
        by a live run is never removed."""
        lock = os.open(self.drops, os.O_RDONLY)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not claim_alive(claim_token(path)):  # still stale: nobody took it over while we waited
                path.unlink(missing_ok=True)
        finally:
            os.close(lock)  # closing lets the lock go

    def release(self, key: str) -> None:
        path = self.drops / f".{key}.claim"
        if claim_token(path) == owner_token():
            path.unlink(missing_ok=True)

    def _finished(self, key: str) -> bool:
        """Whether this drop has a readable record that needs no rerun (see finished_keys)."""
        rec = self._read(self.path(key)) if self.path(key).exists() else self.compacted().records.get(key)
        return rec is not None and rec.get("reason") != RERUN_REASON

    def snapshot_path(self, key: str) -> Path:
        return self.drops / f"{key}.npz"

    def write(self, record: DropRecord) -> Path:
        """Store one drop: its positions (if it kept them) first, then its record."""
        self.refuse_if_view("written to")
        path = self.path(record.key)
        self.drops.mkdir(parents=True, exist_ok=True)
        if record.trajectory is not None and len(record.trajectory[0]):
            record.trajectory_file = self._write_trajectory(record.key, *record.trajectory).name
        if record.snapshots:
            record.snapshot_times = {label: float(t) for label, (t, _) in record.snapshots.items()}
            record.snapshots_file = self._write_snapshots(record.key, record.snapshots).name
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            with open(tmp, "w") as fh:
                json.dump(record.to_json(), fh, indent=1, default=_jsonable)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        finally:  # a full disk: no partial file stays behind
            tmp.unlink(missing_ok=True)
        return path

    def _write_snapshots(self, key: str, snapshots: dict) -> Path:
        import numpy as np

        arrays = {label: np.asarray(pos, dtype=np.float32) for label, (_, pos) in snapshots.items()}
        arrays.update({f"t_{label}": np.float64(t) for label, (t, _) in snapshots.items()})
        return _write_npz(self.snapshot_path(key), arrays)

    def trajectory_path(self, key: str) -> Path:
        return self.drops / f"{key}.trajectory.npz"

    def _write_trajectory(self, key: str, times, positions) -> Path:
        import numpy as np

        return _write_npz(self.trajectory_path(key), {"t": np.asarray(times, float),
                                                      "positions": np.asarray(positions, np.float32)})

    def trajectory(self, record: DropRecord):
        """(times, positions (frames, N, 3)) kept for a movie, or None."""
        import numpy as np

        if not isinstance(record.trajectory_file, str):
            return None
        if (self.drops / record.trajectory_file).exists():
            with np.load(self.drops / record.trajectory_file) as z:
                return z["t"], z["positions"].astype(float)
        arrays = compact.members(self.data, record.key)
        prefix = f"{compact.TRAJECTORY}/"
        return arrays[f"{prefix}t"], arrays[f"{prefix}positions"].astype(float)

    def snapshots(self, record: DropRecord) -> dict[str, tuple[float, "np.ndarray"]] | None:
        """{label: (t, positions (N, 3))} stored with a drop, or None if it kept none."""
        return self.snapshots_of(record.key, record.snapshots_file)

    def snapshots_of(self, key: str, name) -> dict[str, tuple[float, "np.ndarray"]] | None:
        """{label: (t, positions)} of the drop `key` whose record names the file `name` (None: it kept none)."""
        arrays = self.position_arrays(key, name)
        if arrays is None:
            return None
        labels = [k for k in arrays if not k.startswith("t_")]
        return {label: (float(arrays[f"t_{label}"]), arrays[label].astype(float)) for label in labels}

    def position_arrays(self, key: str, name) -> dict | None:
        """The snapshot arrays as stored (float32 positions, float64 times) of the drop `key` whose record names
        the file `name`: from that per-drop file, or from snapshots.npz once compacted; None if it kept none."""
        import numpy as np

        if not isinstance(name, str):
            return None
        if (self.drops / name).exists():
            with np.load(self.drops / name) as z:
                return {k: z[k] for k in z.files}
        return {k: v for k, v in compact.members(self.data, key).items()
                if not k.startswith(f"{compact.TRAJECTORY}/")}

    def record_times(self) -> dict[str, float]:
        """{key: the record file's modification time}: what reports use for records older than finished_unix."""
        times = dict(self.compacted().mtimes)
        times.update({p.stem: p.stat().st_mtime for p in self.drops.glob("*.json")})
        return times

    def snapshot_file_sizes(self) -> list[int]:
        """The size of every per-drop position file (snapshots and trajectories), compacted ones as they were."""
        keys = {r["key"] for r in self.stored()}  # a view holds only its seeds' files
        loose = [(p.name.split(".npz")[0].removesuffix(".trajectory"), p) for p in self.drops.glob("*.npz")]
        loose = [(k, p) for k, p in loose if k in keys]
        loose_keys = {k for k, _ in loose}
        return [p.stat().st_size for _, p in loose] + [
            n for key, ns in self.compacted().npz_bytes.items() if key not in loose_keys for n in ns]

    def _read(self, path: Path) -> dict | None:
        try:
            rec = json.loads(path.read_text())
            if not isinstance(rec, dict) or any(k not in rec for k in RECORD_KEYS) or rec["key"] != path.stem:
                raise ValueError("record is incomplete or does not match its file name")
            check_schema(rec)
            DropRecord.from_json(rec)  # it must read as a record, or it is not one
            return rec
        except NewerRecordError as exc:  # not corrupt: refuse, and leave it where it is
            raise InputError(f"{path}: {exc}") from None
        except (OSError, ValueError, TypeError, KeyError) as exc:
            self.corrupt.mkdir(exist_ok=True)
            dest = self.corrupt / path.name
            os.replace(path, dest)
            print(f"store: {path.name} was unreadable ({exc.__class__.__name__}: {exc}); moved to {dest}, "
                  "the drop will be run again", file=sys.stderr)
            return None

    def records(self) -> list[DropRecord]:
        """Every readable record, in key order."""
        return [DropRecord.from_json(d) for d in self.stored()]

    def stored(self) -> list[dict]:
        """Every readable record as stored (its JSON), in key order: what the frame is made of."""
        for stale in self.drops.glob(".*.tmp*"):  # a writer killed mid-write; never a live writer's file
            if not alive(writer_pid(stale.name)):
                stale.unlink(missing_ok=True)
        merged = dict(self.compacted().records)
        for path in sorted(self.drops.glob("*.json")):  # a per-drop record overrides a compacted one (a rerun)
            rec = self._read(path)
            if self._loose(rec):
                merged[rec["key"]] = rec
        return [merged[k] for k in sorted(merged)]

    def quarantined(self) -> list[str]:
        """Names of the records set aside in corrupt/ (their drops are missing until they are run again)."""
        if not self.corrupt.is_dir():
            return []
        return sorted(p.name for p in self.corrupt.glob("*.json") if not self.path(p.stem).exists())

    def finished_keys(self) -> set[str]:
        """Keys of the drops that need no rerun: all but those recorded as "error".

        An "error" record is an exception in our code (possibly a bug since fixed), not an outcome of the
        integration; the integrator's own failure statuses (wall_crossing, step_size_collapse, ...) are final.
        """
        return {r.key for r in self.records() if not r.needs_rerun}

    def frame(self):
        """One row per drop, columns as record.frame names them.  A store whose drops are all compacted is made
        from the record texts by Arrow's JSON reader (record.frame_of_texts: the same frame, a third of the
        time); one with per-drop records beside them from the records."""
        if not (self.drops.is_dir() and any(self.drops.glob("*.json"))):
            held = self.compacted()
            return frame_of_texts([held.texts[k] for k in sorted(held.texts)])
        return frame(self.stored())

    def export(self, fmt: str) -> Path:
        """The whole store as one flat table beside it, on request: drops.csv or drops.parquet (fmt), one
        row per drop as frame() makes it.  The store itself is its records, so neither is kept by default."""
        if fmt not in VIEW_FORMATS:
            raise InputError(f"the table format must be one of {', '.join(VIEW_FORMATS)}, not {fmt!r}")
        df = self.frame()
        path = self.root / f"drops.{fmt}"
        if fmt == "csv":
            atomic_write(path, lambda tmp: df.to_csv(tmp, index=False))
        else:
            atomic_write(path, lambda tmp: df.to_parquet(tmp, index=False, compression="zstd"))
        return path


VIEW_FORMATS = ("csv", "parquet")  # the flat table report --format writes


VIEW = "view.json"  # {"source": <the viewed store, relative to this one>, "seeds": [first, last]}


@dataclass(frozen=True)
class SeedView:
    """Another store's drops of seeds first..last, read as a store of their own (no copy of them)."""
    source: Path
    first: int
    last: int

    def holds(self, rec: dict) -> bool:
        seed = rec.get("seed")
        return isinstance(seed, int) and self.first <= seed <= self.last

    def of(self, held: "compact.Compacted") -> "compact.Compacted":
        keys = [k for k, r in held.records.items() if self.holds(r)]
        return compact.Compacted({k: held.texts[k] for k in keys}, {k: held.mtimes[k] for k in keys},
                                 {k: held.npz_bytes[k] for k in keys})


def read_view(root: Path) -> SeedView | None:
    path = Path(root) / VIEW
    if not path.exists():
        return None
    try:
        d = json.loads(path.read_text())
        first, last = (int(x) for x in d["seeds"])
        source = (Path(root) / d["source"]).resolve()
    except (OSError, ValueError, TypeError, KeyError) as exc:
        raise InputError(f"{path} is unreadable ({exc}); it must hold "
                         '{"source": "<store>", "seeds": [first, last]}') from None
    if not is_store(source) or read_view(source):
        raise InputError(f"{path} views {source}, which is not a results store of its own")
    return SeedView(source, first, last)


def is_store(path) -> bool:
    """Whether path holds a results store: per-drop records (drops/), compacted ones (records.parquet), or a
    seed view of another store (view.json)."""
    root = Path(path)
    return (root / "drops").is_dir() or (root / compact.RECORDS).is_file() or (root / VIEW).is_file()


def require_store(path) -> Path:
    """path as a store's root, or an InputError saying it is not one."""
    root = Path(path)
    if not is_store(root):
        raise InputError(f"{root} is not a results store (no drops/ folder, no {compact.RECORDS}, no {VIEW})")
    return root


def _write_npz(path: Path, arrays: dict) -> Path:
    """Compressed arrays beside a record, fsynced and renamed into place (before the record names them)."""
    import numpy as np

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())

    atomic_write(path, write, suffix=".tmp.npz")
    return path


def atomic_write(path: Path, write, suffix: str = ".tmp") -> None:
    """write(tmp), then rename onto path.  One temporary name per process, as for the drops: two runs sharing
    the store may export at the same moment, and with a shared name one would rename the file the other is
    about to rename; a full disk leaves the old file or none, never a partial one."""
    stem = path.stem if suffix.endswith(".npz") else path.name  # .<key>.<pid>.tmp.npz, as stale-file cleanup reads
    tmp = path.with_name(f".{stem}.{os.getpid()}{suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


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
