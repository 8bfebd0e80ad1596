"""`python -m solvers benchmark NAME`: the statistical verdict on anyone's method or backend.

It runs the statistical work-precision cells of NAME (a method at each asked tolerance or step, or a backend
under ode113 at the paper's tolerance) on the reference seeds, resumable, in stores of their own under --out,
beside the paper setting (ode113 rtol 1e-3, float64, CPU) on the same seeds in the same run, so that the
cost per drop is a ratio measured on one machine at one time.  Each cell is then compared with the committed
reference (results/ensemble_300, the paper setting's 300 drops per h/D, read through load_store) by the
study's own rules: shifts of mean L and of T with their intervals, TOST against the margins declared in
report/equivalence.py, the failure counts, the log-rank and Anderson-Darling tests, one family per cell
(report/cells.py).  Nothing here decides a verdict of its own.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from .integrators import FixedStep, Tolerance, get_method
from .mobility import check_backend
from .report.cells import (FAMILY_ALPHA, compare_cells, deciding_test, equivalent, family_z, not_equivalent_because,
                           with_family_detectable)
from .report.equivalence import margin_words
from .report.markdown import markdown_table
from .studies.base import Cell, Study
from .studies.registry import STUDIES
from .studies.work_precision.cells import BY_NAME as STUDY_CELLS
from .studies.work_precision.cells import STUDY_ROUND, TARGET
from .validation import InputError

REFERENCE = replace(STUDY_CELLS["ode113_rtol1e-3_mixed"], name="reference (results/ensemble_300)")
PEER = "peer_ode113_rtol1e-3_float64"  # the paper setting, run beside NAME for the cost ratio


@dataclass(frozen=True)
class Preset:
    h_values: tuple
    seeds: int
    says: str


PRESETS = {
    "quick": Preset((math.inf, 1.0), 30, "a first reading in minutes: it cannot show equivalence (see the note)"),
    "study": Preset((math.inf, 1.0), 300, "the study's size: every built-in cell's verdict was reached at it"),
}


def _label(value: float) -> str:
    return f"{value:g}"


def benchmark_cells(name: str, kind: str, levels, precision: str, h_values, seeds: int) -> list:
    """NAME's cells (one per level) and the peer, at h_values over seeds 0..seeds-1."""
    common = dict(h_values=tuple(h_values), seeds=seeds, precision=precision, stage=0)
    if kind == "backend":
        check_backend(name)
        cells = [Cell(f"ode113_rtol1e-3_{precision}_{name}".replace(":", "-"), method="ode113", control=Tolerance(),
                      backend=name, **common)]
    else:
        m = get_method(name)
        fixed = m.control is FixedStep
        if fixed and not levels:
            raise InputError(f"benchmark {name}: a fixed-step method needs --dt (a comma list of steps in tau)")
        levels = levels or [Tolerance().rtol]
        cells = [Cell(f"{name}_{'dt' if fixed else 'rtol'}{_label(v)}_{precision}".replace(":", "-"), method=name,
                      control=FixedStep(v) if fixed else Tolerance(v, v * 1e-3), **common) for v in levels]
    peer = Cell(PEER, method="ode113", control=Tolerance(), **{**common, "precision": "float64"})
    return cells + [peer]


def benchmark_study(cells, root: Path) -> Study:
    return Study("benchmark", Path(root), tuple(cells), round=min(STUDY_ROUND, cells[0].seeds), target=TARGET)


def verdicts(cells, root: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(the per-h/D comparison of every cell with the reference, one verdict row per cell)."""
    h_values = cells[0].h_values
    frames = {REFERENCE.name: replace(REFERENCE, h_values=h_values).frame(root)}
    frames.update({c.name: c.frame(root) for c in cells})
    missing = [n for n, df in frames.items() if df.empty]
    if missing:
        raise InputError(f"benchmark: no drops yet for {', '.join(missing)} under {root}")
    table = compare_cells(frames, REFERENCE.name)
    family = len(h_values) * 5
    table = with_family_detectable(table, family)
    peer = table[table["cell"] == PEER].set_index("h_over_d")
    rows = []
    for c in cells:
        part = table[table["cell"] == c.name]
        test = deciding_test(part)
        eq = equivalent(part)
        per_h = part.set_index("h_over_d")
        rows.append({
            "cell": c.name, "drops": int(part["drops"].sum()), "failed": int(part["failed"].sum()),
            "deciding_test": f"{test['test']} at h/D {test['h_over_d']}", "p": test["p"],
            "family_adjusted_p": test["adjusted_p"],
            "distinguished": bool(test["adjusted_p"] < FAMILY_ALPHA),
            "equivalent": eq, "not_equivalent_because": "" if eq else not_equivalent_because(part),
            "nfev_vs_peer": float((per_h["nfev_median"] / peer["nfev_median"]).mean()),
            "cpu_vs_peer": float((per_h["cpu_seconds_median"] / peer["cpu_seconds_median"]).mean()),
            "max_min_detectable_length_pct": float(part["min_detectable_length_pct"].max()),
            "max_min_detectable_time_pct": float(part["min_detectable_time_pct"].max()),
        })
    return table, pd.DataFrame(rows)


def _verdict_words(row) -> str:
    if row["equivalent"]:
        return "equivalent within the margins"
    said = "distinguished from the reference" if row["distinguished"] else "not distinguished"
    return f"{said}; not shown equivalent ({row['not_equivalent_because']})"


def page(name: str, table: pd.DataFrame, rows: pd.DataFrame, command: str, provenance: str, seeds: int) -> str:
    cols = ["cell", "h_over_d", "drops", "failed", "length_shift_pct", "L_lo90", "L_hi90", "time_shift_pct",
            "T_lo90", "T_hi90", "equivalent", "logrank_p", "anderson_darling_L_p", "failed_p", "nfev_median",
            "cpu_seconds_median", "min_detectable_length_pct", "min_detectable_time_pct"]
    show = table[[c for c in cols if c in table]].copy()
    for c in ("L_lo90", "L_hi90", "T_lo90", "T_hi90"):
        if c in show:
            show[c] = 100 * show[c]
    lines = [f"# Benchmark: {name}", "", f"`{command}`", "", provenance, "",
             f"Against the committed reference `results/ensemble_300` (ode113 rtol 1e-3, {seeds} of its seeds "
             f"per h/D and all 300 of the reference's), by the study's rules: {margin_words()}; each cell one "
             f"family of tests at {FAMILY_ALPHA:g} (Bonferroni, |z| > {family_z(len(table['h_over_d'].unique()) * 5):.2f}).",
             "", "| cell | verdict | deciding test (family-adjusted p) | evaluations / peer | CPU / peer |",
             "|---|---|---|---|---|"]
    for _, r in rows.iterrows():
        lines.append(f"| {r['cell']} | {_verdict_words(r)} | {r['deciding_test']} ({r['family_adjusted_p']:.2g}) | "
                     f"{r['nfev_vs_peer']:.2f} | {r['cpu_vs_peer']:.2f} |")
    lines += ["", "Per h/D (shifts in %, 90 % intervals for the TOST; `min_detectable_*`: 2 sigma of the difference "
              "at these sizes):", "", markdown_table(show), ""]
    worst_L, worst_T = rows["max_min_detectable_length_pct"].max(), rows["max_min_detectable_time_pct"].max()
    lines.append(f"What this size cannot decide: shifts below about {worst_L:.0f} % in L and {worst_T:.0f} % in T "
                 "are not seen by a single test half the time, and equivalence within the margins needs intervals "
                 "narrower than the margins: at the study's 300 seeds per h/D every built-in was judged "
                 "(`--preset study`).")
    return "\n".join(lines) + "\n"


def chart(table: pd.DataFrame, builtins: pd.DataFrame, path: Path, h_label: str) -> Path:
    """Shift of L and of T (95 %) against the median evaluations per drop at one h/D: NAME's cells in colour
    among the work-precision study's cells (grey), all against the same reference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for ax, (col, lo, hi, what) in zip(axes, (("length_shift_pct", None, None, "mean L"),
                                              ("time_shift_pct", "time_shift_ci_low_pct", "time_shift_ci_high_pct",
                                               "geometric mean T"))):
        mine = table[table["cell"] != REFERENCE.name]
        for df, colour, size in ((builtins, "0.6", 20), (mine, "C3", 45)):
            d = df[df["h_over_d"] == h_label]
            if d.empty:
                continue
            y = d[col].to_numpy(float)
            err = (d["length_shift_ci_pct"].to_numpy(float) if lo is None
                   else np.vstack([y - d[lo].to_numpy(float), d[hi].to_numpy(float) - y]))
            ax.errorbar(d["nfev_median"], y, yerr=err, fmt="o", color=colour, ms=np.sqrt(size), capsize=2)
            for _, r in d.iterrows() if df is mine else ():  # the study's cells unlabelled: they would overlap
                ax.annotate(r["cell"], (r["nfev_median"], r[col]), fontsize=6, color=colour, xytext=(3, 3),
                            textcoords="offset points")
        margin = 8 if col.startswith("length") else 12
        ax.axhspan(-margin, margin, color="C2", alpha=0.08)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xscale("log")
        ax.set_xlabel("median velocity evaluations per drop")
        ax.set_ylabel(f"shift of {what} from the reference (%)")
    fig.suptitle(f"Benchmark at h/D {h_label} against results/ensemble_300 (grey: the study's cells; "
                 "green: the margins)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def builtin_positions(h_values) -> pd.DataFrame:
    """The work-precision study's committed cells against the same reference, at these h/D."""
    study = STUDIES["work-precision"]
    frames = {REFERENCE.name: replace(REFERENCE, h_values=tuple(h_values)).frame(study.root)}
    for c in study.cells:
        if c.name != "ode113_rtol1e-3_mixed":
            df = c.frame(study.root, h_values=tuple(h_values))
            if not df.empty:
                frames[c.name] = df
    table = compare_cells(frames, REFERENCE.name)
    return table[table["cell"] != REFERENCE.name]
