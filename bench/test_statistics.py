"""Accuracy of the statistics, not only of trajectories: Table IV rows (h/D = inf, 1; 30 drops each)
recomputed with other methods, tolerances and precision, against ode113 at rtol 1e-3 in float64.

The ensembles live in resumable stores under results/statistics/ (the baseline
is the paper-protocol store results/paper).  By default this compares the stores
that exist; `pytest bench/test_statistics.py --full` first runs (or resumes) the
missing drops, about an hour on 2 cores.  Writes results/statistics/comparison.{csv,md,png}.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from solvers.ensemble import LocalExecutor, make_specs, run_ensemble
from solvers.provenance import markdown_footer
from solvers.store import Store
from solvers.tables import table4

VARIANTS = {  # store name: (method, rtol, atol, precision)
    # the baseline's settings again, run by a later kernel build (centred coordinates, blocked sums): it
    # differs from the baseline only by rounding, so it measures the spread between chaotic replicas
    "ode113_rtol1e-3_replica": ("ode113", 1e-3, 1e-6, "float64"),
    "ode113_rtol1e-3_mixed": ("ode113", 1e-3, 1e-6, "mixed"),
    "ode113_rtol1e-5": ("ode113", 1e-5, 1e-8, "float64"),
    "vode-adams_rtol1e-3": ("vode-adams", 1e-3, 1e-6, "float64"),
    "lsoda_rtol1e-3": ("lsoda", 1e-3, 1e-6, "float64"),
}
H = [math.inf, 1.0]


def _rows(df, label):
    df = df[df["h_over_d"].astype(float).isin(H) & (df["n_particles"] == 700) & (df["seed"] < 30)].copy()
    df["h_over_d"] = df["h_over_d"].astype(float)
    t4 = table4(df)
    t4.insert(0, "settings", label)
    t4["n_drops"] = [int((df["h_over_d"] == (math.inf if h == "inf" else float(h))).sum()) for h in t4["h_over_d"]]
    return t4


def test_statistics_against_baseline(results_dir, full):
    base_store = results_dir / "paper"
    if not (base_store / "drops").is_dir():
        pytest.skip("no paper-protocol store at results/paper: run python -m solvers tables --preset paper")
    base = Store(base_store).frame()
    base = base[(base["method"] == "ode113") & (base["rtol"] == 1e-3)]
    tables = [_rows(base, "ode113 rtol 1e-3 float64 (baseline)")]
    for name, (method, rtol, atol, precision) in VARIANTS.items():
        root = results_dir / "statistics" / name
        if full:
            specs = make_specs(700, H, 30, method, rtol, atol, None, 3920.0, precision=precision)
            run_ensemble(specs, Store(root), LocalExecutor())
        if not (root / "drops").is_dir():
            continue
        df = Store(root).frame()
        if df.empty:
            continue
        tables.append(_rows(df, f"{method} rtol {rtol:g} {precision}" + (" (replica)" if "replica" in name else "")))
    if len(tables) < 2:
        pytest.skip("no comparison stores yet (results/statistics/*)")
    out = pd.concat(tables, ignore_index=True)
    b = out[out["settings"].str.endswith("(baseline)")].set_index("h_over_d")
    for q in ("length", "time"):
        out[f"{q}_shift_sigma"] = [
            (r[q] - b.loc[r["h_over_d"], q]) / math.hypot(r[f"{q}_err"], b.loc[r["h_over_d"], f"{q}_err"])
            for _, r in out.iterrows()]
    dest = results_dir / "statistics"
    dest.mkdir(exist_ok=True)
    out.to_csv(dest / "comparison.csv", index=False)
    cmd = "pytest bench/test_statistics.py" + (" --full" if full else "")
    cols = ["settings", "h_over_d", "n_drops", "n_broke", "length", "length_err", "length_shift_sigma", "time",
            "time_err", "time_shift_sigma"]
    lines = ["# Does Table IV move with the method, tolerance or precision?", "",
             "Shift: (row - baseline) / sqrt(err_row^2 + err_baseline^2). The drops are the same 30 "
             "configurations, but chaos makes each method's drops independent samples after a few hundred tau.", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in out.iterrows():
        lines.append("| " + " | ".join(f"{r[c]:.3g}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |")
    (dest / "comparison.md").write_text("\n".join(lines) + "\n" + markdown_footer(cmd))
    _chart(out, dest / "comparison.png", cmd)
    assert np.isfinite(out["length"]).any()


def _chart(out, path, cmd):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    labels = list(dict.fromkeys(out["settings"]))
    for ax, q, name in ((axes[0], "length", "(L - V0 T)/D"), (axes[1], "time", "T/tau")):
        for k, lab in enumerate(labels):
            r = out[out["settings"] == lab]
            xs = np.arange(len(r)) + 0.1 * (k - len(labels) / 2)
            ax.errorbar(xs, r[q], r[f"{q}_err"], fmt="o", capsize=3, label=lab)
        ax.set_xticks(range(len(r)), [f"h/D = {h}" for h in r["h_over_d"]])
        ax.set_ylabel(name)
        ax.legend(fontsize=7)
    fig.suptitle("Table IV rows under other integrators, tolerances and precision (30 drops each)", fontsize=10)
    fig.text(0.01, 0.005, cmd, fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
