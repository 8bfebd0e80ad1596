"""Where ode113's evaluations go over a drop (issue 42, item 2), at the paper setting (rtol 1e-3, float64).

Two views, both counts (load-independent), written to results/evaluation_anatomy.md:
1. From the committed records of the work-precision study's paper cell (600 drops): the share of the
   evaluations spent by drops that never break (they run to T_k), evaluations per tau of broken and unbroken
   drops, the rejected-step fraction, and the share of a broken drop's run after its break-up time T (the
   detector's split and confirmation).
2. Step by step on a few drops (seeds 0..S-1 at h/D inf and 1): evaluations in the start phase (orders
   rising, the step doubling), by order, in rejected steps, and the step size against the closest pair and
   the lowest particle.

    python bench/evaluation_anatomy.py [--seeds 2]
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

from solvers.breakup import BreakupDetector  # noqa: E402
from solvers.ensemble.frames import load_store  # noqa: E402
from solvers.integrators import ODE113, Tolerance  # noqa: E402
from solvers.integrators.base import Sampler  # noqa: E402
from solvers.integrators.driver import drive  # noqa: E402
from solvers.provenance import markdown_footer  # noqa: E402
from solvers.report.markdown import markdown_table  # noqa: E402
from solvers.scene import Scene  # noqa: E402
from solvers.studies.work_precision.cells import BY_NAME, PAPER_CELL  # noqa: E402

STEPS: list = []  # (t, h, order, rejected so far, phase1) after each accepted step of the drop running


class RecordingODE113(ODE113):
    """ode113 that notes each accepted step; the same steps, the same numbers."""

    def _step_impl(self):
        ok, msg = super()._step_impl()
        if ok:
            STEPS.append((self.t, self.hlast, self.order, self.nfailed, self.phase1))
        return ok, msg


def records_view() -> pd.DataFrame:
    df = load_store(ROOT / "results" / "statistics" / PAPER_CELL)
    rows = []
    for h, g in df.groupby("h_over_d"):
        broke = g["broke"].astype(bool)
        b = g[broke]
        rows.append({
            "h/D": f"{h:g}", "drops": len(g), "unbroken by T_k": int((~broke).sum()),
            "evaluation share of the unbroken": g.loc[~broke, "nfev"].sum() / g["nfev"].sum(),
            "median evaluations, broken": b["nfev"].median(), "median evaluations, unbroken": g.loc[~broke, "nfev"].median(),
            "evaluations per tau, broken": (b["nfev"] / b["t_final"]).median(),
            "evaluations per tau, unbroken": (g.loc[~broke, "nfev"] / g.loc[~broke, "t_final"]).median(),
            "rejected / accepted steps": g["nfailed"].sum() / g["nsteps"].sum(),
            "share of a broken drop's run after T": ((b["t_final"] - b["time"]) / b["t_final"]).median(),
        })
    return pd.DataFrame(rows)


def closest(y: np.ndarray) -> tuple[float, float]:
    p = y.reshape(-1, 3)
    d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    return float(np.sqrt(d2.min())), float(p[:, 2].min())


def steps_view(seeds: int) -> pd.DataFrame:
    cell = BY_NAME[PAPER_CELL]
    rows = []
    for h in (math.inf, 1.0):
        for seed in range(seeds):
            STEPS.clear()
            scene = Scene(700, h, seed, cell.t_max)
            detector = BreakupDetector(700, x0=float(scene.centre[0]))
            samples = np.arange(0.0, scene.t_max + 1.0, 2.0)
            samples = samples[samples <= scene.t_max]
            gaps, heights, times = [], [], []

            def observer(t, y):
                gap, low = closest(y)
                gaps.append(gap)
                heights.append(low)
                times.append(t)
                return detector(t, y)

            # the one driver loop every drop runs through, with the recording solver in ode113's place
            res = drive("ode113", RecordingODE113, scene.rhs("float64"), scene.y0(), 0.0, scene.t_max,
                        Sampler(samples, observer, keep=False), Tolerance(), 1_000_000)
            s = pd.DataFrame(STEPS, columns=["t", "h", "order", "rejected", "phase1"])
            start = int(s["phase1"].sum())
            h_at = np.interp(times, s["t"], s["h"].abs())
            rows.append({
                "h/D": f"{h:g}", "seed": seed, "broke": bool(detector.outcome.broke), "t_final": res.t_final,
                "evaluations": res.nfev, "accepted steps": len(s), "rejected steps": res.nfailed,
                "start-phase steps": start, "median order": float(s["order"].median()),
                "steps at order <= 4": float((s["order"] <= 4).mean()),
                "median h (tau)": float(s["h"].abs().median()),
                "Spearman(h, closest pair)": float(pd.Series(h_at).corr(pd.Series(gaps), method="spearman")),
                "Spearman(h, lowest particle)": (float(pd.Series(h_at).corr(pd.Series(heights), method="spearman"))
                                                 if math.isfinite(h) else float("nan")),
            })
            print(rows[-1], flush=True)
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args(argv)
    command = "python bench/evaluation_anatomy.py" + (f" --seeds {args.seeds}" if args.seeds != 2 else "")
    rec, steps = records_view(), steps_view(args.seeds)
    text = "\n".join([
        "# Where ode113's evaluations go over a drop", "",
        f"The paper setting (ode113 rtol 1e-3, atol 1e-6, float64, N = 700). `{command}`", "",
        f"## From the records of `results/statistics/{PAPER_CELL}` (every drop of the cell)", "",
        markdown_table(rec), "",
        "## Step by step (each drop as the protocol runs it, its samples every 2 tau)", "",
        markdown_table(steps), "", markdown_footer(command), ""])
    out = ROOT / "results" / "evaluation_anatomy.md"
    out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
