"""A finished store as two files: its records in one zstd Parquet, its stored positions in one npz.

Per-drop files are the right shape while a run writes (each appears whole or not at all, a killed run
loses nothing), and the wrong one to keep: thousands of files per store, each record held again as CSV
and Parquet.  `compact` folds them into

- `records.parquet`: one row per drop: `key`; `record`, the record's JSON exactly as stored (compact
  separators, the same fields in the same order, the same float bits); `mtime`, the per-drop file's time
  (reports read it for records older than their finished_unix field); `npz_bytes`, the sizes of the
  drop's per-drop position files (report.json states the snapshot cost per drop).  Its schema metadata
  holds the row count and a SHA-1 over keys and texts, checked on every read: a damaged or edited file is
  refused, never read as data.
- `snapshots.npz`: every drop's arrays as members `<key>/<name>` (`<key>/<label>`, `<key>/t_<label>`,
  `<key>/trajectory/t`, `<key>/trajectory/positions`), the arrays the per-drop files held, bit for bit.

It writes both to temporary names, reads them back and compares every record and every array with the
per-drop files, and only then renames them into place and removes the per-drop files.  A compacted store
resumes: new drops land as per-drop files beside it (they override a compacted record of the same key, as
a rerun error record must) until the next `compact`.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

from ..validation import InputError
from .claims import claim_alive, claim_token

RECORDS = "records.parquet"
SNAPSHOTS = "snapshots.npz"
COUNT_KEY = b"solvers.records_count"
DIGEST_KEY = b"solvers.records_sha1"
TRAJECTORY = "trajectory"  # the member prefix of a drop's movie frames, beside its snapshot labels


def record_text(rec: dict) -> str:
    """A record's JSON as compacted: the stored fields in their order, floats as repr (exact), NaN kept."""
    return json.dumps(rec, separators=(",", ":"))


def _digest(keys, texts) -> str:
    h = hashlib.sha1()
    for k, t in zip(keys, texts):
        h.update(k.encode() + b"\0" + t.encode() + b"\0")
    return h.hexdigest()


@dataclass(frozen=True)
class Compacted:
    """What records.parquet holds, read and verified: {key: record text}, {key: mtime}, {key: [npz sizes]};
    the records themselves parsed on first use (a frame is made from the texts without parsing them here)."""
    texts: dict
    mtimes: dict
    npz_bytes: dict

    @functools.cached_property
    def records(self) -> dict:
        """{key: record}, parsed once: one parse call for the whole store."""
        return dict(zip(self.texts, json.loads("[" + ",".join(self.texts.values()) + "]"))) if self.texts else {}

    @classmethod
    def empty(cls) -> "Compacted":
        return cls({}, {}, {})


def read(root: Path) -> Compacted:
    """The compacted records of the store at root (empty if it has none), refused if damaged."""
    path = Path(root) / RECORDS
    return read_file(path) if path.exists() else Compacted.empty()


def read_file(path: Path) -> Compacted:
    """One records file, verified against its own count and checksum."""
    import pyarrow.parquet as pq  # a base dependency; imported here to keep the store's import light

    try:
        table = pq.read_table(path)
        meta = table.schema.metadata or {}
        keys = table.column("key").to_pylist()
        texts = table.column("record").to_pylist()
        mtimes = table.column("mtime").to_pylist()
        sizes = table.column("npz_bytes").to_pylist()
    except Exception as exc:  # pyarrow raises its own kinds for a truncated or foreign file
        raise InputError(f"{path} is unreadable ({exc.__class__.__name__}: {exc}); restore it from git "
                         "(git checkout -- <file>) or from a copy") from None
    if meta.get(COUNT_KEY) != str(len(keys)).encode() or meta.get(DIGEST_KEY) != _digest(keys, texts).encode():
        raise InputError(f"{path} does not match its own count and checksum (damaged or edited); restore it "
                         "from git (git checkout -- <file>) or from a copy")
    return Compacted(dict(zip(keys, texts)), dict(zip(keys, mtimes)), dict(zip(keys, (list(s) for s in sizes))))


def members(root: Path, key: str) -> dict:
    """{name: array} of one drop in snapshots.npz (the `<key>/` prefix removed); empty if it has none."""
    import numpy as np

    path = Path(root) / SNAPSHOTS
    if not path.exists():
        return {}
    prefix = f"{key}/"
    with np.load(path) as z:
        return {name[len(prefix):]: z[name] for name in z.files if name.startswith(prefix)}


def _write_records(path: Path, keys, texts, mtimes, sizes) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({"key": pa.array(keys, pa.string()), "record": pa.array(texts, pa.string()),
                      "mtime": pa.array(mtimes, pa.float64()),
                      "npz_bytes": pa.array(sizes, pa.list_(pa.int64()))})
    table = table.replace_schema_metadata({COUNT_KEY: str(len(keys)).encode(),
                                           DIGEST_KEY: _digest(keys, texts).encode()})
    with open(path, "wb") as fh:
        pq.write_table(table, fh, compression="zstd", compression_level=9)
        fh.flush()
        os.fsync(fh.fileno())


def _write_arrays(path: Path, arrays: dict) -> None:
    import numpy as np

    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
        fh.flush()
        os.fsync(fh.fileno())


def _same_array(a, b) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def compact(store) -> dict:
    """Fold the store's per-drop files into records.parquet and snapshots.npz, verified, then remove them.

    Refused while a live claim shows a run in flight.  Returns counts for the command's one-line answer."""
    import numpy as np

    root = store.root
    live = [p for p in store.drops.glob(".*.claim") if claim_alive(claim_token(p))]
    if live:
        raise InputError(f"the store at {root} has {len(live)} drop(s) in flight (live claims): compact it "
                         "when its run has finished")
    old = read(root)
    old_arrays = {}
    if (root / SNAPSHOTS).exists():
        with np.load(root / SNAPSHOTS) as z:
            old_arrays = {name: z[name] for name in z.files}
    loose = {}  # key -> (text, mtime, sizes, {name: array}, [files])
    for path in sorted(store.drops.glob("*.json")):
        rec = store._read(path)  # an unreadable record is set aside, as a run would
        if rec is None:
            continue
        key = rec["key"]
        arrays, sizes, files = {}, [], [path]
        for field, prefix in (("snapshots_file", ""), ("trajectory_file", f"{TRAJECTORY}/")):
            name = rec.get(field)
            if isinstance(name, str):
                npz = store.drops / name
                if not npz.exists():
                    raise InputError(f"{path.name} names {name}, which is not in {store.drops}: the store is "
                                     "incomplete; compact refuses to drop what the record promises")
                with np.load(npz) as z:
                    arrays.update({f"{prefix}{m}": z[m] for m in z.files})
                sizes.append(npz.stat().st_size)
                files.append(npz)
        loose[key] = (record_text(rec), path.stat().st_mtime, sizes, arrays, files)
    if not loose:
        return {"compacted": 0, "total": len(old.records)}
    texts = {k: record_text(r) for k, r in old.records.items()}
    mtimes, sizes = dict(old.mtimes), dict(old.npz_bytes)
    arrays = {n: a for n, a in old_arrays.items() if n.split("/", 1)[0] not in loose}  # a rerun replaces
    for key, (text, mtime, sz, arr, _) in loose.items():
        texts[key], mtimes[key], sizes[key] = text, mtime, sz
        arrays.update({f"{key}/{n}": a for n, a in arr.items()})
    keys = sorted(texts)
    tmp_records = root / f".{RECORDS}.{os.getpid()}.tmp"
    tmp_arrays = root / f".{Path(SNAPSHOTS).stem}.{os.getpid()}.tmp.npz"
    try:
        _write_records(tmp_records, keys, [texts[k] for k in keys], [mtimes[k] for k in keys],
                       [sizes[k] for k in keys])
        if arrays:
            _write_arrays(tmp_arrays, arrays)
        _verify(tmp_records, tmp_arrays if arrays else None, texts, arrays, loose)
        if arrays:
            os.replace(tmp_arrays, root / SNAPSHOTS)  # before the records that name them
        os.replace(tmp_records, root / RECORDS)
    finally:
        tmp_records.unlink(missing_ok=True)
        tmp_arrays.unlink(missing_ok=True)
    for *_, files in loose.values():
        for f in files:
            f.unlink(missing_ok=True)
    for view in ("drops.csv", "drops.parquet"):  # whole-store copies: `report --format` writes them on request
        (root / view).unlink(missing_ok=True)
    try:
        store.drops.rmdir()  # empty now, unless set-aside records or stray files remain
    except OSError:
        pass
    return {"compacted": len(loose), "total": len(keys)}


def _verify(records_path: Path, arrays_path: Path | None, texts: dict, arrays: dict, loose: dict) -> None:
    """Read the written files back; every record field and every array must equal its source, bit for bit."""
    import numpy as np

    back = read_file(records_path).records
    bad = [k for k in texts if k not in back or record_text(back[k]) != texts[k]]
    for key, (*_, files) in loose.items():  # against the per-drop file itself, read again from disk
        if key in back and record_text(json.loads(files[0].read_text())) != record_text(back[key]):
            bad.append(key)
    if bad or len(back) != len(texts):
        raise InputError(f"compact: {len(bad)} record(s) read back differently (first {bad[:1]}); nothing was "
                         "removed")
    if arrays_path is not None:
        with np.load(arrays_path) as z:
            differ = [n for n in arrays if n not in z.files or not _same_array(z[n], arrays[n])]
            extra = set(z.files) - set(arrays)
        if differ or extra:
            raise InputError(f"compact: {len(differ) + len(extra)} array(s) read back differently (first "
                             f"{(differ or sorted(extra))[:1]}); nothing was removed")
