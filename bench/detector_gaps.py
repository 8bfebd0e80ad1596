"""How long do reconnections and bending dips last in real runs?  The check behind the detector's MAX_GAP.

Runs drops at the paper's settings (ode113 rtol 1e-3, mixed precision, the
detector variants on, so each run goes on past break-up), keeps the main
detector's per-snapshot measurements, and counts, up to the main detector's
confirmation:
- reconnections: stretches of snapshots with fewer than 2 fragments between
  two split snapshots;
- bending dips: stretches below BEND between two bent snapshots;
by their length in snapshots.  MAX_GAP was set beforehand from the noise
argument in solvers/breakup.py; this measures whether short flicker and long
healing are in fact apart.  Also the sampling noise of the bending amplitude
on the still-spherical drop (t <= 40 tau) against 2/sqrt(N_body).

    python bench/detector_gaps.py [--seeds 10] [--h inf,2.5,0.75]
writes results/detector_gaps.md and .json.
"""
from __future__ import annotations

import argparse
import math
import shlex
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent.parent / "results"
BINS = ((1, 1), (2, 2), (3, 3), (4, 5), (6, 10), (11, 10**9))


def _stretches(flags: list[bool]) -> list[int]:
    """Lengths of the runs of False lying between two True entries."""
    out, last, run = [], None, 0
    for f in flags:
        if f:
            if last is not None and run:
                out.append(run)
            last, run = True, 0
        elif last is not None:
            run += 1
    return out


def _one(args):
    import numba

    from solvers.breakup import BEND
    from solvers.ensemble import DropSpec, run_drop
    from solvers.scene import Scene

    numba.set_num_threads(1)
    h, seed = args
    spec = DropSpec(Scene(700, h, seed), sensitivity=True, precision="mixed")
    rec = run_drop(spec, keep_history=True)
    hist = rec.history or []
    early = [s.bend * math.sqrt(s.body_size) for s in hist if s.t <= 40.0]
    return {"h": h, "seed": seed, "broke": rec.broke, "status": rec.status,
            "reconnections": _stretches([s.n_fragments >= 2 for s in hist]),
            "dips": _stretches([s.bend >= BEND for s in hist]),
            "noise_sqrtN": early}


def _binned(lengths: list[int]) -> list[int]:
    c = Counter(lengths)
    return [sum(v for k, v in c.items() if lo <= k <= hi) for lo, hi in BINS]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--h", default="inf,2.5,0.75")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    command = "python bench/detector_gaps.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    hs = [float(v) for v in args.h.split(",")]
    jobs = [(h, s) for h in hs for s in range(args.seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        out = list(pool.map(_one, jobs))
    from solvers.breakup import MAX_GAP, SNAPSHOT_DT
    from solvers.provenance import markdown_footer, write_json

    labels = [f"{lo}" if lo == hi else (f"{lo}-{hi}" if hi < 10**9 else f">{lo - 1}") for lo, hi in BINS]
    rows, payload = [], {"max_gap_tau": MAX_GAP, "snapshot_dt": SNAPSHOT_DT, "bins_snapshots": labels, "per_h": {}}
    for h in hs + [None]:
        sel = [r for r in out if h is None or r["h"] == h]
        rec = [n for r in sel for n in r["reconnections"]]
        dip = [n for r in sel for n in r["dips"]]
        noise = np.array([v for r in sel for v in r["noise_sqrtN"]])
        name = "all" if h is None else ("inf" if not math.isfinite(h) else f"{h:g}")
        payload["per_h"][name] = {"drops": len(sel), "reconnections": _binned(rec), "dips": _binned(dip),
                                  "bend_noise_times_sqrt_n_median": float(np.median(noise)) if len(noise) else None}
        rows.append(f"| {name} | {len(sel)} | " + " / ".join(map(str, _binned(rec))) + " | "
                    + " / ".join(map(str, _binned(dip))) + " | "
                    + (f"{np.median(noise):.2f}" if len(noise) else "") + " |")
    lines = ["# Reconnections and bending dips in real runs, by length", "",
             f"Drops: N = 700, ode113 rtol 1e-3, mixed precision, seeds 0-{args.seeds - 1} at h/D = {args.h}; "
             f"snapshots every {SNAPSHOT_DT:g} tau, counted up to the main detector's confirmation. The detector "
             f"tolerates gaps up to MAX_GAP = {MAX_GAP:g} tau = {MAX_GAP / SNAPSHOT_DT:g} snapshots.", "",
             f"Counts per gap length in snapshots ({' / '.join(labels)}):", "",
             "| h/D | drops | reconnections | bending dips | median bend x sqrt(N_body), t <= 40 tau |",
             "|---|---|---|---|---|", *rows, "",
             "A bending amplitude that is pure sampling noise has bend x sqrt(N_body) of order 2 (the m = 2 and 3 "
             "modes of N_body random points, over the residual thickness).", ""]
    write_json(RESULTS / "detector_gaps.json", {**payload, "drops": out}, command)
    (RESULTS / "detector_gaps.md").write_text("\n".join(lines) + "\n" + markdown_footer(command))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
