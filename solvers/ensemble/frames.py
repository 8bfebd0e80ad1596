"""A store's drops as a pandas DataFrame: the user's loader (load_store) and the one reader of a study's cell
(cut_frame), both over Store.frame (compacted records and per-drop ones alike)."""
from __future__ import annotations

import math

from .store import Store, is_store, require_store


def cut_frame(path, h_values=None, seeds: int | None = None, n_particles: int | None = None) -> "pd.DataFrame":
    """The one reader of a study's cell: the store's drops (Store.frame, h_over_d as float) at these h/D, with
    seeds below `seeds` and of N = n_particles where given; an empty frame where path holds none."""
    import pandas as pd

    if not is_store(path):
        return pd.DataFrame()
    df = Store(path).frame()
    if df.empty:
        return df
    df["h_over_d"] = df["h_over_d"].astype(float)
    keep = pd.Series(True, index=df.index)
    if h_values is not None:
        keep &= df["h_over_d"].isin(list(h_values))
    if seeds is not None:
        keep &= df["seed"] < seeds
    if n_particles is not None:
        keep &= df["n_particles"] == n_particles
    return df if keep.all() else df[keep]


def load_store(path) -> "pd.DataFrame":
    """Every drop of the store at `path` as a pandas DataFrame, one row per drop: its settings, how the run
    ended and the detector's outcome; the list fields (z_path: [t, z] pairs every 10 tau; fragment_sizes)
    as Python lists; each detector variant's outcome as variants/<name>/<field> columns.

    Reads the compacted records (records.parquet, checked against its own count and checksum) and any
    per-drop records beside them."""
    root = require_store(path)
    df = Store(root).frame()
    if df.empty:
        return df
    df["h_over_d"] = df["h_over_d"].astype(float)
    for col in [c for c in df.columns if c == "z_path" or c.endswith("fragment_sizes")]:
        df[col] = [v if isinstance(v, list) else None if v is None or (isinstance(v, float) and math.isnan(v))
                   else _as_list(v) for v in df[col]]  # a record's lists are lists already: no deep walk
    return df


def _as_list(v):
    """A list field as Python lists (parquet gives nested numpy arrays, the records lists)."""
    return [_as_list(x) if hasattr(x, "__len__") else x.item() if hasattr(x, "item") else x for x in v]
