"""The drop record: one finished drop, typed, with its JSON form and the one reader of older stores.

A record is the drop's settings (DropSpec.settings(), which its key hashes),
how the integration ended, and the detector's outcome.  `to_json` writes the
layout every store so far holds (RECORD_VERSION 1, which carries no version
field: a later layout will write "record_version" and `from_json` will read
both); `from_json` is the only place a stored record is read, and fills the
fields older stores lack with what they meant then (FIELDS_ADDED), so no
caller asks "is this field there?".  `frame` is the columnar view of stored
records, one row per drop, nested fields as "<field>/<name>/..." columns
(variants/<name>/<field>, snapshot_times/<label>): the stored JSON itself,
flattened, so a store of any layout gives the columns it holds.

Fields only in memory (never stored): `snapshots`, the positions around the
event, which the store writes to an .npz beside the record; `history`, the
detector's per-snapshot measurements, for analysis.
"""
from __future__ import annotations

import json

import math
from dataclasses import dataclass, field, fields

from .._jit import NATIVE_TARGET
from ..provenance import UNRECORDED_ARITHMETIC, native_on
from ..breakup import DetectorParameters, Outcome

RECORD_VERSION = 1
RERUN_REASON = "error"  # an exception in our code, not an outcome: such a drop is run again on resume
# the settings fields, in the order DropSpec.settings() writes them (detector_* after sensitivity)
SETTING_FIELDS = ("n_particles", "h_over_d", "seed", "t_max", "method", "rtol", "atol", "dt", "snapshot_dt",
                  "sensitivity", "precision", "max_nfev", "backend", "model", "size", "exclusion", "sums")
RUN_FIELDS = ("t_final", "nfev", "nsteps", "nfailed", "integrate_seconds", "failure_time", "failure_particle")
OUTCOME_FIELDS = tuple(f.name for f in fields(Outcome))
# fields that say how and when a drop ran, not what it computed: a rerun of the same spec differs only here
VOLATILE_FIELDS = ("code", "trajectory_file", "wall_seconds", "cpu_seconds", "threads", "cpu", "target", "finished_unix",
                   "integrate_seconds")
# what a record of an older store lacks, and what that meant (the code then did not measure it)
FIELDS_ADDED = {"z_at_time": None, "fragment_sizes": None, "z_path": None}


def _is_setting(name: str) -> bool:
    return name in SETTING_FIELDS or name.startswith("detector_")


@dataclass
class DropRecord:
    key: str
    settings: dict
    code: str
    status: int
    reason: str
    message: str
    run: dict | None = None  # RUN_FIELDS; None for an error record (the integration never returned)
    outcome: Outcome = field(default_factory=lambda: Outcome(broke=False))
    z_path: list | None = None
    variants: dict[str, Outcome] | None = None
    traceback: str | None = None
    wall_seconds: float | None = None
    cpu_seconds: float | None = None  # the worker's CPU time for the drop (all its threads); older stores lack it
    threads: int | None = None  # the Numba threads it ran on (its CPU time includes their synchronisation)
    cpu: str | None = None  # the CPU model it ran on (CPU times compare only on one model); older stores lack it
    target: str | None = None  # the arithmetic it was computed in (_jit.TARGET: a rerun repeats it bit for bit)
    finished_unix: float | None = None
    snapshot_times: dict | None = None
    snapshots_file: str | None = None
    snapshots: dict | None = field(default=None, repr=False, compare=False)  # in memory only
    history: list | None = field(default=None, repr=False, compare=False)  # in memory only
    trajectory: tuple | None = field(default=None, repr=False, compare=False)  # (times, positions): in memory
    trajectory_file: str | None = None

    @property
    def h_over_d(self) -> float:
        return float(self.settings["h_over_d"])

    @property
    def seed(self) -> int:
        return int(self.settings["seed"])

    @property
    def n_particles(self) -> int:
        return int(self.settings["n_particles"])

    def setting(self, name: str, absent=None):
        """One setting, or what its absence meant: older records lack the settings added since (their keys
        were made without them), and a frame's NaN is absence too."""
        v = self.settings.get(name)
        return absent if v is None or (isinstance(v, float) and math.isnan(v)) else v

    def detector_parameters(self) -> DetectorParameters:
        """The detector this drop ran with (a record without max_gap predates the gap rule: 0)."""
        s = self.settings
        return DetectorParameters(s["detector_link"], s["detector_min_fragment"], s["detector_bend"],
                                  s["detector_confirm_time"], self.setting("detector_max_gap", 0.0))

    @property
    def broke(self) -> bool:
        return bool(self.outcome.broke)

    @property
    def failed(self) -> bool:
        return self.status < 0

    @property
    def arithmetic(self) -> str:
        """The arithmetic the drop was computed in, as provenance.arithmetic() names a process's: only a
        process computing in it remakes the drop bit for bit.  UNRECORDED_ARITHMETIC for records older
        than the fields."""
        if self.target is not None and self.target != NATIVE_TARGET:
            return self.target
        if self.cpu is not None:
            return native_on(self.cpu)
        return UNRECORDED_ARITHMETIC

    @property
    def needs_rerun(self) -> bool:
        return self.reason == RERUN_REASON

    def to_json(self) -> dict:
        d = {"key": self.key, **self.settings, "code": self.code, "status": self.status, "reason": self.reason,
             "message": self.message}
        if self.run is None:
            if self.traceback is not None:
                d["traceback"] = self.traceback
            d["broke"] = self.broke
        else:
            d.update(self.run)
            d.update(self.outcome.as_dict())
            d["z_path"] = self.z_path
            if self.variants is not None:
                d["variants"] = {name: o.as_dict() for name, o in self.variants.items()}
        d["wall_seconds"] = self.wall_seconds
        if self.cpu_seconds is not None:
            d["cpu_seconds"] = self.cpu_seconds
            d["threads"] = self.threads
            if self.cpu is not None:
                d["cpu"], d["target"] = self.cpu, self.target
        d["finished_unix"] = self.finished_unix
        if self.snapshots_file is not None:
            d["snapshot_times"] = self.snapshot_times
            d["snapshots_file"] = self.snapshots_file
        if self.trajectory_file is not None:
            d["trajectory_file"] = self.trajectory_file
        return d

    @classmethod
    def from_json(cls, d: dict) -> "DropRecord":
        """A record from its stored form (any layout so far); ValueError if it is not one."""
        if d.get("record_version", RECORD_VERSION) != RECORD_VERSION:
            raise ValueError(f"record_version {d['record_version']!r} is not one this code reads")
        settings = {k: v for k, v in d.items() if _is_setting(k)}
        has_run = "t_final" in d
        return cls(
            key=d["key"], settings=settings, code=d.get("code", "unknown"), status=d["status"], reason=d["reason"],
            message=d.get("message", ""),
            run={k: d.get(k) for k in RUN_FIELDS} if has_run else None,
            outcome=_outcome(d), z_path=d.get("z_path", FIELDS_ADDED["z_path"]) if has_run else None,
            variants=None if d.get("variants") is None else {n: _outcome(v) for n, v in d["variants"].items()},
            traceback=d.get("traceback"), wall_seconds=d.get("wall_seconds"),
            cpu_seconds=d.get("cpu_seconds"), threads=d.get("threads"), cpu=d.get("cpu"), target=d.get("target"),
            finished_unix=d.get("finished_unix"),
            snapshot_times=d.get("snapshot_times"), snapshots_file=d.get("snapshots_file"),
            trajectory_file=d.get("trajectory_file"))

def _outcome(d: dict) -> Outcome:
    """The detector's outcome in a stored record (or variant); an error record has none."""
    if "broke" not in d:
        return Outcome(broke=False)
    added = {k: v for k, v in FIELDS_ADDED.items() if k in OUTCOME_FIELDS}
    return Outcome(**{**added, **{k: d[k] for k in OUTCOME_FIELDS if k in d}})


# field: the types a record may hold there (None where the field may be null); checked on every load
SCHEMA = {
    "key": (str,), "status": (int,), "reason": (str,), "broke": (bool,),
    "n_particles": (int,), "seed": (int,), "h_over_d": (int, float), "t_max": (int, float),
    "time": (int, float, None), "length": (int, float, None), "n_fragments": (int, None),
    "retained": (int, None), "orientation_deg": (int, float, None), "nfev": (int, None),
    "z_at_time": (int, float, None), "fragment_sizes": (list, None), "z_path": (list, None),
}


# the numeric settings: a detector parameter or tolerance stored as a string is not the number it names
NUMERIC_SETTINGS = ("rtol", "atol", "dt", "snapshot_dt", "max_nfev")
VARIANT_SCHEMA = {k: v for k, v in SCHEMA.items() if k in OUTCOME_FIELDS}


class NewerRecordError(ValueError):
    """A record written by a newer version of this code: not corrupt, and not ours to rewrite."""


def _check_type(name: str, v, kinds) -> None:
    if v is None:
        ok = None in kinds
    elif isinstance(v, bool):
        ok = bool in kinds
    else:
        ok = any(k is not None and k is not bool and isinstance(v, k) for k in kinds)
    if not ok:
        raise ValueError(f"field {name!r} holds {v!r} ({type(v).__name__}), expected "
                         f"{' or '.join('null' if k is None else k.__name__ for k in kinds)}")


def _check_outcome(rec: dict, where: str) -> None:
    """A broken drop has a finite break-up time and length: NaN or inf there is not an outcome."""
    if rec.get("broke") is True and rec.get("status", 0) >= 0:
        for name in ("time", "length"):
            v = rec.get(name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)):
                raise ValueError(f"{where}broke is true but {name!r} is {v!r}, not a finite number")


def check_schema(rec: dict) -> None:
    """Raise ValueError naming the first field whose value has the wrong type (bool is not an int here), or
    a broken drop without a finite time and length; NewerRecordError for a layout newer than this code's."""
    version = rec.get("record_version", RECORD_VERSION)
    if isinstance(version, int) and not isinstance(version, bool) and version > RECORD_VERSION:
        raise NewerRecordError(f"record {rec.get('key')!r} was written by a newer version of this code "
                               f"(record_version {version}, this code reads {RECORD_VERSION}); update the code")
    for name, kinds in SCHEMA.items():
        if name in rec:
            _check_type(name, rec[name], kinds)
    for name in rec:
        if name.startswith("detector_"):
            _check_type(name, rec[name], (int, float))
        elif name in NUMERIC_SETTINGS:
            _check_type(name, rec[name], (int, float, None))
    _check_outcome(rec, "")
    variants = rec.get("variants")
    if variants is not None:
        if not isinstance(variants, dict) or not all(isinstance(v, dict) for v in variants.values()):
            raise ValueError(f"field 'variants' holds {variants!r}, expected an object of outcomes")
        for vname, v in variants.items():
            for name, kinds in VARIANT_SCHEMA.items():
                if name in v:
                    _check_type(f"variants/{vname}/{name}", v[name], kinds)
            _check_outcome({**v, "status": rec.get("status", 0)}, f"variant {vname!r}: ")


def frame(stored: list[dict]):
    """The stored records (as read, any layout) as one DataFrame: far from the wall first, then by seed.  The
    columns are pandas.json_normalize(stored, sep="/")'s, in its order (each record's plain fields, then its
    nested objects flattened to "a/b" names; an empty object gives no column), built without its generic walk,
    which took a third of load_store (tests/test_compact.py holds the two equal)."""
    import pandas as pd

    if not stored:
        return pd.DataFrame()
    df = pd.DataFrame([_flat(r) for r in stored])
    df = df[column_order(list(df.columns))]
    return df.sort_values(["h_over_d", "seed", "key"], ascending=[False, True, True]).reset_index(drop=True)


def column_order(names: list[str]) -> list[str]:
    """The frame's one column order, whichever reader made it: the plain fields in the order they first appear,
    then the nested ones grouped by object (each object where its first field first appears, its fields in
    the order they first appear), as Arrow lays out the structs it infers."""
    first: dict[str, int] = {}
    for i, name in enumerate(names):
        parts = name.split("/")
        for depth in range(1, len(parts) + 1):
            first.setdefault("/".join(parts[:depth]), i)
    plain = [n for n in names if "/" not in n]
    nested = sorted((n for n in names if "/" in n),
                    key=lambda n: [first["/".join(n.split("/")[:d])] for d in range(1, n.count("/") + 2)])
    return plain + nested


def frame_of_texts(texts: list[str]):
    """frame() of the records whose JSON texts these are, in this order, parsed by Arrow's JSON reader instead
    of the json module (which took most of load_store): nested objects flattened to a/b columns in the one
    column_order, lists as Python lists.  The same frame,
    column order and dtypes included, on every committed store (tests/test_compact.py); where Arrow cannot
    read the texts (a field that changes type), the json module does."""
    import io

    import pandas as pd
    import pyarrow as pa
    import pyarrow.json as pj  # a base dependency; deferred like pandas, to keep the store's import light

    if not texts:
        return frame([])
    try:
        table = pj.read_json(io.BytesIO("\n".join(texts).encode()),
                             read_options=pj.ReadOptions(block_size=max(1 << 20, 2 * sum(map(len, texts)))))
    except pa.ArrowInvalid:
        return frame(json.loads("[" + ",".join(texts) + "]"))
    while any(pa.types.is_struct(f.type) for f in table.schema):
        cols, names = [], []
        for name, col in zip(table.column_names, table.columns):
            if pa.types.is_struct(col.type):
                for i, sub in enumerate(col.type):
                    cols.append(pa.chunked_array([c.field(i) for c in col.chunks], type=sub.type))
                    names.append(f"{name}/{sub.name}")
            else:
                cols.append(col)
                names.append(name)
        table = pa.table(cols, names=names)
    table = table.select(column_order(table.column_names))  # Arrow's first-appearance order, plain fields first
    lists = [n for n in table.column_names if pa.types.is_list(table.schema.field(n).type)]
    df = table.drop_columns(lists).to_pandas()
    for n in lists:
        df.insert(table.column_names.index(n), n, pd.Series(table.column(n).to_pylist(), dtype=object))
    return df.sort_values(["h_over_d", "seed", "key"], ascending=[False, True, True]).reset_index(drop=True)


def _flat(record: dict) -> dict:
    out = {k: v for k, v in record.items() if type(v) is not dict}
    for k, v in record.items():
        if type(v) is dict:
            _flat_into(out, k + "/", v)
    return out


def _flat_into(out: dict, prefix: str, nested: dict) -> None:
    for k, v in nested.items():
        if type(v) is dict:
            _flat_into(out, f"{prefix}{k}/", v)
        else:
            out[prefix + k] = v
