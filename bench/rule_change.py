"""The detector's gap rule against the rule before it, drop by drop, on the same trajectories.

    python bench/rule_change.py --new results/paper_mixed --old results/paper_mixed_old_rule

For every drop of the new store (run with the detector variants), the main
detector (gap rule) against its "gap_0" variant (the rule before the gap),
which saw the same snapshots: per h/D, how many drops the two date
differently, and the mean shift of T and L.  With --old, a store of the same
settings made by the code before the gap rule: its main outcomes must equal
the new store's gap_0 outcomes exactly (same trajectories, same rule), which
checks that the old rule survives as the variant.  Writes
results/detector_rule_change.md and .json.
"""
from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path

import numpy as np
import pandas as pd

RESULTS = Path(__file__).resolve().parent.parent / "results"
FIELDS = ("broke", "time", "length", "n_fragments", "retained", "split_time", "confirm_time")


def _h(h) -> str:
    return "inf" if not math.isfinite(float(h)) else f"{float(h):g}"


def main(argv=None) -> int:
    from solvers.provenance import markdown_footer, write_json
    from solvers.ensemble.store import Store

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--new", type=Path, required=True)
    p.add_argument("--old", type=Path)
    args = p.parse_args(argv)
    command = "python bench/rule_change.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    new = Store(args.new).records()
    rows, per_drop = [], []
    for r in new:
        v = (r.variants or {}).get("gap_0")
        if v is None or r.failed:
            continue
        o = r.outcome
        per_drop.append({"h_over_d": r.h_over_d, "seed": r.seed, "broke": r.broke, "broke_old": bool(v.broke),
                         "time": o.time, "time_old": v.time, "length": o.length, "length_old": v.length,
                         "split": o.split_time, "split_old": v.split_time})
    df = pd.DataFrame(per_drop)
    if df.empty:
        print("no drops with the gap_0 variant", file=sys.stderr)
        return 2
    for h, g in sorted(df.groupby("h_over_d"), key=lambda kv: -kv[0]):
        both = g[g["broke"] & g["broke_old"]]
        dt = np.log(both["time"].astype(float)) - np.log(both["time_old"].astype(float))
        dl = both["length"].astype(float) - both["length_old"].astype(float)
        rows.append({"h_over_d": _h(h), "drops": len(g), "broke_new": int(g["broke"].sum()),
                     "broke_old": int(g["broke_old"].sum()), "both_broke": len(both),
                     "same_T": int((both["time"] == both["time_old"]).sum()),
                     "earlier_T": int((both["time"] < both["time_old"]).sum()),
                     "later_T": int((both["time"] > both["time_old"]).sum()),
                     "mean_ln_T_shift": float(dt.mean()) if len(dt) else float("nan"),
                     "mean_L_shift": float(dl.mean()) if len(dl) else float("nan"),
                     "T_equals_split_new": int((both["time"] == both["split"]).sum()),
                     "T_equals_split_old": int((both["time_old"] == both["split_old"]).sum())})
    table = pd.DataFrame(rows)
    identity = None
    if args.old is not None:
        old = {(r.h_over_d, r.seed): r for r in Store(args.old).records()}
        same = differ = missing = 0
        for r in new:
            v = (r.variants or {}).get("gap_0")
            o = old.get((r.h_over_d, r.seed))
            if v is None or o is None:
                missing += 1
                continue
            if all(getattr(v, f) == getattr(o.outcome, f) for f in FIELDS):
                same += 1
            else:
                differ += 1
        identity = {"old_store": str(args.old), "identical": same, "different": differ, "unmatched": missing}
    lines = ["# The gap rule against the rule before it, on the same trajectories", "",
             f"Store `{args.new}`: main detector (gaps up to MAX_GAP bridged) against its variant gap_0 (the "
             "rule before), drop by drop. Shifts are new minus old over drops both count as broken; "
             "ln T shift x 100 is about the shift in %.", "",
             "| " + " | ".join(table.columns) + " |", "|" + "---|" * len(table.columns)]
    for _, r in table.iterrows():
        lines.append("| " + " | ".join(f"{v:.3g}" if isinstance(v, float) else str(v) for v in r) + " |")
    if identity is not None:
        lines += ["", f"Against `{identity['old_store']}` (made by the code before the gap rule): the new gap_0 "
                      f"outcome equals the stored main outcome in {identity['identical']} drops, differs in "
                      f"{identity['different']}, unmatched {identity['unmatched']} (fields: {', '.join(FIELDS)})."]
    write_json(RESULTS / "detector_rule_change.json", {"per_h": rows, "identity": identity}, command)
    (RESULTS / "detector_rule_change.md").write_text("\n".join(lines) + "\n\n" + markdown_footer(command))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
