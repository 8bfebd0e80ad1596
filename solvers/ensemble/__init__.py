"""The ensemble: drop specifications, one drop's run and record, executors, the resumable store.

    spec.py       DropSpec (scene, method, control, detector, precision, backend) and make_specs
    run.py        run_drop: one drop, never raises, always a DropRecord
    record.py     DropRecord: typed, its JSON form, the one reader of older stores, the schema
    executors.py  LocalExecutor, DaskExecutor, run_ensemble, run_plan (claims, runs, stores; interrupt-safe)
    store.py      Store: one JSON file per drop, written atomically, or one compacted Parquet; the settings guards
    frames.py     load_store and cut_frame: a store's drops as one DataFrame
"""
from .executors import DaskExecutor, LocalExecutor, counts_line, run_ensemble, run_into, run_plan
from .record import DropRecord
from .run import code_version, run_drop
from .spec import SNAPSHOT_SEEDS, DropSpec, make_specs
from .frames import load_store
from .store import Store

__all__ = ["DropSpec", "DropRecord", "make_specs", "run_drop", "run_ensemble", "LocalExecutor", "DaskExecutor",
           "counts_line", "Store", "SNAPSHOT_SEEDS", "code_version", "run_into", "run_plan", "load_store"]
