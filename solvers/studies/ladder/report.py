"""The model ladder's report: each wall rung against full images on the same seeds, judged by its statistics.

Per rung and h/D (cells.py declares the cells, solvers/report/equivalence.py the margins):
- the shifts of mean (L - V0 T)/D and of the geometric mean T from full images, with their 90 % intervals,
  and the two one-sided tests (TOST) against the declared margins and against the strict ones;
- the log-rank test on the censored break-up times and the drops lost to failures (Fisher, and the
  one-sided 95 % bound of the difference of the failed fractions against MARGIN_FAILED);
- the paired view: the seeds are shared, so the per-seed differences are tested too, and the correlation
  of L and ln T between the rung and full images over the seeds says whether chaos has made the pairing
  worthless by break-up;
- the cost: velocity evaluations per drop against full images, and that ratio times the measured cost per
  evaluation (results/model_ladder/velocity_error.json) as the CPU cost per drop.

A verdict stands only on a complete cell: "equivalent within +-m" where L, T and the failures pass, else
"not shown equivalent" with the criterion that failed.  A rung is enough from the smallest h/D at which it
and every larger tested h/D are equivalent.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
from scipy import stats

from . import cells as study
from ...ensemble.frames import cut_frame
from ...report.cells import UNRECORDED_CPU, cell_row, cost_cpu, paired
from ...report.comparison import broken
from ...report import equivalence as eq
from ...report.equivalence import equivalence_columns
from ...report.markdown import h_key, markdown_table
from ...report.templates import render, write_page
from .answer import EQUIVALENT, NOT_JUDGED, NOT_SHOWN, answer
from ...provenance import markdown_footer
from ...validation import InputError
from ...report.statistics import km_times, lifetimes

README_MARKERS = ("<!-- ladder:begin (written by python -m solvers study ladder report --readme docs/model_ladder.md) -->",
                  "<!-- ladder:end -->")


def frames(seeds: int, root: Path, rungs=study.RUNGS, reference: Path = study.REFERENCE_STORE):
    """{rung: frame} of each rung's drops and the reference's frame, both cut to the ladder's h/D and seeds."""
    out = {rung: cut_frame(study.store_path(rung, root), study.LADDER_H, seeds) for rung in rungs}
    return {r: df for r, df in out.items() if not df.empty}, cut_frame(reference, study.LADDER_H, seeds)


def evaluation_cost_ratio(root: Path, rung: str, precision: str = study.PRECISION) -> float:
    """The rung's cost per evaluation over full images', as measured in one run (velocity_error.json)."""
    path = Path(root) / "velocity_error.json"
    if not path.exists():
        return float("nan")
    cost = json.loads(path.read_text())["cost_seconds"]
    return cost[f"{rung}_{precision}"] / cost[f"blake_{precision}"]


def ladder_row(rung: str, h: float, cell: pd.DataFrame, ref: pd.DataFrame, seeds: int, root: Path,
               cpu: str) -> dict:
    row = {"rung": rung, "h_over_d": h}
    row.update(cell_row(cell, ref, cpu))
    row["failed_wall_crossing"] = int(((cell["status"] < 0) & (cell["reason"] == "wall_crossing")).sum())
    row["reference_drops"] = len(ref)
    row["reference_failed"] = int((ref["status"] < 0).sum())
    b, rb = broken(cell), broken(ref)
    row.update(equivalence_columns(b["length"].to_numpy(float), rb["length"].to_numpy(float),
                                   b["time"].to_numpy(float), rb["time"].to_numpy(float),
                                   row["failed"], len(cell), row["reference_failed"], len(ref)))
    row.update(paired(cell, ref))
    row["complete"] = len(cell) >= seeds and len(ref) >= seeds
    ref_nfev = pd.to_numeric(ref["nfev"], errors="coerce").median()
    row["nfev_vs_blake"] = row["nfev_median"] / ref_nfev if ref_nfev else float("nan")
    row["evaluation_cost_vs_blake"] = evaluation_cost_ratio(root, rung)
    row["cost_vs_blake"] = row["nfev_vs_blake"] * row["evaluation_cost_vs_blake"]
    row["verdict"], row["why"] = verdict(row)
    return row


def verdict(row: dict) -> tuple[str, str]:
    if not row["complete"]:
        return NOT_JUDGED, ""
    failed = [name for name, ok in (("L", row["L_equivalent"]), ("T", row["T_equivalent"]),
                                    ("failures", row["failures_within_margin"])) if not ok]
    if not failed:
        return f"{EQUIVALENT} within +-{100 * eq.MARGIN_LENGTH:g} % L, +-{100 * eq.MARGIN_TIME:g} % T", ""
    return NOT_SHOWN, "outside the margin: " + ", ".join(failed)


def enough_from(table: pd.DataFrame) -> dict[str, float | None]:
    """Per rung: the smallest tested h/D from which it and every larger tested h/D are equivalent (None:
    nowhere, or not yet judged)."""
    out = {}
    for rung, g in table.groupby("rung", sort=False):
        g = g.sort_values("h_over_d", ascending=False)
        if not g["complete"].all():
            out[rung] = None
            continue
        best = None
        for _, r in g.iterrows():
            if not r["verdict"].startswith(EQUIVALENT):
                break
            best = float(r["h_over_d"])
        out[rung] = best
    return out


def compare(seeds: int, root: Path, rungs=study.RUNGS) -> pd.DataFrame:
    data, ref = frames(seeds, root, rungs)
    if ref.empty:
        return pd.DataFrame()
    cpu = cost_cpu(data) if data else UNRECORDED_CPU
    rows = []
    for rung, df in data.items():
        for h in study.LADDER_H:
            cell, r = df[df["h_over_d"] == h], ref[ref["h_over_d"] == h]
            if len(cell) and len(r):
                rows.append(ladder_row(rung, h, cell, r[r["seed"].isin(cell["seed"])] if len(cell) < seeds else r,
                                       seeds, root, cpu))
    return pd.DataFrame(rows)


def chart(table: pd.DataFrame, path: Path) -> None:
    """Statistical model-precision: each cell's shift (90 % interval) against its CPU cost per drop, the
    margins drawn; one panel for L, one for T."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharex=True)
    markers = {"none": "o", "drift": "s"}
    for ax, (key, margin, strict, name) in zip(axes[:2], (("L", eq.MARGIN_LENGTH, eq.STRICT_MARGINS[0],
                                                       "mean (L - V0 T)/D"),
                                                      ("T", eq.MARGIN_TIME, eq.STRICT_MARGINS[1],
                                                       "geometric mean T"))):
        ax.axhspan(-100 * margin, 100 * margin, color="0.9", label=f"margin +-{100 * margin:g} %")
        for s in (-strict, strict):
            ax.axhline(100 * s, color="0.6", ls=":", lw=1)
        ax.axhline(0, color="k", lw=0.6)
        for rung, g in table.groupby("rung", sort=False):
            x = g["cost_vs_blake"].to_numpy(float)
            y = 100 * g[f"{key}_shift"].to_numpy(float)
            lo = y - 100 * g[f"{key}_lo90"].to_numpy(float)
            hi = 100 * g[f"{key}_hi90"].to_numpy(float) - y
            ax.errorbar(x, y, yerr=[lo, hi], fmt=markers.get(rung, "^"), capsize=3, label=rung)
            for xi, yi, h in zip(x, y, g["h_over_d"]):
                ax.annotate(f"h/D {h:g}", (xi, yi), textcoords="offset points", xytext=(5, 4), fontsize=8)
        ax.set_xlabel("CPU cost per drop / full images")
        ax.set_ylabel(f"shift of {name} (%), 90 % interval")
        ax.set_title(f"{name}: rung against full images")
    ax = axes[2]  # what decides here: the drops lost to failures (wall crossings), against the reference's
    for rung, g in table.groupby("rung", sort=False):
        x = g["cost_vs_blake"].to_numpy(float)
        ax.plot(x, 100 * g["failed"] / g["drops"], markers.get(rung, "^"), label=rung)
        for xi, yi, h in zip(x, 100 * g["failed"] / g["drops"], g["h_over_d"]):
            ax.annotate(f"h/D {h:g}", (xi, yi), textcoords="offset points", xytext=(5, 4), fontsize=8)
    ref = 100 * table["reference_failed"].max() / table["reference_drops"].max()
    ax.axhspan(0, ref + 100 * eq.MARGIN_FAILED, color="0.9",
               label=f"full images' worst + {100 * eq.MARGIN_FAILED:g} points")
    ax.set_yscale("symlog", linthresh=5)
    ax.set_xlabel("CPU cost per drop / full images")
    ax.set_ylabel("drops failed (wall crossings), %")
    ax.set_title("drops lost to failures")
    ax.legend(fontsize=8, loc="best")
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle("Statistical model-precision: the wall rungs at h/D = 30, 10, 5 (300 seeds each)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _pct(v: float) -> str:
    return "" if not math.isfinite(v) else f"{100 * v:+.1f}"


def block(table: pd.DataFrame, seeds: int, root: Path) -> str:
    """The README's generated block: which model each scene needs, with the evidence."""
    if table.empty:
        return "No ladder cell has drops yet: run `python -m solvers ladder`."
    enough = enough_from(table)
    lines = [f"Generated from `{Path(root).as_posix()}` (see its `ladder.md`): each rung below full images at "
             f"h/D = {', '.join(f'{h:g}' for h in study.LADDER_H)}, seeds 0-{seeds - 1}, against full images on the "
             "same seeds (`results/ensemble_300`), the paper's protocol otherwise. Margins declared in "
             f"`solvers/report/equivalence.py` before the cells ran: +-{100 * eq.MARGIN_LENGTH:g} % in mean L, "
             f"+-{100 * eq.MARGIN_TIME:g} % in the geometric mean T (90 % intervals, two one-sided tests), and at "
             f"most {100 * eq.MARGIN_FAILED:g} points more drops lost to failures (one-sided 95 %). Of the rungs' "
             f"{int(table['failed'].sum())} failed drops, {int(table['failed_wall_crossing'].sum())} are wall crossings "
             "(a particle through z = 0: below full images nothing keeps the tail off the wall). cost / blake: median evaluations per drop as run (a failed drop ends early) over full images', "
             "times the cost per evaluation measured in one run (`velocity_error.md`).", ""]
    view = pd.DataFrame({
        "rung": table["rung"], "h/D": table["h_over_d"].map(h_key), "drops": table["drops"],
        "failed (ref)": [f"{f} ({rf})" for f, rf in zip(table["failed"], table["reference_failed"])],
        "L shift %": table["L_shift"].map(_pct),
        "L 90 %": [f"[{_pct(a)}, {_pct(b)}]" for a, b in zip(table["L_lo90"], table["L_hi90"])],
        "T shift %": table["T_shift"].map(_pct),
        "T 90 %": [f"[{_pct(a)}, {_pct(b)}]" for a, b in zip(table["T_lo90"], table["T_hi90"])],
        "log-rank p": table["logrank_p"], "cost / blake": table["cost_vs_blake"],
        "verdict": [v + (f" ({w})" if w else "") for v, w in zip(table["verdict"], table["why"])]})
    lines += [markdown_table(view, ".2g"), ""]
    for rung, h in enough.items():
        if h is None:
            judged = table[table["rung"] == rung]["complete"].all()
            lines.append(f"- `{rung}`: " + ("not shown equivalent at any tested distance; full images stay." if judged
                                           else "not judged yet (cells still filling)."))
        else:
            lines.append(f"- `{rung}`: equivalent within the margins from h/D = {h:g} up (every larger tested h/D too).")
    rho = table[["rho_L", "rho_lnT"]].abs().max()
    se = table[["paired_se_ratio_L", "paired_se_ratio_lnT"]].min()
    if rho.notna().all():
        lines.append(f"- Pairing: over the seeds broken in both, |correlation| between a rung and full images is at "
                     f"most {rho['rho_L']:.2f} in L and {rho['rho_lnT']:.2f} in ln T; a paired test's standard error "
                     f"would be at least {se['paired_se_ratio_L']:.2f} (L) and {se['paired_se_ratio_lnT']:.2f} (ln T) "
                     "of the unpaired one. The verdicts use the unpaired tests.")
    return "\n".join(lines)


def lost_drops(table: pd.DataFrame, cells: dict, ref: pd.DataFrame) -> pd.DataFrame:
    """Is a rung's shift of T the drops it loses?  Per rung and h/D: the measured T shift beside the shift its
    failures alone would make in full images (failure_bias_time_pct: each failure removes a drop full images
    have not yet seen break, cells.failure_censoring_shift), and whether the full-image drops on the seeds
    the rung lost are longer-lived than the others (each group's Kaplan-Meier median T, and the log-rank p).
    Were the lost drops the long-lived ones, the prediction would match the shift and that p would be small.
    cells, ref: frames() of the rungs and of full images."""
    rows = []
    for _, t in table.iterrows():
        cell = cells.get(t["rung"])
        if cell is None:
            continue
        h = float(t["h_over_d"])
        c, r = cell[cell["h_over_d"] == h], ref[ref["h_over_d"] == h]
        lost = set(c.loc[c["status"] < 0, "seed"])
        on_lost, on_kept = r[r["seed"].isin(lost)], r[~r["seed"].isin(lost)]
        row = {"rung": t["rung"], "h_over_d": t["h_over_d"], "drops": len(c), "failed": len(lost),
               "T_shift_pct": t.get("time_shift_pct"), "T_shift_predicted_pct": t.get("failure_bias_time_pct"),
               "km_median_T_full_images_lost_seeds": float("nan"), "km_median_T_full_images_kept_seeds": float("nan"),
               "logrank_p_lost_vs_kept": float("nan")}
        if len(on_lost) >= 2 and len(on_kept) >= 2:
            row["km_median_T_full_images_lost_seeds"] = km_times(lifetimes(on_lost))["median"]
            row["km_median_T_full_images_kept_seeds"] = km_times(lifetimes(on_kept))["median"]
            row["logrank_p_lost_vs_kept"] = float(stats.logrank(lifetimes(on_lost), lifetimes(on_kept)).pvalue)
        rows.append(row)
    return pd.DataFrame(rows)


# The page's word rules, declared with the template (page.md) before it was first rendered on the data
MOST_FAIL = 0.5  # "most drops fail" where more than this fraction of a cell's drops failed
LOST_ALPHA = 0.05  # lost seeds' full-image drops "longer-lived" where the log-rank p is below this
EXPLAINED = 0.5  # the lost drops "account for" a T shift where the prediction is at least this fraction of it
PAIRING_GAIN = 0.9  # pairing "buys some power" where a paired standard error is below this fraction of unpaired


def page_context(table: pd.DataFrame, lost: pd.DataFrame, cells: dict, root: Path) -> dict:
    """The fields of the page's prose (page.md), every one from the report's own tables and stores."""
    err_path = Path(root) / "velocity_error.json"
    rows = json.loads(err_path.read_text())["rows"] if err_path.exists() else []
    compact = [r for r in rows if r["states"] == "compact"]
    late = [r for r in rows if r["states"] == "late"]
    hs = sorted({r["h_over_d"] for r in rows})
    g = (lambda v: f"{v:g}")
    err = {"hs": [g(h) for h in hs],
           "compact_extent": max((r["extent_max"] for r in compact), default=float("nan")),
           "none_compact_exceeded": [g(r["h_over_d"]) for r in compact if not r["none_within_bound"]],
           "drift_compact_exceeded": [g(r["h_over_d"]) for r in compact if not r["drift_within_bound"]],
           "late_extent_min": min((r["extent_max"] for r in late), default=float("nan")),
           "late_extent_max": max((r["extent_max"] for r in late), default=float("nan")),
           "late_exceeded": [g(r["h_over_d"]) for r in late if not (r["none_within_bound"] and r["drift_within_bound"])],
           "drift_worse": [g(r["h_over_d"]) for r in late if r["drift_max"] > r["none_max"]],
           "drift_better": [g(r["h_over_d"]) for r in late if r["drift_max"] <= r["none_max"]]}
    err["late_all_exceeded"] = len(late) > 0 and all(not r["none_within_bound"] and not r["drift_within_bound"]
                                                     for r in late)
    enough = enough_from(table)
    rungs = []
    for rung, t in table.groupby("rung", sort=False):
        t = t.sort_values("h_over_d", ascending=False)
        df = cells.get(rung, pd.DataFrame())
        failed_times = df[df["status"] < 0].groupby("h_over_d")["failure_time"].median() if len(df) else {}
        rungs.append({
            "name": rung, "enough": enough.get(rung), "hs": [g(h) for h in t["h_over_d"]],
            "cells": [{"h": r["h_over_d"], "failure_time_median": failed_times.get(r["h_over_d"], float("nan"))}
                      for _, r in t.iterrows()],
            "failed_all": [g(r["h_over_d"]) for _, r in t.iterrows() if r["failed"] == r["drops"]],
            "failed_most_words": [f"{g(r['h_over_d'])} ({r['failed']} of {r['drops']})" for _, r in t.iterrows()
                                  if MOST_FAIL * r["drops"] < r["failed"] < r["drops"]],
            "L_equivalent": [g(r["h_over_d"]) for _, r in t.iterrows() if r["L_equivalent"]],
            "T_equivalent": [g(r["h_over_d"]) for _, r in t.iterrows() if r["T_equivalent"]]})
        rungs[-1]["failed_most"] = bool(rungs[-1]["failed_most_words"])
    judged = lost.dropna(subset=["T_shift_pct", "T_shift_predicted_pct"]) if len(lost) else lost
    tested = lost.dropna(subset=["logrank_p_lost_vs_kept"]) if len(lost) else lost
    name = (lambda r: f"`{r['rung']}` at h/D {g(r['h_over_d'])}")
    return {
        "err": err, "rungs": rungs, "enough_anywhere": any(v is not None for v in enough.values()),
        "failures_missed_everywhere": bool(len(table)) and not table["failures_within_margin"].any(),
        "failed": int(table["failed"].sum()), "crossings": int(table["failed_wall_crossing"].sum()),
        "lost": [{"rung": r["rung"], "h": r["h_over_d"], "T_shift_pct": r["T_shift_pct"],
                  "T_shift_predicted_pct": r["T_shift_predicted_pct"]} for _, r in judged.iterrows()],
        "lost_short": [name(r) for _, r in judged.iterrows()
                       if abs(r["T_shift_predicted_pct"]) < EXPLAINED * abs(r["T_shift_pct"])],
        "explained_pct": f"{100 * EXPLAINED:g}", "alpha": f"{LOST_ALPHA:g}",
        "lost_longer": [name(r) for _, r in tested.iterrows() if r["logrank_p_lost_vs_kept"] < LOST_ALPHA
                        and r["km_median_T_full_images_lost_seeds"] > r["km_median_T_full_images_kept_seeds"]],
        "lost_not_longer": [name(r) for _, r in tested.iterrows() if not (
            r["logrank_p_lost_vs_kept"] < LOST_ALPHA
            and r["km_median_T_full_images_lost_seeds"] > r["km_median_T_full_images_kept_seeds"])],
        "rho_L": table["rho_L"].abs().max(), "rho_lnT": table["rho_lnT"].abs().max(),
        "pairing_helps": bool((table[["paired_se_ratio_L", "paired_se_ratio_lnT"]].min() < PAIRING_GAIN).any())}


def report(seeds: int, root: Path = study.ROOT, command: str = "", readme: Path | None = None,
           write: bool = True) -> dict:
    """The comparison, its files under root (write False: none, for a page compared with the committed one) and
    the page; readme: the page's file, rewritten whole."""
    root = Path(root)
    table = compare(seeds, root)
    if table.empty:  # say so: "report written" over nothing would leave an older ladder.md looking current
        raise InputError(f"no model-ladder drops under {root} (nor the reference's at these seeds): nothing to "
                         f"report; run python -m solvers study ladder run --root {root}")
    text = block(table, seeds, root)
    cells, ref = frames(seeds, root)
    lost = lost_drops(table, cells, ref)
    page = render(__package__, block=text, begin=README_MARKERS[0], end=README_MARKERS[1],
                  answer=answer(table, seeds), **page_context(table, lost, cells, root))
    if not write:
        return {"cells": table, "lost_drops": lost, "page": page}
    root.mkdir(parents=True, exist_ok=True)
    table.to_csv(root / "cells.csv", index=False)
    chart(table, root / "model_precision.png")
    cols = ["rung", "h_over_d", "drops", "failed", "failed_wall_crossing", "reference_failed", "failed_diff_bound", "breakup_2",
            "breakup_3", "no_breakup", "length", "length_err", "L_shift", "L_lo90", "L_hi90", "T_shift", "T_lo90",
            "T_hi90", "L_equivalent", "T_equivalent", "strict_L_equivalent", "strict_T_equivalent",
            "failures_within_margin", "logrank_p", "anderson_darling_L_p", "failed_p", "rho_L", "rho_lnT",
            "paired_se_ratio_L", "paired_se_ratio_lnT", "nfev_median", "nfev_vs_blake", "evaluation_cost_vs_blake",
            "cost_vs_blake", "cpu_seconds_median", "verdict", "why"]
    lines = ["# The model ladder: which wall model a scene needs", "", text, "", "## Every column", "",
             "Shifts as fractions (L: ratio of means - 1; T: ratio of geometric means - 1) with 90 % intervals; "
             "strict_*: the same TOST at the strict margins "
             f"(+-{100 * eq.STRICT_MARGINS[0]:g} % L, +-{100 * eq.STRICT_MARGINS[1]:g} % T). "
             "failed_diff_bound: one-sided 95 % upper bound of the difference of failed fractions. Cost: median "
             "nfev over full images' median, times the cost per evaluation measured in one run "
             "(velocity_error.md); cpu_seconds_median from this store's own records.", "",
             markdown_table(table[[c for c in cols if c in table]]), "", "![model precision](model_precision.png)", ""]
    if not lost.empty:
        lost.to_csv(root / "lost_drops.csv", index=False)
        lines += ["## Is the shift of T the lost drops?", "", (lost_drops.__doc__ or "").split("\n\n")[0].replace(
            "\n    ", " "), "", markdown_table(lost), ""]
    (root / "ladder.md").write_text("\n".join(lines) + markdown_footer(command))
    if readme is not None:
        write_page(readme, page, *README_MARKERS)
    return {"cells": table, "lost_drops": lost, "page": page}
