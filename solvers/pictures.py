"""Side views of drops at and around the detected destabilization time (cf. the paper's shape-evolution figure).

Drops are taken from a store, re-run with their snapshots kept, and drawn with gravity pointing down: x against y (along the wall) and x against
z (normal to the wall, wall at the left edge where there is one).
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .breakup import fragments
from .ensemble import DropSpec, run_drop


def pick(records: list[dict], count: int) -> list[dict]:
    """Broken drops spread over h/D: for each h (far to near), the lowest seed, until count."""
    broke = sorted((r for r in records if r.get("broke")), key=lambda r: (-float(r["h_over_d"]), r["seed"]))
    by_h: dict = {}
    for r in broke:
        by_h.setdefault(float(r["h_over_d"]), r)
    hs = sorted(by_h, key=lambda h: -h)
    if len(hs) > count:
        idx = np.linspace(0, len(hs) - 1, count).round().astype(int)
        hs = [hs[i] for i in idx]
    return [by_h[h] for h in hs]


def draw(records: list[dict], out: Path, command: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = []
    for rec in records:
        # the main detector alone: the sensitivity variants do not change what it finds
        spec = dataclasses.replace(DropSpec.from_record(rec), sensitivity=False)
        again = run_drop(spec, keep_every=1)
        if again["time"] != rec["time"]:
            # same code: bit-identical; another kernel build: chaos amplifies rounding into another history
            print(f"note: re-run of {rec['key']} (stored by code {rec.get('code')}) detected T = "
                  f"{again['time']}, the store has {rec['time']}; drawing the re-run")
        if not again.get("broke"):
            print(f"note: re-run of {rec['key']} did not break by t_max; skipped")
            continue
        kept = dict(again["_kept"])
        times = sorted(kept)
        T, split, confirm = again["time"], again["split_time"], again["confirm_time"]
        want = [max(times[0], T - 100.0), T, split, confirm]
        rows.append((rec, [(t, kept[min(times, key=lambda s: abs(s - t))]) for t in want]))
    if not rows:
        raise ValueError("none of the chosen drops broke when re-run")
    fig, axes = plt.subplots(2 * len(rows), 4, figsize=(13, 5.2 * len(rows)), squeeze=False)
    labels = ["T - 100", "T (bending onset)", "split", "confirmed"]
    for i, (rec, shots) in enumerate(rows):
        min_size = max(2, int(math.ceil(rec["detector_min_fragment"] * rec["n_particles"])))
        for j, (t, pos) in enumerate(shots):
            frags = fragments(pos, rec["detector_link"], min_size)
            body = np.concatenate(frags) if frags else np.arange(len(pos))
            centre = pos[body].mean(axis=0)
            colour = np.full(len(pos), -1)
            for k, f in enumerate(frags):
                colour[f] = k
            for row, (c, name) in enumerate(((1, "y (along wall)"), (2, "z (from wall)"))):
                ax = axes[2 * i + row, j]
                tail = colour < 0
                ax.scatter(pos[tail, c], pos[tail, 0], s=1, c="0.6")
                for k in range(len(frags)):
                    m = colour == k
                    ax.scatter(pos[m, c], pos[m, 0], s=2, c=f"C{k}")
                span = 3.0
                ax.set_xlim(centre[c] - span, centre[c] + span)
                ax.set_ylim(centre[0] - span, centre[0] + span)
                if c == 2 and math.isfinite(float(rec["h_over_d"])):
                    ax.axvline(0.0, color="k", lw=2)
                ax.set_aspect("equal")
                ax.tick_params(labelsize=6)
                if row == 0:
                    ax.set_title(f"h/D = {float(rec['h_over_d']):g}, seed {rec['seed']}: {labels[j]}, "
                                 f"t = {t:.0f}", fontsize=8)
                ax.set_xlabel(name, fontsize=7)
                ax.set_ylabel("x (gravity down)", fontsize=7)
    fig.text(0.01, 0.002, command + "  (colours: fragments; grey: tail)", fontsize=7)
    fig.tight_layout()
    path = Path(out) / "breakup_snapshots.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
