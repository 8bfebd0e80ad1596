"""Side views of drops at and around the detected destabilization time (cf. the paper's shape-evolution figure).

What is drawn is what the store holds: the positions each drop kept at
T - 100 tau, T, the split and the confirmation, from the very run whose
outcome is in its record.  A drop is never re-run for a picture: chaos would
make the re-run a different drop with a different T.  Gravity points down:
x against y (along the wall) and x against z (normal to the wall, wall at the
left edge where there is one).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..breakup import BreakupDetector, fragments
from ..ensemble.record import DropRecord
from ..validation import InputError


class NoSnapshots(InputError):
    """A drop chosen for a picture has no stored snapshots."""


def pick(records: list[DropRecord], count: int, min_fragments: int = 2) -> list[DropRecord]:
    """Broken drops with stored snapshots spread over h/D: for each h (far to near), the lowest seed."""
    broke = sorted((r for r in records if r.broke and (r.outcome.n_fragments or 0) >= min_fragments
                    and r.snapshots_file is not None),
                   key=lambda r: (-r.h_over_d, r.seed))
    by_h: dict = {}
    for r in broke:
        by_h.setdefault(r.h_over_d, r)
    hs = sorted(by_h, key=lambda h: -h)
    if len(hs) > count:
        idx = np.linspace(0, len(hs) - 1, count).round().astype(int)
        hs = [hs[i] for i in idx]
    return [by_h[h] for h in hs]


def stored_views(store, records: list[DropRecord]) -> list[tuple[DropRecord, list]]:
    """For each record its stored (t, positions) at T - 100, T, split, confirmation; refuses a drop without."""
    rows = []
    for rec in records:
        shots = store.snapshots(rec)
        if shots is None:
            raise NoSnapshots(f"drop {rec.key} has no stored snapshots (only drops run with snapshots kept, "
                              "by default seeds below 30, can be drawn)")
        rows.append((rec, [shots[label] for label in BreakupDetector.SNAPSHOT_LABELS]))
    return rows


def draw(store, records: list[DropRecord], out: Path, command: str, name: str = "breakup_snapshots.png") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = stored_views(store, records)
    if not rows:
        raise InputError("no drops to draw")
    fig, axes = plt.subplots(2 * len(rows), 4, figsize=(13, 5.2 * len(rows)), squeeze=False)
    labels = ["T - 100", "T (bending onset)", "split", "confirmed"]
    for i, (rec, shots) in enumerate(rows):
        params = rec.detector_parameters()
        min_size = params.min_size(rec.n_particles)
        for j, (t, pos) in enumerate(shots):
            frags = fragments(pos, params.link, min_size)
            body = np.concatenate(frags) if frags else np.arange(len(pos))
            centre = pos[body].mean(axis=0)
            colour = np.full(len(pos), -1)
            for k, f in enumerate(frags):
                colour[f] = k
            for row, (c, axis_name) in enumerate(((1, "y (along wall)"), (2, "z (from wall)"))):
                ax = axes[2 * i + row, j]
                tail = colour < 0
                ax.scatter(pos[tail, c], pos[tail, 0], s=1, c="0.6")
                for k in range(len(frags)):
                    m = colour == k
                    ax.scatter(pos[m, c], pos[m, 0], s=2, c=f"C{k}")
                span = 3.0
                ax.set_xlim(centre[c] - span, centre[c] + span)
                ax.set_ylim(centre[0] - span, centre[0] + span)
                if c == 2 and math.isfinite(rec.h_over_d):
                    ax.axvline(0.0, color="k", lw=2)
                ax.set_aspect("equal")
                ax.tick_params(labelsize=6)
                if row == 0:
                    sizes = "/".join(str(len(f)) for f in frags)
                    ax.set_title(f"h/D = {rec.h_over_d:g}, seed {rec.seed}: {labels[j]}, "
                                 f"t = {t:.0f}\nfragments {sizes or 'none'}", fontsize=8)
                ax.set_xlabel(axis_name, fontsize=7)
                ax.set_ylabel("x (gravity down)", fontsize=7)
    fig.text(0.01, 0.002, command + "  (stored positions of the recorded run; colours: fragments; grey: tail)",
             fontsize=7)
    fig.tight_layout()
    path = Path(out) / name
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
