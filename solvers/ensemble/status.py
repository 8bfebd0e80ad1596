"""The status command: what a store holds, read without changing it."""
from __future__ import annotations

import json
import math
from pathlib import Path

from .claims import claim_alive, claim_token
from .record import RERUN_REASON
from .store import Store, require_store
from .store_settings import SETTINGS_FILE, setting_of


def store_status(path) -> str:
    """The status command's text: counts by outcome and h/D, live claims, quarantined records, settings."""
    root = require_store(path)
    store = Store(root)
    held = dict(store.compacted().records)
    loose = {p: json.loads(p.read_text()) for p in sorted(store.drops.glob("*.json")) if _readable(p)}
    held.update({p.stem: rec for p, rec in loose.items() if store._loose(rec)})
    stored = list(held.values())
    claim_files = sorted(store.drops.glob(".*.claim"))
    claims = [p for p in claim_files if claim_alive(claim_token(p))]
    stale = [p for p in claim_files if p not in claims]
    unreadable = [p.name for p in sorted(store.drops.glob("*.json")) if not _readable(p)]
    set_aside = sorted((root / "corrupt").glob("*.json")) if (root / "corrupt").is_dir() else []
    corrupt = [p.name for p in set_aside if not _readable(store.drops / p.name)]  # not yet recomputed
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
    settings = store.data / SETTINGS_FILE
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
