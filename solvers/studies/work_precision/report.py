"""The statistical work-precision study (issue 12): which method, tolerance and precision reproduce the statistics.

One registry of cells.  Each cell is one setting, run at h/D = inf and 1 over
seeds 0..S-1 into its own resumable store under results/statistics/, except
where another store already holds the same drops (the ode113 rtol 1e-3 mixed
cell is the 300-seed ensemble's rows: computed once).  `run` runs or extends
every cell; `report` compares each with the reference (cells.compare_cells),
draws the statistical work-precision chart (with one trajectory's error against
cost beside it, for contrast), writes the verdict table (each cell's tests as
one family) and says what is left to run.

    python -m solvers study [--seeds 300] [--cells NAME,...] [--workers 2 | --scheduler ADDR]
    python -m solvers study --report-only
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from ...provenance import markdown_footer
from ...report.cells import (COST_THREADS, FAMILY_ALPHA, UNRECORDED_CPU, VERDICT_TESTS, compare_cells, deciding_test,
                           equivalent, family_z, indistinguishable, not_equivalent_because, with_family_detectable)
from ...report.equivalence import margin_words
from ...report.markdown import markdown_table
from ...report.templates import render, write_page
from ...report.markdown import markdown_table as _markdown
from .figures import _chart, _detail_chart
from .cells import (BY_NAME, CELLS, FAST_CELL, PAPER_CELL, PAPER_PRESET_CELL, REFERENCE, ROOT, STUDY_H, STUDY_ROUND,
                    TRAJECTORY_WORK_PRECISION)
from .answer import DIFFERENT, EQUIVALENT, NOT_JUDGED, NOT_SHOWN, SAME, answer
from ...paths import committed
from ...report import equivalence as eq
from ...validation import InputError

FAMILY_SIZE = len(VERDICT_TESTS) * len(STUDY_H)  # the tests one verdict weighs together (every h/D)
PAPER_CELL_RTOL = BY_NAME[PAPER_CELL].control.rtol  # the trajectory sweep's rows at the paper's tolerance


def fastest_equivalent(verdicts: pd.DataFrame, cells_table: pd.DataFrame) -> str | None:
    """Among each method's cheapest equivalent cell, the one with the fewest median evaluations per drop (the
    cost every cell has: one store's CPU times were not recorded, and the candidates share the kernel and
    its precision, so evaluations rank them as CPU time would)."""
    names = [c for c in verdicts["cheapest_equivalent"] if isinstance(c, str) and c in BY_NAME]
    if not names:
        return None
    nfev = cells_table.groupby("cell")["nfev_median"].mean()
    return min(names, key=lambda c: nfev.get(c, float("inf")))




def frames(cells, seeds: int, root: Path = ROOT, h_values=STUDY_H) -> dict[str, pd.DataFrame]:
    """Each cell's drops at the study's h/D and seeds (a shared store contributes only those rows)."""
    out = {c.name: c.frame(root, seeds, h_values) for c in cells}
    return {name: df for name, df in out.items() if not df.empty}


def complete(table: pd.DataFrame, seeds: int) -> pd.Series:
    """Per cell: whether it holds every planned drop (seeds at each h/D).  A cell still filling has no
    verdict: with few drops every test passes, and "not distinguished" would only mean "no power"."""
    return table.groupby("cell")["drops"].agg(lambda d: len(d) == len(STUDY_H) and bool((d >= seeds).all()))




def cell_verdicts(table: pd.DataFrame, seeds: int, reference: str = REFERENCE) -> pd.DataFrame:
    """Per cell (the reference left out): the test of its family closest to rejecting, with its p and the
    family-adjusted p, and the verdict.  Nothing is judged before the reference is complete, nor a cell
    still filling; their closest test is shown all the same, as where a verdict may fall, not as one."""
    full = complete(table, seeds)
    ref_full = bool(full.get(reference, False))
    rows = []
    for name, g in table.groupby("cell", sort=False):
        if name == reference:
            continue
        d = deciding_test(g)
        if not ref_full:
            verdict = NOT_JUDGED + "reference still filling"
        elif not full.get(name, False):
            verdict = NOT_JUDGED + "cell still filling"
        else:
            verdict = SAME if indistinguishable(g) else DIFFERENT
        if verdict.startswith(NOT_JUDGED):
            eq = verdict
        else:
            eq = EQUIVALENT if equivalent(g) else f"{NOT_SHOWN} ({not_equivalent_because(g)})"
        rows.append({"cell": name, "drops": int(g["drops"].sum()),
                     "closest_test": f"{d['test']} at h/D {d['h_over_d']}" if d["test"] else "",
                     "p": d["p"], "family_adjusted_p": d["adjusted_p"], "verdict": verdict, "equivalence": eq})
    return pd.DataFrame(rows, columns=["cell", "drops", "closest_test", "p", "family_adjusted_p", "verdict",
                                       "equivalence"])


def verdicts(table: pd.DataFrame, seeds: int, reference: str = REFERENCE) -> pd.DataFrame:
    """Per method: the cheapest complete cell not distinguished from the reference at every h/D (and the
    cheapest shown equivalent within the declared margins), and its
    cost against the paper's setting (median nfev, and median CPU seconds, each summed over the h/D).
    Nothing is judged before the reference itself is complete (cell_verdicts)."""
    cost = table.groupby("cell")["nfev_median"].sum()
    cpu = table.groupby("cell")["cpu_seconds_median"].sum(min_count=len(STUDY_H))  # NaN unless every h/D has it
    by_cell = cell_verdicts(table, seeds, reference).set_index("cell")
    per_cell, equivalence = by_cell["verdict"], by_cell["equivalence"]
    rows = []
    for method in sorted({BY_NAME[c].method for c in table["cell"] if c in BY_NAME}):
        names = [c for c in cost.index if c in BY_NAME and BY_NAME[c].method == method and c != reference]
        judged = [c for c in names if not per_cell[c].startswith(NOT_JUDGED)]
        ok = [c for c in judged if per_cell[c] == SAME]
        best = min(ok, key=lambda c: cost[c]) if ok else None
        eq_ok = [c for c in judged if equivalence[c] == EQUIVALENT]
        best_eq = min(eq_ok, key=lambda c: cost[c]) if eq_ok else None
        if best is None:
            verdict = "none" if len(judged) == len(names) else "not yet: cells still filling"
        else:
            verdict = best + ("" if len(judged) == len(names) else " (cheaper cells still filling)")
        rows.append({"method": method, "cells": len(names), "cells_complete": len(judged),
                     "cheapest_not_distinguished": verdict, "cheapest_cell": best or "",
                     "cheapest_equivalent": best_eq or ("none" if len(judged) == len(names) else "not yet"),
                     "cost_vs_paper_setting": (cost[best] / cost[PAPER_CELL]) if best and PAPER_CELL in cost
                     else float("nan"),
                     # per evaluation a mixed-precision cell is cheaper than the float64 paper setting: nfev hides it
                     "cpu_vs_paper_setting": (cpu[best] / cpu[PAPER_CELL]) if best and PAPER_CELL in cpu
                     else float("nan")})
    return pd.DataFrame(rows)


README_MARKERS = ("<!-- study:begin (written by python -m solvers study work-precision report --readme "
                  "docs/work_precision.md) -->",
                  "<!-- study:end -->")


def still_to_run(table: pd.DataFrame, seeds: int) -> dict:
    """What the study has left, from the records: drops missing per cell and h/D, and their CPU time at
    each row's measured mean (rows with no one-thread drop yet are counted apart, not guessed)."""
    left = (seeds - table["drops"]).clip(lower=0)
    cpu = table["cpu_seconds_mean"] if "cpu_seconds_mean" in table else pd.Series(float("nan"), table.index)
    known = cpu.notna()
    hours = float((left[known] * cpu[known]).sum() / 3600)
    return {"drops": int(left.sum()), "worker_hours": hours, "drops_uncosted": int(left[~known].sum())}


def _cost_cpu_words(table: pd.DataFrame) -> str:
    """Which CPU model the cost columns come from (cells.cost_cpu), in words."""
    cpu = table["cost_cpu"].iloc[0] if "cost_cpu" in table and len(table) else UNRECORDED_CPU
    others = "drops run on another CPU count in every column but the CPU and wall seconds"
    if cpu == UNRECORDED_CPU:
        return ("the one that ran most of them: the records made before drops named their CPU (one machine "
                f"type, by the session notes of those runs); {others}")
    return f"the one that ran most of them: {cpu}; {others}"


def _left_sentence(left: dict) -> str:
    if not left["drops"]:
        return ""
    out = (f" Left to run: {left['drops']} drops, about {left['worker_hours']:.1f} worker-hours at each cell's "
           f"mean CPU seconds per drop so far")
    return out + (f" ({left['drops_uncosted']} of them in rows with no measured cost yet, not counted)."
                  if left["drops_uncosted"] else ".")


def readme_block(table: pd.DataFrame, ver: pd.DataFrame, seeds: int) -> str:
    """The README's generated block on the study: how full each cell is, the verdicts, and each cell's
    shifts from the reference beside its minimum detectable shift and its cost."""
    def pct(v, lo=None, hi=None, half=None):
        if not pd.notna(v):
            return ""
        if half is not None and pd.notna(half):
            return f"{v:+.1f} ± {half:.1f}"
        if lo is not None and pd.notna(lo) and pd.notna(hi):
            return f"{v:+.1f} [{lo:+.1f}, {hi:+.1f}]"
        return f"{v:+.1f}"

    full = complete(table, seeds)
    per_cell = cell_verdicts(table, seeds)
    held = ", ".join(f"{c}: {int(g['drops'].sum())} of {seeds * len(STUDY_H)}" for c, g in table.groupby("cell", sort=False))
    rows = pd.DataFrame({
        "cell": table["cell"], "h/D": table["h_over_d"], "drops": table["drops"],
        "L shift % (95 %)": [pct(r["length_shift_pct"], half=r["length_shift_ci_pct"]) for _, r in table.iterrows()],
        "T shift % (95 %)": [pct(r["time_shift_pct"], r["time_shift_ci_low_pct"], r["time_shift_ci_high_pct"])
                             for _, r in table.iterrows()],
        "L / T 90 % (%)": [f"[{100 * r['L_lo90']:+.1f}, {100 * r['L_hi90']:+.1f}] / [{100 * r['T_lo90']:+.1f}, "
                           f"{100 * r['T_hi90']:+.1f}]" if pd.notna(r.get("L_lo90")) and pd.notna(r.get("T_lo90"))
                           else "" for _, r in table.iterrows()],
        "within margins (L, T, failed)": [
            ", ".join("yes" if bool(r.get(c)) else "no" for c in ("L_equivalent", "T_equivalent",
                                                                   "failures_within_margin"))
            for _, r in table.iterrows()],
        "detectable L / T % (2σ; verdict)": [
            f"{r['min_detectable_length_pct']:.1f} / {r['min_detectable_time_pct']:.1f} "
            f"({r['family_detectable_length_pct']:.1f} / {r['family_detectable_time_pct']:.1f})"
            if pd.notna(r["min_detectable_length_pct"]) else "" for _, r in table.iterrows()],
        "log-rank p": table["logrank_p"], "AD p (L)": table["anderson_darling_L_p"],
        "failed (Fisher p)": [f"{int(r['failed'])} ({r['failed_p']:.2g})"
                              if pd.notna(r["failed_p"]) else "" for _, r in table.iterrows()],
        "median nfev": table["nfev_median"],
        "median CPU s (drops timed)": [f"{r['cpu_seconds_median']:.3g} ({int(r['cpu_seconds_drops'])})"
                                       if r["cpu_seconds_drops"] else "" for _, r in table.iterrows()],
        "median wall s": table["wall_seconds_median"]})
    lines = [f"Seeds planned: 0–{seeds - 1} at h/D = " + " and ".join(f"{h:g}" for h in STUDY_H)
             + f"; reference {REFERENCE}. Drops held: {held}. Complete cells: "
             + (", ".join(c for c, ok in full.items() if ok) or "none") + ". A cell still filling has no verdict."
             + _left_sentence(still_to_run(table, seeds)),
             "", markdown_table(ver).rstrip("\n"), "", verdict_sentences(ver, per_cell)
             + _cell_verdict_markdown(per_cell), "", markdown_table(rows).rstrip("\n")]
    return "\n".join(lines)


def verdict_sentences(ver: pd.DataFrame, per_cell: pd.DataFrame) -> str:
    """The verdicts in words, from the tables (empty until some cell is judged): per method the cheapest
    setting that reproduces the reference statistics and its cost, and every judged cell that does not,
    with the test that tells it apart (ver: verdicts; per_cell: cell_verdicts).  Ends with a newline when
    not empty."""
    out = []
    for _, r in ver.iterrows():
        best = r["cheapest_cell"]
        if best:
            c = BY_NAME[best]
            cost = f"{r['cost_vs_paper_setting']:.2g}× the paper setting's velocity evaluations"
            if pd.notna(r["cpu_vs_paper_setting"]):
                cost += f" and {r['cpu_vs_paper_setting']:.2g}× its CPU time"
            eq = r["cheapest_equivalent"]
            eq_words = (f"; the cheapest equivalent within the margins ({margin_words()}) is "
                        f"{BY_NAME[eq].label} ({BY_NAME[eq].precision})" if eq in BY_NAME
                        else f"; none is shown equivalent within the margins ({margin_words()})")
            out.append(f"- {r['method']}: the cheapest setting not distinguished from the reference (no test of "
                       f"its family rejects) is {c.label} ({c.precision}), at {cost}"
                       + (" (cheaper cells still filling)" if r["cheapest_not_distinguished"] != best else "")
                       + eq_words + ".")
        elif r["cheapest_not_distinguished"] == "none":
            out.append(f"- {r['method']}: every setting is distinguished from the reference.")
    for _, v in per_cell[per_cell["verdict"] == DIFFERENT].iterrows():
        out.append(f"- {v['cell']} is distinguishable: {v['closest_test']}, p {v['p']:.2g} "
                   f"(family-adjusted {v['family_adjusted_p']:.2g}).")
    return "\n".join(out) + "\n" if out else ""


def _cell_verdict_markdown(per_cell: pd.DataFrame) -> str:
    return markdown_table(per_cell.assign(p=per_cell["p"].map(lambda v: f"{v:.2g}" if pd.notna(v) else ""),
                                          family_adjusted_p=per_cell["family_adjusted_p"].map(lambda v: f"{v:.2g}"))
                          ).rstrip("\n")


def _label(cell) -> str:
    """A cell in words: ode113 at rtol 1e-3 in mixed precision (reciprocal wall sums)."""
    knob = f"dt {cell.control.dt:g}" if cell.fixed_step else f"rtol {cell.control.rtol:g}"
    sums = " in the reciprocal wall sums" if cell.sums == "reciprocal" else ""
    return f"{cell.method} at {knob} in {cell.precision}{sums}"


def page_context(table: pd.DataFrame, ver: pd.DataFrame, per_cell: pd.DataFrame, seeds: int,
                 root: Path = ROOT) -> dict:
    """The fields of the page's prose (page.md): every number and every verdict word from the report's tables
    (cells.csv, verdicts.csv, cell_verdicts.csv) and the declared constants, in the same call."""
    by = per_cell.set_index("cell")
    rows = {(r["cell"], float(r["h_over_d"])): r for _, r in table.iterrows()}
    paper_nfev = {h: rows[(PAPER_CELL, h)]["nfev_median"] for h in STUDY_H if (PAPER_CELL, h) in rows}

    def within(r) -> list[str]:
        return [w for w, ok in (("L", r["L_equivalent"]), ("T", r["T_equivalent"]),
                                ("failures", r["failures_within_margin"])) if not ok]

    cells = {}
    for cell in CELLS:
        if cell.name == REFERENCE or cell.name not in by.index:
            continue
        v = by.loc[cell.name]
        per_h = {}
        for h in STUDY_H:
            r = rows.get((cell.name, h))
            if r is None:
                continue
            per_h["inf" if math.isinf(h) else f"{h:g}"] = {
                "drops": int(r["drops"]), "failed": int(r["failed"]), "outside": within(r),
                "nfev": r["nfev_median"], "nfev_vs_paper": r["nfev_median"] / paper_nfev[h] if h in paper_nfev
                else float("nan"), "L_lo90": 100 * r["L_lo90"], "L_hi90": 100 * r["L_hi90"],
                "T_lo90": 100 * r["T_lo90"], "T_hi90": 100 * r["T_hi90"]}
        cells[cell.name] = {"name": cell.name, "label": _label(cell), "method": cell.method,
                            "verdict": v["verdict"], "equivalent": v["equivalence"] == EQUIVALENT,
                            "equivalence": v["equivalence"], "closest": v["closest_test"],
                            "adjusted_p": v["family_adjusted_p"], "h": per_h}
    methods = {r["method"]: r.to_dict() for _, r in ver.iterrows()}
    traj = committed(str(TRAJECTORY_WORK_PRECISION))
    horizon, err_at = None, []
    if traj.exists():
        t = json.loads(traj.read_text())
        horizon = int(max(t["horizons_tau"]))  # the sweep's columns are error_10, error_50
        err_at = [r[f"error_{horizon}"] for r in t["rows"]
                  if r.get("adaptive") and r.get("level") == PAPER_CELL_RTOL and r.get(f"error_{horizon}") is not None]
    nfev_all = {c: cells[c]["h"]["inf"]["nfev"] for c in cells if "inf" in cells[c]["h"]}
    cheapest_free = min(nfev_all, key=nfev_all.get) if nfev_all else None
    return {
        "seeds": seeds, "hs": ["inf" if math.isinf(h) else f"{h:g}" for h in STUDY_H], "round": STUDY_ROUND,
        "reference": _label(BY_NAME[REFERENCE]), "reference_name": REFERENCE,
        "others": [_label(c) for c in CELLS if c.name != REFERENCE], "n_cells": len(CELLS) - 1,
        "shared_store": [c.name for c in CELLS if c.store], "paper": PAPER_CELL, "paper_preset": PAPER_PRESET_CELL,
        "fast": FAST_CELL, "fastest_equivalent": fastest_equivalent(ver, table),
        "cells": cells, "methods": methods, "cheapest_free": cheapest_free,
        "family_size": FAMILY_SIZE, "family_alpha": f"{FAMILY_ALPHA:g}", "family_z": family_z(FAMILY_SIZE),
        "chance_one_rejects": 1 - (1 - FAMILY_ALPHA) ** FAMILY_SIZE,
        "margin_L": f"{100 * eq.MARGIN_LENGTH:g}", "margin_T": f"{100 * eq.MARGIN_TIME:g}",
        "margin_failed": f"{100 * eq.MARGIN_FAILED:g}",
        "horizon": horizon, "error_at_horizon": (min(err_at), max(err_at)) if err_at else None}


def report(seeds: int, root: Path = ROOT, command: str = "", cells=CELLS, readme: Path | None = None,
           write: bool = True) -> dict:
    """cells.csv/.md, verdicts.csv and the chart statistical_work_precision.png in root (write False: none, for
    a page compared with the committed one); with readme, the study's page there, rewritten whole."""
    data = frames(cells, seeds, root)
    if REFERENCE not in data:
        raise InputError(f"the reference cell {REFERENCE} has no drops under {root}: run python -m solvers study work-precision run")
    ref = data[REFERENCE]
    for name, df in list(data.items()):  # only drops of the reference's N and T_k are comparable
        data[name] = df[(df["n_particles"] == ref["n_particles"].iloc[0]) & (df["t_max"] == ref["t_max"].iloc[0])]
        if data[name].empty:
            del data[name]
    table = with_family_detectable(compare_cells(data, REFERENCE), FAMILY_SIZE)
    root = Path(root)
    ver = verdicts(table, seeds)
    per_cell = cell_verdicts(table, seeds)
    page = render(__package__, block=readme_block(table, ver, seeds), begin=README_MARKERS[0],
                  end=README_MARKERS[1], answer=answer(ver, table, per_cell, seeds),
                  **page_context(table, ver, per_cell, seeds, root))
    if not write:
        return {"cells": table, "verdicts": ver, "page": page}
    root.mkdir(parents=True, exist_ok=True)
    table.to_csv(root / "cells.csv", index=False)
    ver.to_csv(root / "verdicts.csv", index=False)
    per_cell.to_csv(root / "cell_verdicts.csv", index=False)
    cols = ["cell", "h_over_d", "drops", "length_shift_pct", "length_shift_ci_pct", "time_shift_pct",
            "time_shift_ci_low_pct", "time_shift_ci_high_pct", "min_detectable_length_pct", "min_detectable_time_pct",
            "family_detectable_length_pct", "family_detectable_time_pct", "length_shift_p", "time_shift_p",
            "logrank_p", "anderson_darling_L_p", "failed", "failed_p",
            "nfev_median", "nfev_p90", "cpu_seconds_median", "cpu_seconds_drops", "wall_seconds_median",
            "seed_rho", "seed_rho_p"]
    counts = ["cell", "h_over_d", "drops", "failed", "failure_bias_time_pct", "time_shift_pct",
              "failure_bias_length_pct", "length_shift_pct", "breakup_2", "breakup_3", "no_breakup", "fraction_broken",
              "fraction_three_or_more", "length", "length_err", "ln_time", "ln_time_err"]
    lines = ["# Statistical work-precision: every cell against the reference", "",
             f"Reference: {REFERENCE}; seeds below {seeds} at h/D = inf and 1."
             f"{_left_sentence(still_to_run(table, seeds))} Shifts in % with 95 % intervals; "
             "the minimum detectable shift is 2 sigma of the difference from the measured spreads. Cost: "
             "velocity evaluations, and the worker's CPU seconds per drop (median over the drops whose record "
             f"measured it on {COST_THREADS} Numba thread on the cost CPU, {_cost_cpu_words(table)}; older "
             "records hold only the wall time, which includes waiting for a core; the wall column, too, is the "
             "cost CPU's drops only). seed_rho: Spearman rho of "
             "min(T, T_k) between the cell and the reference over the seeds both hold (they start from the same clouds); near 0, chaos has made them independent "
             "samples, as the two-sample tests assume (were it positive, they would be conservative).", "",
             _markdown(table[[c for c in cols if c in table]]), "", "## Counts and means", "",
             "Per cell and h/D, as Tables III and IV of the paper: the drops failed, broken into two and into three "
             "or more fragments, and not broken by T_k; the fractions broken and with three or more fragments "
             "(of the drops broken); mean (L - V0 T)/D and mean ln(T/tau) with their SEMs (broken drops). "
             "failure_bias_time_pct and failure_bias_length_pct: the shifts the cell's failed drops alone would make "
             "in the reference, since a drop fails only while unbroken and so the lost drops are long-lived ones "
             "(a random-failure model, failure_censoring_shift in solvers/report/cells.py); beside the measured "
             "shifts, they say how much of a lossy cell's shift its losses explain.", "",
             _markdown(table[[c for c in counts if c in table]]), "", "## Verdicts", "",
             "Cheapest setting per method not distinguished from the reference: no test of the cell's family "
             f"rejects ({', '.join(VERDICT_TESTS)} at each h/D; family-wise error {FAMILY_ALPHA:g}, Bonferroni, "
             f"so each of the {FAMILY_SIZE} p values is held to {FAMILY_ALPHA:g}/{FAMILY_SIZE}: a shift whose 95 % "
             "interval above excludes 0 does not by itself make a cell distinguishable; the shift the verdict sees "
             f"about half the time is family_detectable, {family_z(FAMILY_SIZE):.2f} spreads of the difference, "
             "beside min_detectable at 2). Cost as median nfev, and as median CPU seconds, against the paper's "
             "setting. Only cells holding every planned drop are judged, and none before the reference is complete. "
             "Not distinguished is a statement about power; cheapest_equivalent is the stronger one: the 90 % "
             f"intervals of both shifts inside the margins declared in solvers/report/equivalence.py ({margin_words()}), "
             "at both h/D (two one-sided tests).",
             "", _markdown(ver), verdict_sentences(ver, per_cell)
             + "Per cell, the test closest to rejecting and its family-adjusted p (min(1, m p) over the m tests "
             f"measured; the cell is distinguishable when it is below {FAMILY_ALPHA:g}). For a cell still filling it "
             "says where a verdict may fall, not what it is.", "", _cell_verdict_markdown(per_cell),
             markdown_footer(command)]
    (root / "cells.md").write_text("\n".join(lines))
    _chart(table, root / "statistical_work_precision.png", command)
    _detail_chart(table, root / "statistical_work_precision_detail.png", command)
    if readme is not None:
        write_page(readme, page, *README_MARKERS)
    return {"cells": table, "verdicts": ver, "page": page}
