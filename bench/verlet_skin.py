"""Issue 42, item 3: would a Verlet list (the last snapshot's neighbours, with a skin) spare the detector its
neighbour search?  Measured on drops as the protocol runs them (the `fast` preset's setting, snapshots every
2 tau).

A neighbour list built at the widest link plus a skin s stays exact while no pair can have closed by more
than s, i.e. while 2 max_i |dr_i - c| <= s, with dr_i particle i's displacement since the list was built and
c any common translation (here the displacements' mid-range, per component: a drop settling as a whole
costs nothing).  So the skin needed to keep one list for one snapshot interval is that bound over one
interval; the list then holds about ((L + s) / L)^3 times the pairs within the link L that the cell grid
finds from scratch.  Written to results/verlet_skin.md.

    python bench/verlet_skin.py [--seeds 2] [--until 400]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from solvers.breakup import SNAPSHOT_DT, DetectorBank, SnapshotGeometry  # noqa: E402
from solvers.integrators import get_method  # noqa: E402
from solvers.integrators.base import Sampler  # noqa: E402
from solvers.integrators.driver import drive  # noqa: E402
from solvers.provenance import markdown_footer  # noqa: E402
from solvers.report.markdown import markdown_table  # noqa: E402
from solvers.scene import Scene  # noqa: E402
from solvers.studies.work_precision.cells import BY_NAME, FAST_CELL  # noqa: E402

OUT = ROOT / "results" / "verlet_skin.md"
# The rule, declared before the first measurement: the cell grid tests the pairs in 27 cells of the link's
# width, 27 / (4 pi / 3) = 6.4 times the pairs within the link; a list is cheaper only if it holds fewer.
GRID_TESTS_PER_LINK_PAIR = 27.0 / (4.0 * math.pi / 3.0)


def skins(h: float, seed: int, until: float) -> pd.DataFrame:
    """Per snapshot interval: the widest link's length and the skin one interval needs."""
    cell = BY_NAME[FAST_CELL]
    scene = Scene(700, h, seed, cell.t_max)
    widest = DetectorBank(700, x0=0.0).widest_link
    snaps = []

    def keep(t, y):
        snaps.append((t, y.reshape(-1, 3).copy()))
        return False

    method = get_method(cell.method)
    drive(cell.method, method.solver, scene.rhs(cell.precision, sums=cell.sums), scene.y0(), 0.0, until,
          Sampler(np.arange(0.0, until + 0.5 * SNAPSHOT_DT, SNAPSHOT_DT), keep, keep=False), cell.control, 10**6)
    rows = []
    for (t0, a), (t1, b) in zip(snaps, snaps[1:]):
        d = b - a
        c = 0.5 * (d.max(axis=0) + d.min(axis=0))
        skin = 2.0 * float(np.linalg.norm(d - c, axis=1).max())
        link = widest * SnapshotGeometry(b).median_nn
        rows.append({"h/D": f"{h:g}", "seed": seed, "t": t1, "link": link, "skin": skin, "skin / link": skin / link,
                     "pairs factor": ((link + skin) / link) ** 3})
    return pd.DataFrame(rows)


def verdict(q: pd.DataFrame) -> str:
    worst = q["list pairs / link pairs (median)"].min()
    cheaper = worst < GRID_TESTS_PER_LINK_PAIR
    return (f"The cell grid tests about {GRID_TESTS_PER_LINK_PAIR:.1f} candidate pairs per pair within the link. "
            f"A list kept for one interval would hold, at the median interval, at least {worst:.3g} times the "
            "link's pairs: " + ("fewer, so a list could pay." if cheaper else
                                "more, so no list with a skin is cheaper than the search it would replace."))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--until", type=float, default=400.0)
    args = ap.parse_args(argv)
    command = "python bench/verlet_skin.py" + (f" --seeds {args.seeds}" if args.seeds != 2 else "") + (
        f" --until {args.until:g}" if args.until != 400.0 else "")
    per = pd.concat([skins(h, s, args.until) for h in (math.inf, 1.0) for s in range(args.seeds)])
    q = per.groupby("h/D", sort=False).agg(
        intervals=("skin", "size"), link_median=("link", "median"),
        skin_min=("skin / link", "min"), skin_median=("skin / link", "median"), skin_max=("skin / link", "max"),
        pairs_factor_median=("pairs factor", "median")).reset_index()
    q.columns = ["h/D", "snapshot intervals", "widest link (median) [D]", "skin / link (min)",
                 "skin / link (median)", "skin / link (max)", "list pairs / link pairs (median)"]
    text = "\n".join([
        "# Would a Verlet list spare the detector its neighbour search? (issue 42, item 3)", "",
        f"The `fast` preset's setting (`{FAST_CELL}`), N = 700, seeds 0..{args.seeds - 1}, from t = 0 to "
        f"{args.until:g} tau, snapshots every {SNAPSHOT_DT:g} tau. Skin: what one snapshot interval needs, "
        "2 max_i |dr_i - c| (c the displacements' mid-range, so the drop's own settling is free). "
        "List pairs / link pairs: ((L + skin) / L)^3, the candidate pairs such a list would hold against the "
        "pairs the cell grid finds.", "",
        markdown_table(q), "", verdict(q), "",
        markdown_footer(command), ""])
    OUT.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
