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

import hashlib
import json
import os
import math
import sys
from pathlib import Path

from ..validation import InputError
from .record import RERUN_REASON, DropRecord, NewerRecordError, check_schema, frame

RECORD_KEYS = ("key", "status", "reason")


class Store:
    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.drops = self.root / "drops"
        self.drops.mkdir(parents=True, exist_ok=True)
        self.corrupt = self.root / "corrupt"

    def path(self, key: str) -> Path:
        return self.drops / f"{key}.json"

    def claim(self, key: str) -> bool:
        """Take the drop for this process: False if its record exists or a live process holds its claim.

        A claim is a file `.<key>.claim` holding the owner's identity (owner_token: pid, start time and
        boot), made with O_EXCL so two processes cannot both make it; a claim whose owner cannot be proved
        alive (dead, a reused pid, another boot, a copied store, a bare pid) is taken over.  It lets
        concurrent runs on one store share the drops instead of each computing all of them.
        """
        if self._finished(key):
            return False
        path = self.drops / f".{key}.claim"
        for _ in range(2):
            try:
                fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileNotFoundError:  # drops/ removed under a running run (a cleanup, a stash): remake it
                self.drops.mkdir(parents=True, exist_ok=True)
                continue
            except FileExistsError:
                token = _claim_token(path)
                if token == owner_token():
                    return True
                if claim_alive(token):
                    return False
                path.unlink(missing_ok=True)  # no live owner: take it over
                continue
            with os.fdopen(fd, "w") as fh:
                fh.write(owner_token())
            return True
        return False

    def release(self, key: str) -> None:
        path = self.drops / f".{key}.claim"
        if _claim_token(path) == owner_token():
            path.unlink(missing_ok=True)

    def _finished(self, key: str) -> bool:
        """Whether this drop has a readable record that needs no rerun (see finished_keys)."""
        rec = self._read(self.path(key)) if self.path(key).exists() else None
        return rec is not None and rec.get("reason") != RERUN_REASON

    def snapshot_path(self, key: str) -> Path:
        return self.drops / f"{key}.npz"

    def write(self, record: DropRecord) -> Path:
        """Store one drop: its positions (if it kept them) first, then its record."""
        path = self.path(record.key)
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
        with np.load(self.drops / record.trajectory_file) as z:
            return z["t"], z["positions"].astype(float)

    def snapshots(self, record: DropRecord) -> dict[str, tuple[float, "np.ndarray"]] | None:
        """{label: (t, positions (N, 3))} stored with a drop, or None if it kept none."""
        import numpy as np

        name = record.snapshots_file
        if not isinstance(name, str):
            return None
        with np.load(self.drops / name) as z:
            labels = [k for k in z.files if not k.startswith("t_")]
            return {label: (float(z[f"t_{label}"]), z[label].astype(float)) for label in labels}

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
            if not _alive(_writer_pid(stale.name)):
                stale.unlink(missing_ok=True)
        out = []
        for path in sorted(self.drops.glob("*.json")):
            rec = self._read(path)
            if rec is not None:
                out.append(rec)
        return out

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
        """One row per drop, columns as record.frame names them."""
        return frame(self.stored())

    def export_csv(self, parquet: bool | None = None) -> Path:
        """drops.csv, and drops.parquet beside it (parquet None: where pyarrow is installed; True: or say
        what to install).  Both from one frame, so they always agree."""
        digest = records_digest(self.root)  # before the frame: a record landing meanwhile makes the cache stale
        df = self.frame()
        path = self.root / "drops.csv"
        atomic_write(path, lambda tmp: df.to_csv(tmp, index=False))
        if parquet is None:
            parquet = have_parquet()
        elif parquet and not have_parquet():
            raise InputError("drops.parquet needs pyarrow: pip install -e '.[parquet]'")
        if parquet:
            atomic_write(self.root / PARQUET, lambda tmp: _write_parquet(df, tmp, digest))
        return path


PARQUET = "drops.parquet"
DIGEST_KEY = b"solvers.records_sha1"  # in drops.parquet's schema metadata: the records it was made from


def records_digest(root: Path) -> str:
    """SHA-1 over every record's name and bytes: the tabular cache is valid only for exactly these records
    (a removed, added or rewritten record changes it; an mtime can be older than the cache after a copy,
    a checkout or a retry's rm)."""
    h = hashlib.sha1()
    for p in sorted((Path(root) / "drops").glob("*.json")):
        h.update(p.name.encode() + b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def _write_parquet(df, path: Path, digest: str) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    pq.write_table(table.replace_schema_metadata({**(table.schema.metadata or {}), DIGEST_KEY: digest.encode()}), path)


def _parquet_digest(path: Path) -> str | None:
    import pyarrow.parquet as pq

    try:
        meta = pq.read_schema(path).metadata or {}
    except Exception:  # an unreadable cache is only a stale one: the records are the store
        return None
    value = meta.get(DIGEST_KEY)
    return value.decode() if value else None


def have_parquet() -> bool:
    import importlib.util

    return importlib.util.find_spec("pyarrow") is not None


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


def load_store(path) -> "pd.DataFrame":
    """Every drop of the store at `path` as a pandas DataFrame, one row per drop: its settings, how the run
    ended and the detector's outcome; the list fields (z_path: [t, z] pairs every 10 tau; fragment_sizes)
    as Python lists; each detector variant's outcome as variants/<name>/<field> columns.

    Reads drops.parquet where it was made from exactly the records on disk (records_digest), else the
    records themselves."""
    import pandas as pd

    root = Path(path)
    if not (root / "drops").is_dir():
        raise InputError(f"{root} is not a results store (no drops/ folder)")
    parquet = root / PARQUET
    fresh = parquet.exists() and have_parquet() and _parquet_digest(parquet) == records_digest(root)
    df = pd.read_parquet(parquet) if fresh else Store(root).frame()
    if df.empty:
        return df
    df["h_over_d"] = df["h_over_d"].astype(float)
    for col in [c for c in df.columns if c == "z_path" or c.endswith("fragment_sizes")]:
        df[col] = [None if v is None or (isinstance(v, float) and math.isnan(v)) else _as_list(v) for v in df[col]]
    return df


def _as_list(v):
    """A list field as Python lists (parquet gives nested numpy arrays, the records lists)."""
    return [_as_list(x) if hasattr(x, "__len__") else x.item() if hasattr(x, "item") else x for x in v]


def store_status(path) -> str:
    """The status command's text: counts by outcome and h/D, live claims, quarantined records, settings."""
    root = Path(path)
    if not (root / "drops").is_dir():
        raise InputError(f"{root} is not a results store (no drops/ folder)")
    stored = [json.loads(p.read_text()) for p in sorted((root / "drops").glob("*.json")) if _readable(p)]
    claim_files = sorted((root / "drops").glob(".*.claim"))
    claims = [p for p in claim_files if claim_alive(_claim_token(p))]
    stale = [p for p in claim_files if p not in claims]
    unreadable = [p.name for p in sorted((root / "drops").glob("*.json")) if not _readable(p)]
    set_aside = sorted((root / "corrupt").glob("*.json")) if (root / "corrupt").is_dir() else []
    corrupt = [p.name for p in set_aside if not _readable(root / "drops" / p.name)]  # not yet recomputed
    redone = [p.name for p in set_aside if p.name not in corrupt]
    lines = [f"store {root}: {len(stored)} drops finished, {len(claims)} in flight (live claims), "
             f"{len(corrupt) + len(unreadable)} unreadable or set aside"]
    by_h: dict = {}
    for r in stored:
        c = by_h.setdefault(float(r.get("h_over_d", math.nan)), {"broke": 0, "unbroken": 0, "failed": 0, "error": 0})
        if r.get("reason") == RERUN_REASON:
            c["error"] += 1
        elif r.get("status", 0) < 0:
            c["failed"] += 1
        elif r.get("broke"):
            c["broke"] += 1
        else:
            c["unbroken"] += 1
    for h in sorted(by_h, reverse=True):
        c = by_h[h]
        lines.append(f"  h/D {h:g}: {sum(c.values())} drops: {c['broke']} broke, {c['unbroken']} unbroken by T_k, "
                     f"{c['failed']} failed" + (f", {c['error']} errors (rerun on resume)" if c["error"] else ""))
    settings = root / SETTINGS_FILE
    fixed = json.loads(settings.read_text()) if settings.exists() else (setting_of(stored[0]) if stored else {})
    if fixed:
        lines.append("settings: " + ", ".join(f"{k} {v}" for k, v in sorted(fixed.items()) if v is not None))
    if unreadable:
        lines.append("unreadable: " + ", ".join(unreadable) + " (the next run sets them aside in corrupt/ and "
                     "recomputes them)")
    if corrupt:
        lines.append("set aside in corrupt/: " + ", ".join(corrupt) + " (run the same command again to recompute them)")
    if redone:
        lines.append(f"{len(redone)} record(s) in corrupt/ recomputed since: the copies there can be deleted")
    if stale:
        lines.append(f"{len(stale)} stale claim(s) (no live owner: taken over by the next run; or delete "
                     f"{root / 'drops'}/.*.claim while no run is using the store)")
    return "\n".join(lines)


def _readable(path: Path) -> bool:
    try:
        json.loads(path.read_text())
        return True
    except (OSError, ValueError):
        return False


def _claim_token(path: Path) -> str | None:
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
    return _alive(pid) and owner_token(pid) == token


def _writer_pid(name: str) -> int | None:
    """The pid in a temporary name .<file>.<pid>.tmp[.npz]."""
    parts = name.split(".")
    for i in range(len(parts) - 1, 0, -1):
        if parts[i] == "tmp" and parts[i - 1].isdigit():
            return int(parts[i - 1])
    return None


def _alive(pid: int | None) -> bool:
    if pid is None:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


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


SETTING_COLUMNS = ("n_particles", "t_max", "method", "rtol", "atol", "dt", "snapshot_dt", "sensitivity",
                   "precision", "max_nfev", "backend", "size", "exclusion")
# the wall model is a setting per h/D, not per store: free space has none, and `auto` picks one per distance;
# what a store must not do is hold two models at one h/D
PER_H_SETTING = "model"
SETTINGS_FILE = "settings.json"  # the store's one setting, written once, atomically, before its first drop


def setting_of(settings: dict) -> dict:
    """The part of a drop's settings that must be equal across one store (all but h/D and seed)."""
    return {k: settings.get(k) for k in sorted(settings) if k in SETTING_COLUMNS or k.startswith("detector_")}


# a setting as the command line spells it (a record's field names are not what a user typed)
SETTING_FLAGS = {"n_particles": "--n-particles", "t_max": "--t-max", "method": "--method", "rtol": "--rtol",
                 "atol": "--atol", "dt": "--dt", "precision": "--precision", "sensitivity": "--sensitivity",
                 "backend": "--backend", "size": "--size", "exclusion": "--start", "max_nfev": "--max-nfev"}


def _setting_words(k: str, v) -> str:
    if k == "exclusion":  # the start's exclusion distance: the user chose --start, not a number
        return "uniform" if not v else f"hard ({float(v):.4g} D apart)"
    if k == "size" and v is None:
        return "point"
    return str(v)


def _refuse_if_different(root, old: dict, new: dict, what: str) -> None:
    diff = [f"{SETTING_FLAGS.get(k, k)} ({_setting_words(k, old.get(k))} in the store, {_setting_words(k, new.get(k))} "
            "asked)" for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)]
    if diff:
        raise InputError(f"the store at {root} {what}: {'; '.join(diff)}; give this run its own store (--out, or "
                         "--root for a study)")


def wall_model_conflict(held: dict, asked: dict | None = None) -> str | None:
    """Why drops with these wall rungs ({h/D: rung}, the store's and a run's) cannot share a store, or None.
    A store holds one wall model, as it holds one precision: the same rung at every wall distance, or the
    rung --model auto picks at each (free space has no wall, and holds every model's drops)."""
    from ..ladder import auto_model

    both = {h: m for h, m in {**held, **(asked or {})}.items() if math.isfinite(h)}
    if len(set(both.values())) <= 1 or all(m == auto_model(h) for h, m in both.items()):
        return None
    have = ", ".join(f"{m} at h/D {h:g}" for h, m in sorted(held.items()) if math.isfinite(h)) or "none"
    ask = ", ".join(f"{m} at h/D {h:g}" for h, m in sorted((asked or {}).items()) if math.isfinite(h))
    return (f"holds drops with wall models {have}" + (f" and this run asks {ask}" if ask else "")
            + ": a store holds one wall model (one rung at every distance, or --model auto's choice at each)")


def refuse_new_settings(store, specs) -> None:
    """Before a run: refuse specs whose setting differs from what the store holds (one line).

    The store's setting is written once, as its first act (SETTINGS_FILE, made with O_EXCL): of two runs
    started together on a fresh store with different settings, one writes it and the other is refused
    here, before either has computed a drop.  A store older than the file gets it from its records."""
    if not specs:
        return
    new = json.loads(json.dumps(setting_of(specs[0].settings()), default=str))
    models = {float(s.scene.h_over_d): s.settings().get(PER_H_SETTING, "blake") for s in specs}
    held: dict = {}
    for rec in store.records():  # drops already stored (a store older than the settings file, too)
        _refuse_if_different(store.root, setting_of(rec.settings), new, "holds drops with other settings")
        h = float(rec.h_over_d)
        held[h] = rec.settings.get(PER_H_SETTING, "blake")
        if h in models and held[h] != models[h]:
            raise InputError(f"the store at {store.root} holds drops at h/D = {h:g} with model "
                             f"{held[h]}, and this run asks {models[h]} there; give this run its own --out")
    conflict = wall_model_conflict(held, models)
    if conflict:
        raise InputError(f"the store at {store.root} {conflict}; give this run its own --out")
    path = store.root / SETTINGS_FILE
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w") as fh:
            json.dump(new, fh, indent=1, sort_keys=True)
            fh.flush()
            os.fsync(fh.fileno())
        os.link(tmp, path)  # atomic and exclusive: the file appears whole, and only once
    except FileExistsError:
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError):
            raise InputError(f"{path} is unreadable: remove it to let the store's records decide") from None
        _refuse_if_different(store.root, old, new, "is set up for other settings")
    finally:
        tmp.unlink(missing_ok=True)


def refuse_mixed_settings(df, root) -> None:
    """One store, one setting (h/D and seed aside): pooling drops run differently would mix their statistics."""
    cols = [c for c in df.columns if c in SETTING_COLUMNS or c.startswith("detector_")]
    differing = []
    for c in cols:
        values = {("absent" if (isinstance(v, float) and math.isnan(v)) or v is None else v) for v in df[c]}
        if len(values) > 1:
            differing.append(f"{c} ({', '.join(sorted(map(str, values)))})")
    if PER_H_SETTING in df.columns:
        per_h = df.assign(_m=df[PER_H_SETTING].where(df[PER_H_SETTING].notna(), "blake")).groupby("h_over_d")["_m"]
        for h, n in per_h.nunique().items():
            if n > 1:
                differing.append(f"{PER_H_SETTING} at h/D {h} ({', '.join(sorted(per_h.get_group(h).unique()))})")
        if not differing:
            conflict = wall_model_conflict({float(h): g.iloc[0] for h, g in per_h})
            if conflict:
                differing.append(conflict.removeprefix("holds drops with "))
    if differing:
        raise InputError(f"the store at {root} holds drops run with different settings: {'; '.join(differing)}; "
                         "give each setting its own --out")
