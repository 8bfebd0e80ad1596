"""Two stores' drops of the same scenes compared field by field: the same arithmetic under two keys must give
the same records (issue 42: the "tiles" sums beside the wall are the mixed reciprocal tiles).

    python bench/same_drops.py STORE_A STORE_B [--h 1] [--name NAME]

Matches drops by (N, h/D, seed), compares every field of the records but those a setting's name or the run
itself changes (the key, the sums, the code, the timing and the machine: IGNORED), exactly, and writes
results/evidence/<name>.md; exit status 1 if any differs or no drop matches.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from solvers.ensemble.frames import load_store  # noqa: E402
from solvers.ensemble.record import VOLATILE_FIELDS  # noqa: E402
from solvers.provenance import markdown_footer  # noqa: E402

IGNORED = {"key", "sums", "code", "cpu", "target", "cpu_seconds", *VOLATILE_FIELDS}
MATCH = ["n_particles", "h_over_d", "seed"]


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    if isinstance(a, (list, tuple, np.ndarray)) or isinstance(b, (list, tuple, np.ndarray)):
        return np.array_equal(np.asarray(a, dtype=object), np.asarray(b, dtype=object))
    try:
        return bool(a == b) or (pd.isna(a) and pd.isna(b))
    except (TypeError, ValueError):
        return str(a) == str(b)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--h", type=float, default=None, help="only drops at this h/D")
    ap.add_argument("--name", default="same_drops")
    args = ap.parse_args(argv)
    command = " ".join(["python bench/same_drops.py", *sys.argv[1:]]) if argv is None else "python bench/same_drops.py"
    a, b = load_store(args.a), load_store(args.b)
    if args.h is not None:
        a, b = a[a["h_over_d"] == args.h], b[b["h_over_d"] == args.h]
    fields = sorted((set(a.columns) & set(b.columns)) - IGNORED - set(MATCH))
    pairs = a.merge(b, on=MATCH, suffixes=("_a", "_b"))
    differing = []
    for _, r in pairs.iterrows():
        bad = [f for f in fields if not _same(r[f + "_a"], r[f + "_b"])]
        if bad:
            differing.append((r["seed"], r["h_over_d"], bad))
    verdict = "identical" if pairs.shape[0] and not differing else "DIFFERENT"
    lines = [f"# The same scenes in two stores: {verdict}", "",
             f"`{args.a}` against `{args.b}`" + (f", h/D {args.h:g}" if args.h is not None else "") + ": "
             f"{pairs.shape[0]} drops matched by (N, h/D, seed), {len(fields)} fields compared exactly "
             f"({', '.join(fields)}); ignored: {', '.join(sorted(IGNORED))}.", "",
             f"{pairs.shape[0] - len(differing)} identical, {len(differing)} differing."]
    lines += [f"- seed {s}, h/D {h:g}: {', '.join(bad)}" for s, h, bad in differing[:20]]
    out = ROOT / "results" / "evidence" / f"{args.name}.md"
    out.write_text("\n".join(lines) + "\n\n" + markdown_footer(command) + "\n")
    print("\n".join(lines))
    return 0 if verdict == "identical" else 1


if __name__ == "__main__":
    raise SystemExit(main())
