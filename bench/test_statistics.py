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
import pytest

from solvers import Tolerance
from solvers.ensemble import LocalExecutor, make_specs, run_ensemble
from solvers.provenance import markdown_footer
from solvers.ensemble.store import Store, is_store
from solvers.report.statistics import against_pool, compare_settings, lifetimes

VARIANTS = {  # store name: (method, rtol, atol, precision[, evaluation budget per drop])
    # the baseline's settings again, run by a later kernel build (centred coordinates, blocked sums): it
    # differs from the baseline only by rounding, so it measures the spread between chaotic replicas
    "ode113_rtol1e-3_replica": ("ode113", 1e-3, 1e-6, "float64"),
    "ode113_rtol1e-3_mixed": ("ode113", 1e-3, 1e-6, "mixed"),
    "ode113_rtol1e-5": ("ode113", 1e-5, 1e-8, "float64"),
    "vode-adams_rtol1e-3": ("vode-adams", 1e-3, 1e-6, "float64"),
    # LSODA switches to BDF on some drops and then pays 3N + 1 = 2101 evaluations per finite-difference
    # Jacobian (one drop: 181,666 evaluations, 50x an Adams drop).  A budget of 50,000 evaluations per drop
    # (12x ode113's median) lets the ensemble finish; drops over it are failures, censored where they stopped.
    "lsoda_rtol1e-3_max_nfev5e4": ("lsoda", 1e-3, 1e-6, "float64", 50_000),
}
H = [math.inf, 1.0]


COLS = ["settings", "h_over_d", "n_drops", "n_failed", "n_broke", "length", "length_err", "length_shift_sigma", "time",
        "time_err", "time_shift_sigma", "logrank_p", "nfev_median", "nfev_max"]


def _md_table(out) -> list[str]:
    lines = ["| " + " | ".join(COLS) + " |", "|" + "---|" * len(COLS)]
    for _, r in out.iterrows():
        lines.append("| " + " | ".join(f"{r[c]:.3g}" if isinstance(r[c], float) else str(r[c]) for c in COLS) + " |")
    return lines


def _paper_store(results_dir, name):
    root = results_dir / name
    if not is_store(root):
        return None
    df = Store(root).frame()
    return df[(df["method"] == "ode113") & (df["rtol"] == 1e-3)]


def test_statistics_against_baseline(results_dir, full):
    base = _paper_store(results_dir, "paper")
    if base is None:
        pytest.skip("no paper-protocol store at results/paper: run python -m solvers tables --preset paper")
    baseline = "ode113 rtol 1e-3 float64 (baseline)"
    frames = {baseline: base}
    for name, (method, rtol, atol, precision, *budget) in VARIANTS.items():
        root = results_dir / "statistics" / name
        if full:
            control = Tolerance(rtol, atol, max_nfev=budget[0] if budget else None)
            specs = make_specs(700, H, 30, method, control, 3920.0, precision=precision)
            run_ensemble(specs, Store(root), LocalExecutor())
        if not is_store(root):
            continue
        df = Store(root).frame()
        if not df.empty:
            label = f"{method} rtol {rtol:g} {precision}" + (" (replica)" if "replica" in name else "")
            frames[label + (f" max_nfev {budget[0]:g}" if budget else "")] = df
    mixed = _paper_store(results_dir, "paper_mixed")
    if mixed is not None:
        frames["ode113 rtol 1e-3 mixed (full protocol)"] = mixed
    if len(frames) < 2:
        pytest.skip("no comparison stores yet (results/statistics/*)")
    out = compare_settings(frames, baseline, H)
    dest = results_dir / "statistics"
    dest.mkdir(exist_ok=True)
    out.to_csv(dest / "comparison.csv", index=False)
    cmd = "pytest bench/test_statistics.py" + (" --full" if full else "")
    lines = ["# Does Table IV move with the method, tolerance or precision?", "",
             "Shift: (row - baseline) / sqrt(err_row^2 + err_baseline^2); T is the geometric mean, its error from "
             "the SEM of ln T.  logrank_p: two-sided log-rank test that the row's break-up times and the baseline's "
             "come from one distribution (drops that did not break are censored where they stopped), so it also "
             "uses the drops that did not break.  n_failed: drops that ended with a failure status (for LSODA mostly its evaluation budget; they count in the log-rank test as censored where they stopped, not in L and T).  nfev_median/max: velocity evaluations per drop, the cost (the baseline and the full-protocol mixed run go on 60 tau past break-up for the detector variants, so theirs are higher).  The drops are the same 30 configurations, but chaos makes each "
             "run's drops independent samples after a few hundred tau (the float64 replica differs from the "
             "baseline only by rounding).", "", *_md_table(out)]
    spread, versus = against_pool(out, frames)
    spread.to_csv(dest / "replica_spread.csv", index=False)
    versus.to_csv(dest / "against_replicas.csv", index=False)
    lines += ["", "## How far do chaotic replicas of the baseline move?", "",
              "The runs with the baseline's method and tolerance (ode113, rtol 1e-3, any precision or kernel build) "
              "are replicas of one ensemble, if their code differs (runs by the same code whose drops ended identically "
              "count once; replica_spread.csv names those kept).  chi2 of their rows about the weighted mean, with "
              "replicas - 1 degrees of freedom: if the quoted errors describe the replica-to-replica spread, chi2_p "
              "is not small.", "",
              "| h_over_d | replicas | length_pool | length_pool_err | length_chi2 | length_chi2_p | time_pool | "
              "time_pool_err | time_chi2 | time_chi2_p |", "|" + "---|" * 10]
    for _, r in spread.iterrows():
        lines.append(f"| {r['h_over_d']} | {r['replicas']} | {r['length_pool']:.3g} | {r['length_pool_err']:.3g} | "
                     f"{r['length_chi2']:.3g} | {r['length_chi2_p']:.3g} | {r['time_pool']:.3g} | "
                     f"{r['time_pool_err']:.3g} | {r['time_chi2']:.3g} | {r['time_chi2_p']:.3g} |")
    lines += ["", "Other methods and tolerances against the pooled replicas (shift in combined errors of the row and "
              "the pool; log-rank against all replica drops together):", "",
              "| settings | h_over_d | n_drops | n_failed | length_shift_sigma | time_shift_sigma | logrank_p |",
              "|---|---|---|---|---|---|---|"]
    for _, r in versus.iterrows():
        partial = "" if r["n_drops"] >= 30 else " (partial store)"
        lines.append(f"| {r['settings']}{partial} | {r['h_over_d']} | {r['n_drops']} | {r['n_failed']} | "
                     f"{r['length_shift_sigma']:.2f} | "
                     f"{r['time_shift_sigma']:.2f} | {r['logrank_p']:.3g} |")
    if mixed is not None:
        full_h = sorted({float(h) for h in base["h_over_d"]}, reverse=True)
        both = {baseline: base, "ode113 rtol 1e-3 mixed (full protocol)": mixed}
        allh = compare_settings(both, baseline, full_h)
        allh.to_csv(dest / "comparison_mixed_protocol.csv", index=False)
        rows = allh[allh["settings"] != baseline]
        lines += ["", "## Mixed precision over the whole protocol (11 wall distances, 30 drops each)", "",
                  f"Rows within 1 combined error: L {int((rows['length_shift_sigma'].abs() <= 1).sum())}/{len(rows)}, "
                  f"T {int((rows['time_shift_sigma'].abs() <= 1).sum())}/{len(rows)}; within 2: "
                  f"L {int((rows['length_shift_sigma'].abs() <= 2).sum())}/{len(rows)}, "
                  f"T {int((rows['time_shift_sigma'].abs() <= 2).sum())}/{len(rows)}; mean shift "
                  f"L {rows['length_shift_sigma'].mean():+.2f}, T {rows['time_shift_sigma'].mean():+.2f}; "
                  f"log-rank p < 0.05 at {int((rows['logrank_p'] < 0.05).sum())} of {len(rows)} distances "
                  f"({0.05 * len(rows):.2g} expected by chance).", "", *_md_table(rows)]
    (dest / "comparison.md").write_text("\n".join(lines) + "\n" + markdown_footer(cmd))
    _chart(out, frames, dest / "comparison.png", cmd)
    assert np.isfinite(out["length"]).any()
    assert out["logrank_p"].dropna().between(0.0, 1.0).all()


def _chart(out, frames, path, cmd):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.stats import ecdf

    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5))
    labels = list(dict.fromkeys(out["settings"]))
    for ax, q, name in ((axes[0, 0], "length", "(L - V0 T)/D"), (axes[0, 1], "time", "T/tau (geometric mean)")):
        for k, lab in enumerate(labels):
            r = out[out["settings"] == lab]
            xs = np.arange(len(r)) + 0.08 * (k - len(labels) / 2)
            ax.errorbar(xs, r[q], r[f"{q}_err"], fmt="o", capsize=3, label=lab)
        ax.set_xticks(range(len(r)), [f"h/D = {h}" for h in r["h_over_d"]])
        ax.set_ylabel(name)
        ax.legend(fontsize=7)
    for ax, h in zip(axes[1], H):
        for lab in labels:
            sf = ecdf(lifetimes(frames[lab][frames[lab]["h_over_d"].astype(float) == h])).sf
            ax.step(np.r_[0.0, sf.quantiles], np.r_[1.0, sf.probabilities], where="post", label=lab)
        ax.set_xscale("log")
        ax.set_xlim(100, 4000)
        ax.set_xlabel("t / tau")
        ax.set_ylabel("fraction of drops not yet destabilized (Kaplan-Meier)")
        ax.set_title(f"h/D = {'inf' if math.isinf(h) else f'{h:g}'}", fontsize=9)
        ax.legend(fontsize=6)
    fig.suptitle("Table IV rows under other integrators, tolerances and precision (30 drops each)", fontsize=10)
    fig.text(0.01, 0.005, cmd, fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
