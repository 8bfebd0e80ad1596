"""Issue 42, item 2: the order-limit and step-size-controller levers, counted on paired drops.

Each lever is ode113 with one rule changed, run on the same drops (seeds 0..S-1 at h/D inf and 1) as the
`paper` preset's setting (ode113 rtol 1e-3, float64, reciprocal wall sums) through the one driver loop, over
the same window of physical time, 0 to HORIZON tau: the compact drop before its median break-up, where every
drop still is.  Counts only (evaluations, steps, rejections), so the machine's load does not enter.

Why a fixed window, not the whole drop: a drop's path is chaotic in its setting (two settings part after a
few tau), and with it its break-up time, and a drop's evaluations per tau fall several-fold as it stretches
and thins.  The first count of this bench (whole drops to break-up, evaluations per tau) gave paired ratios
from 0.2 to 4.6 for one lever on eight seeds: the drop's fate, not the lever.  Over a fixed window every
setting integrates statistically the same drop, so the paired ratio (a drop's evaluations to HORIZON over the
same drop's under unchanged ode113, its median over the seeds) measures the lever.  When a drop breaks is
the statistical cell's question, not this one's.

The rule for a lever, declared before the levers were counted: it goes on to a statistical cell (the only
judge of equivalence) only if its median paired ratio is at most KEEP_BELOW at both h/D, i.e. it saves at
least 10 % of the evaluations, the least a 300-drop cell's cost figure resolves beside its chaos spread.

    python bench/evaluation_levers.py [--seeds 16] [--workers 2]
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # one thread per worker, as the protocol's workers

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from solvers.integrators import ODE113  # noqa: E402
from solvers.integrators.base import Sampler  # noqa: E402
from solvers.integrators.driver import drive  # noqa: E402
from solvers.provenance import markdown_footer  # noqa: E402
from solvers.report.markdown import markdown_table  # noqa: E402
from solvers.scene import Scene  # noqa: E402
from solvers.studies.work_precision.cells import BY_NAME, PAPER_PRESET_CELL  # noqa: E402

KEEP_BELOW = 0.90  # declared before the first run (see the docstring)
HORIZON = 200.0  # tau: the window every drop is integrated over (the paper cell's median break-up is later)
HS = (math.inf, 1.0)
OUT = ROOT / "results" / "evaluation_levers.md"


def _limited(order: int):
    class Limited(ODE113):
        def __init__(self, *args, **kw):
            super().__init__(*args, max_order=order, **kw)
    Limited.__name__ = f"ODE113MaxOrder{order}"
    return Limited


class Ramp(ODE113):
    ramp = True


# name -> (solver class, what changes); "ode113" first: the unchanged method every ratio is taken against
LEVERS = {
    "ode113": (ODE113, "none (MATLAB's: orders 1-12; h doubled, kept, or reduced)"),
    "max order 4": (_limited(4), "orders 1-4"),
    "max order 6": (_limited(6), "orders 1-6"),
    "max order 8": (_limited(8), "orders 1-8"),
    "ramp": (Ramp, "h raised to the step whose estimate meets 0.5 rtol (at most 2x) instead of kept"),
}


def one_drop(job: tuple[str, float, int]) -> dict:
    lever, h, seed = job
    cell = BY_NAME[PAPER_PRESET_CELL]
    cls = LEVERS[lever][0]
    scene = Scene(700, h, seed, cell.t_max)
    res = drive(lever, cls, scene.rhs(cell.precision, sums=cell.sums), scene.y0(), 0.0, HORIZON,
                Sampler(np.array([HORIZON]), None, keep=False), cell.control, 1_000_000)
    row = {"lever": lever, "h/D": f"{h:g}", "seed": seed, "status": res.status, "t_final": res.t_final,
           "nfev": res.nfev, "nsteps": res.nsteps, "nfailed": res.nfailed}
    print(row, flush=True)
    return row


def summary(drops: pd.DataFrame) -> pd.DataFrame:
    base = drops[drops["lever"] == "ode113"].set_index(["h/D", "seed"])
    rows = []
    for (lever, h), g in drops.groupby(["lever", "h/D"], sort=False):
        g = g.set_index(["h/D", "seed"])
        ratio = g["nfev"] / base.loc[g.index, "nfev"]
        rows.append({"lever": lever, "h/D": h, "drops": len(g), "failed": int((g["status"] < 0).sum()),
                     "median evaluations": g["nfev"].median(),
                     "rejected / accepted": g["nfailed"].sum() / g["nsteps"].sum(),
                     "paired ratio (median)": ratio.median(), "paired ratio (min)": ratio.min(),
                     "paired ratio (max)": ratio.max()})
    return pd.DataFrame(rows)


def verdicts(table: pd.DataFrame) -> list[str]:
    lines = []
    for lever, g in table[table["lever"] != "ode113"].groupby("lever", sort=False):
        worst = g["paired ratio (median)"].max()
        go = bool(worst <= KEEP_BELOW and (g["failed"] == 0).all())
        lines.append(f"- **{lever}**: median paired ratio at most {worst:.3f} over the h/D; "
                     + ("saves at least 10 %: goes on to a statistical cell." if go else
                        f"above {KEEP_BELOW:g} (or a drop failed): no cell, not a lever for this setting."))
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    command = "python bench/evaluation_levers.py" + (f" --seeds {args.seeds}" if args.seeds != 16 else "")
    jobs = [(lever, h, s) for h in HS for s in range(args.seeds) for lever in LEVERS]
    with ProcessPoolExecutor(args.workers) as pool:
        drops = pd.DataFrame(list(pool.map(one_drop, jobs)))
    table = summary(drops)
    cell = BY_NAME[PAPER_PRESET_CELL]
    text = "\n".join([
        "# The order-limit and controller levers (issue 42, item 2)", "",
        f"ode113 with one rule changed, on the same {args.seeds} drops per h/D (seeds 0..{args.seeds - 1}, N = 700) "
        f"as the `paper` preset's setting (`{PAPER_PRESET_CELL}`: rtol {cell.control.rtol:g}, {cell.precision}, "
        f"{cell.sums} sums), each from t = 0 to {HORIZON:g} tau. Paired ratio: a drop's evaluations over the same "
        f"drop's under unchanged ode113. "
        f"Rule, declared before the first run: a lever goes on to a statistical cell only if its median paired "
        f"ratio is at most {KEEP_BELOW:g} at both h/D.", "",
        markdown_table(pd.DataFrame([{"lever": k, "what changes": v[1]} for k, v in LEVERS.items()])), "",
        markdown_table(table), "", *verdicts(table), "",
        "## Every drop", "", markdown_table(drops), "", markdown_footer(command), ""])
    OUT.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
