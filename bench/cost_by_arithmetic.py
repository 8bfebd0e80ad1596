"""What one velocity evaluation costs in each arithmetic and on each CPU, from the study's records.

    python bench/cost_by_arithmetic.py [--root results/statistics]

Per cell, h/D, CPU model and arithmetic (a record's `cpu` and `target`; DropRecord.arithmetic): the drops
that ran on COST_THREADS Numba threads, and the median of their CPU seconds per velocity evaluation
(the worker's whole CPU time for the drop, integrator and detector included, over its nfev).  It answers
what the store target costs on a host whose native arithmetic differs (an Intel AVX-512 host computing
the Zen 1 host's, say) from records of one run, never a stopwatch: drops of one cell run the same
kernels at the same N, so their cost per evaluation hardly depends on the seed.

Writes results/statistics/cost_by_arithmetic.md and .json (the command, machine and versions beside them).
"""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import solvers  # noqa: F401,E402  (before NumPy, as every script here)
import numpy as np  # noqa: E402

from solvers.ensemble import DropRecord  # noqa: E402
from solvers.ensemble.store import Store  # noqa: E402
from solvers.provenance import markdown_footer, write_json  # noqa: E402
from solvers.report.cells import COST_THREADS, UNRECORDED_CPU  # noqa: E402
from solvers.studies.work_precision import CELLS  # noqa: E402


def rows(root: Path, cells=CELLS) -> list[dict]:
    """One row per cell, h/D (the images cost more than the free-space sums), CPU and arithmetic present in
    the stores under root."""
    out = []
    for cell in cells:
        store = cell.path(root)
        store = store if store.is_absolute() else ROOT / store  # a shared store is named from the repository
        if not store.is_dir():
            continue
        groups: dict = {}
        for d in Store(store).stored():
            rec = DropRecord.from_json(d)
            if rec.threads != COST_THREADS or not rec.cpu_seconds or not (rec.run or {}).get("nfev"):
                continue
            groups.setdefault((rec.h_over_d, rec.cpu or UNRECORDED_CPU, rec.arithmetic), []).append(
                1e3 * rec.cpu_seconds / rec.run["nfev"])
        for (h, cpu, arithmetic), ms in sorted(groups.items(), key=lambda g: (-g[0][0], g[0][1:])):
            out.append({"cell": cell.name, "h_over_d": h, "cpu": cpu, "arithmetic": arithmetic, "drops": len(ms),
                        "ms_per_evaluation_median": float(np.median(ms)),
                        "ms_per_evaluation_p10": float(np.percentile(ms, 10)),
                        "ms_per_evaluation_p90": float(np.percentile(ms, 90))})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=ROOT / "results" / "statistics", help="the study's stores")
    args = ap.parse_args(argv)
    table = rows(args.root)
    if not table:
        print(f"no costed drops under {args.root}", file=sys.stderr)
        return 2
    command = "python bench/cost_by_arithmetic.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    lines = ["# CPU cost per velocity evaluation, by cell, CPU and arithmetic", "",
             f"From the records: drops run on {COST_THREADS} Numba thread; the worker's CPU seconds per drop over "
             "its velocity evaluations (integrator and detector included). 'unrecorded': records older than the "
             "cpu and target fields.", "",
             "| cell | h/D | CPU | arithmetic | drops | ms per evaluation, median (10th-90th percentile) |",
             "|---|---|---|---|---:|---|"]
    lines += [f"| {r['cell']} | {r['h_over_d']:g} | {r['cpu']} | {r['arithmetic']} | {r['drops']} | "
              f"{r['ms_per_evaluation_median']:.3g} ({r['ms_per_evaluation_p10']:.3g}-{r['ms_per_evaluation_p90']:.3g}) |"
              for r in table]
    out = args.root / "cost_by_arithmetic"
    out.with_suffix(".md").write_text("\n".join(lines) + "\n\n" + markdown_footer(command) + "\n")
    write_json(out.with_suffix(".json"), {"rows": table}, command)
    print(f"{len(table)} rows: {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
