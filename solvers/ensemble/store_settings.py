"""One store, one setting: what a store's drops must share, written once before its first drop, and the
refusals (in the user's own flag names) when a run or a report would mix settings."""
from __future__ import annotations

import json
import math
import os

from ..validation import InputError
from ..ladder import auto_model
from ..mobility import Sums


SETTING_COLUMNS = ("n_particles", "t_max", "method", "rtol", "atol", "dt", "snapshot_dt", "sensitivity",
                   "precision", "max_nfev", "backend", "size", "exclusion", "method_provider", "backend_provider")
# the wall model is a setting per h/D, not per store: free space has none, and `auto` picks one per distance;
# what a store must not do is hold two models at one h/D


PER_H_SETTING = "model"
# and so are the wall sum's pair order (mobility.Sums): free space has one sum, so the setting is absent there;
# what a store must not do is hold two orders beside the wall
WALL_SETTING = "sums"


def _full_images_at_wall(settings: dict) -> bool:
    """Whether a drop of these settings sums every image beside the wall: the one sum with two orders."""
    return math.isfinite(float(settings["h_over_d"])) and settings.get(PER_H_SETTING, "blake") == "blake"


def wall_setting_conflict(values) -> str | None:
    """Why drops beside the wall with these sums cannot share a store, or None."""
    held = sorted({Sums.ORDERED.value if v is None or (isinstance(v, float) and math.isnan(v)) else str(v)
                   for v in values})
    if len(held) <= 1:
        return None
    return f"holds drops beside the wall with sums {' and '.join(held)}: a store holds one arithmetic (--sums)"


SETTINGS_FILE = "settings.json"  # the store's one setting, written once, atomically, before its first drop


def setting_of(settings: dict) -> dict:
    """The part of a drop's settings that must be equal across one store (all but h/D and seed)."""
    return {k: settings.get(k) for k in sorted(settings) if k in SETTING_COLUMNS or k.startswith("detector_")}


# a setting as the command line spells it (a record's field names are not what a user typed)
SETTING_FLAGS = {"n_particles": "--n-particles", "t_max": "--t-max", "method": "--method", "rtol": "--rtol",
                 "atol": "--atol", "dt": "--dt", "precision": "--precision", "sensitivity": "--sensitivity",
                 "backend": "--backend", "size": "--size", "exclusion": "--start", "max_nfev": "--max-nfev",
                 "sums": "--sums", "method_provider": "the --method plugin's version",
                 "backend_provider": "the --backend plugin's version"}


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
    store.refuse_if_view("run into")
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
    conflict = wall_model_conflict(held, models) or wall_setting_conflict(
        [rec.settings.get(WALL_SETTING) for rec in store.records() if _full_images_at_wall(rec.settings)]
        + [s.settings().get(WALL_SETTING) for s in specs if _full_images_at_wall(s.settings())])
    if conflict:
        raise InputError(f"the store at {store.root} {conflict}; give this run its own --out")
    store.root.mkdir(parents=True, exist_ok=True)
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
    if WALL_SETTING in df.columns:
        model = df[PER_H_SETTING] if PER_H_SETTING in df.columns else None
        full = (df["h_over_d"].astype(float) < math.inf) & (True if model is None else (model.isna() | (model == "blake")))
        conflict = wall_setting_conflict(df.loc[full, WALL_SETTING])
        if conflict:
            differing.append(conflict.removeprefix("holds drops beside the wall with "))
    if differing:
        raise InputError(f"the store at {root} holds drops run with different settings: {'; '.join(differing)}; "
                         "give each setting its own --out")
