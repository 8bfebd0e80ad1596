"""Tables III and IV, the paper's two fits, and the figures, from a results store.

Table IV conventions, as in the paper: over the drops that broke,
(L - V0 T)/D is the mean with its standard error; T/tau is exp(mean ln T/tau)
and its error is propagated from the standard error s of mean ln T/tau as
T * s.  Each row stands beside the paper's value with the difference in units
of the combined error sqrt(ours^2 + paper^2).
"""
from __future__ import annotations

from .validation import InputError

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import paper


def _h_key(h) -> str:
    return "inf" if not math.isfinite(float(h)) else f"{float(h):g}"


def beside_paper(ours: pd.DataFrame, name: str, on: str, quantities=()) -> pd.DataFrame:
    """Join the paper's table `name` as *_paper columns; add (ours - paper)/combined error per quantity."""
    ref = paper.table(name)
    if on == "h_over_d":
        ref["h_over_d"] = ref["h_over_d"].map(lambda s: _h_key(float(s)))
    out = ours.merge(ref, on=on, how="left", suffixes=("", "_paper"))
    for q in quantities:
        out[f"{q}_diff_sigma"] = (out[q] - out[f"{q}_paper"]) / np.hypot(out[f"{q}_err"], out[f"{q}_err_paper"])
    return out


def table3(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for h, g in df.groupby("h_over_d", sort=False):
        ok = g[g["status"] >= 0]
        broke = ok[ok["broke"].astype(bool)]
        rows.append({
            "h_over_d": _h_key(h),
            "breakup_2": int((broke["n_fragments"] == 2).sum()),
            "breakup_3": int((broke["n_fragments"] >= 3).sum()),
            "no_breakup": int((~ok["broke"].astype(bool)).sum()),
            "failed": int((g["status"] < 0).sum()),
            "total": int(len(g)),
        })
    return beside_paper(pd.DataFrame(rows), "III", "h_over_d")


def table4(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for h, g in df.groupby("h_over_d", sort=False):
        b = g[(g["status"] >= 0) & g["broke"].astype(bool)]
        n = len(b)
        length = b["length"].to_numpy(float)
        lnt = np.log(b["time"].to_numpy(float))
        sem = (lambda a: float(a.std(ddof=1) / math.sqrt(len(a))) if len(a) > 1 else float("nan"))
        t_mean = float(math.exp(lnt.mean())) if n else float("nan")
        z = b["z_at_time"].to_numpy(float) if ("z_at_time" in b and math.isfinite(float(h))) else np.array([])
        z = z[np.isfinite(z)]
        rows.append({
            "h_over_d": _h_key(h), "n_broke": n,
            "length": float(length.mean()) if n else float("nan"), "length_err": sem(length),
            "time": t_mean, "time_err": t_mean * sem(lnt),
            "ln_time": float(lnt.mean()) if n else float("nan"), "ln_time_err": sem(lnt),
            # where the body is when it breaks: near-wall drops migrate away first
            "h_at_T": float(z.mean()) if len(z) else float("nan"), "h_at_T_err": sem(z),
        })
    out = beside_paper(pd.DataFrame(rows), "IV", "h_over_d", ("length", "time"))
    out["in_paper"] = out["length_paper"].notna()  # e.g. h/D = 1.77, the experiments' h, is not
    return out


def _linear_fit(x, y, sigma=None):
    """Least squares y = a x + b; parameter errors from the covariance (scaled by the residuals)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    w = None if sigma is None else 1.0 / np.asarray(sigma, float)
    (a, b), cov = np.polyfit(x, y, 1, w=w, cov=True) if len(x) > 3 else (np.polyfit(x, y, 1), np.full((2, 2), np.nan))
    return float(a), float(math.sqrt(cov[0, 0])), float(b), float(math.sqrt(cov[1, 1]))


def fits(df: pd.DataFrame, t4: pd.DataFrame) -> pd.DataFrame:
    """The paper's two fits over its rows (h/D = inf at D/h = 0; extra rows such as 1.77 left out).

    (L - V0 T)/D against D/h: the paper's fit is reproduced by an unweighted least-squares fit of its
    own 11 rows, so that is the row compared with the paper; the fit weighted by our errors stands
    beside it as "..._weighted" (no paper value).  ln T against L: over every broken drop, unweighted.
    """
    rows = []
    ok = t4[(t4["n_broke"] > 1) & t4["in_paper"]] if "in_paper" in t4 else t4[t4["n_broke"] > 1]
    inv_h = ok["h_over_d"].map(lambda s: 0.0 if s == "inf" else 1.0 / float(s))
    if len(ok) >= 2:
        for name, sigma in (("simulation_length_vs_inverse_h", None),
                            ("simulation_length_vs_inverse_h_weighted", ok["length_err"])):
            a, da, b, db = _linear_fit(inv_h, ok["length"], sigma)
            rows.append({"fit": name, "convention": "weighted by our errors" if sigma is not None else
                         "unweighted (the paper's)", "slope": a, "slope_err": da, "intercept": b,
                         "intercept_err": db})
    broke = df[(df["status"] >= 0) & df["broke"].astype(bool)]
    if len(broke) >= 3:
        a, da, b, db = _linear_fit(broke["length"], np.log(broke["time"].astype(float)))
        rows.append({"fit": "simulation_lntime_vs_length", "convention": "unweighted, every broken drop",
                     "slope": a, "slope_err": da, "intercept": b, "intercept_err": db})
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    return beside_paper(out, "fits", "fit", ("slope", "intercept"))


OUTCOME_FIELDS = ("broke", "time", "length", "n_fragments", "retained", "orientation_deg", "split_time",
                  "confirm_time", "z_at_time", "fragment_sizes")


def variant_frames(df: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The store's frame once per detector variant, its outcome columns replaced by the variant's."""
    names = sorted({c.split("/")[1] for c in df.columns if c.startswith("variants/")})
    out = {}
    for name in names:
        v = df.copy()
        for f in OUTCOME_FIELDS:
            key = f"variants/{name}/{f}"
            if key in v:
                v[f] = v[key]
        v["broke"] = v["broke"].fillna(False).astype(bool)
        out[name] = v
    return out


def sensitivity(df: pd.DataFrame) -> pd.DataFrame:
    """Table IV under each one-parameter detector variant, beside the main detector's.

    Shifts are in units of the main row's error (the variants see the same drops,
    so the errors are not independent: this says how far a parameter choice moves
    the statistic against its own statistical spread).
    """
    frames = variant_frames(df)
    if not frames:
        return pd.DataFrame()
    main4 = table4(df).set_index("h_over_d")
    rows = []
    for name, v in frames.items():
        t4 = table4(v).set_index("h_over_d")
        for h, r in t4.iterrows():
            m = main4.loc[h]
            rows.append({"variant": name, "h_over_d": h, "n_broke": int(r["n_broke"]), "n_broke_main": int(m["n_broke"]),
                         "length": r["length"], "length_err": r["length_err"], "time": r["time"],
                         "time_err": r["time_err"],
                         "length_shift_sigma": (r["length"] - m["length"]) / m["length_err"],
                         "time_shift_sigma": (r["time"] - m["time"]) / m["time_err"]})
    return pd.DataFrame(rows)


def _markdown(df: pd.DataFrame, floatfmt: str = ".3g") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, (float, np.floating)):
                cells.append("" if np.isnan(v) else format(v, floatfmt))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


README_BEGIN = "<!-- results:begin (written by python -m solvers report --readme) -->"
README_END = "<!-- results:end -->"


def _fit_line(r) -> str:
    def pm(v, e):
        return f"{v:.3g} +- {e:.2g}" if np.isfinite(e) else f"{v:.3g} (no error estimate: too few rows)"

    text = f"- Fit {r['fit']} ({r['convention']}): slope {pm(r['slope'], r['slope_err'])}"
    if pd.notna(r.get("slope_paper")) and pd.notna(r.get("slope_diff_sigma")):
        text += f" (paper {r['slope_paper']:g} +- {r['slope_err_paper']:g}, {r['slope_diff_sigma']:+.1f} sigma)"
    text += f", intercept {pm(r['intercept'], r['intercept_err'])}"
    if pd.notna(r.get("intercept_paper")) and pd.notna(r.get("intercept_diff_sigma")):
        text += (f" (paper {r['intercept_paper']:g} +- {r['intercept_err_paper']:g}, "
                 f"{r['intercept_diff_sigma']:+.1f} sigma)")
    return text + "."


def _listed(table, head: str, item, sep: str = ", ") -> list[str]:
    """One summary line listing item(row) for each row of table; none for a missing or empty table."""
    if table is None or table.empty:
        return []
    return ["- " + head + sep.join(item(r) for _, r in table.iterrows()) + "."]


def seed_coverage(df: pd.DataFrame) -> str:
    """Which seeds the store holds at every h/D: a store still filling must say so beside its tables."""
    per_h = df.groupby("h_over_d")["seed"].apply(lambda s: set(int(v) for v in s))
    common = set.intersection(*per_h) if len(per_h) else set()
    whole = 0
    while whole in common:
        whole += 1
    sizes = per_h.map(len)
    text = (f"Seeds: {int(sizes.min())} to {int(sizes.max())} per h/D over {len(per_h)} distances; seeds 0-{whole - 1} "
            f"at every h/D" if whole else "Seeds: no seed is present at every h/D")
    if sizes.min() != sizes.max() or max((max(v) for v in per_h), default=-1) >= whole:
        text += " (the store is still filling: rows rest on different seeds)"
    return text + "."


def summary_markdown(t3: pd.DataFrame, t4: pd.DataFrame, ft: pd.DataFrame, source: str,
                     extra: dict | None = None, coverage: str | None = None) -> str:
    """The README's comparison block: generated, never typed."""
    extra = extra or {}
    lines = [f"Generated from `{source}` (see its `tables.md` for every column, machine and versions).", ""]
    if coverage:
        lines += [coverage, ""]
    in_paper = t3["total_paper"].notna()
    tot = t3.loc[in_paper, ["breakup_2", "breakup_3", "no_breakup", "failed", "total"]].sum()
    ptot = t3.loc[in_paper, ["breakup_2_paper", "breakup_3_paper", "no_breakup_paper", "total_paper"]].sum()
    lines.append(f"- Outcomes over the paper's {int(in_paper.sum())} distances, {int(tot['total'])} drops: "
                 f"{int(tot['breakup_2'])} broke into 2, {int(tot['breakup_3'])} into 3 or more, "
                 f"{int(tot['no_breakup'])} did not break by T_k, {int(tot['failed'])} failed (paper, "
                 f"{int(ptot['total_paper'])} drops: {int(ptot['breakup_2_paper'])}, "
                 f"{int(ptot['breakup_3_paper'])}, {int(ptot['no_breakup_paper'])}).")
    lines += _listed(extra.get("claims"), "The paper's claims on the h-dependence (`claims.csv`): ",
                     lambda r: f"{r['claim']}: {r['verdict']} ({r['value']})", "; ")
    counts = extra.get("breakup_counts")
    if counts is not None and not counts.empty:
        low = counts[counts["fisher_p"] < 0.05]
        lines.append(f"- Broken by T_k, per h/D against the paper (Fisher): {len(low)} of {len(counts)} rows below "
                     "p = 0.05" + (": " + ", ".join(f"{r['h_over_d']} ({int(r['broke'])}/{int(r['drops'])} against "
                                                   f"{int(r['broke_paper'])}/{int(r['drops_paper'])}, p = "
                                                   f"{r['fisher_p']:.2g})" for _, r in low.iterrows()) if len(low) else "")
                     + ".")
    agree = extra.get("agreement")
    if agree is not None and not agree.empty:
        for q, name in (("length", "(L - V0 T)/D"), ("time", "T/tau")):
            parts = [f"{int(r['within_1'])} of {int(r['rows'])} within 1 combined error, {int(r['within_2'])} "
                     f"within 2, chi2 {r['chi2']:.1f} for {int(r['dof'])} (p = {r['chi2_p']:.2g}), "
                     f"{int(r['above_paper'])} rows above the paper (sign test p = {r['sign_test_p']:.2g}) "
                     f"with the paper's errors {r['convention']}"
                     for _, r in agree[agree["quantity"] == q].iterrows()]
            lines.append(f"- {name}: " + "; ".join(parts) + ".")
    lean = extra.get("lean")
    if lean is not None and not lean.empty:
        for _, r in lean.iterrows():
            if r["detector"] not in ("main", "gap_0") or pd.isna(r.get("time_ratio")):
                continue
            label = "main detector" if r["detector"] == "main" else "rule without the gap (gap_0)"
            lines.append(f"- Lean, pooled over the paper's rows ({label}): T x {r['time_ratio']:.3f} "
                         f"({r['ln_time_shift_sigma']:+.1f} sigma), L {r['length_shift']:+.1f} D "
                         f"({r['length_shift_sigma']:+.1f} sigma).")
    for _, r in ft.iterrows():
        lines.append(_fit_line(r))
    frag = extra.get("fragments")
    if frag is not None and not frag.empty:
        r = frag[frag["detector"] == "main"].iloc[0] if "detector" in frag else frag.iloc[0]
        lines.append(f"- Three or more fragments: {int(r['three_or_more'])} of {int(r['broke'])} break-ups "
                     f"(paper {int(r['paper_three_or_more'])} of {int(r['paper_broke'])}; Fisher p = "
                     f"{r['fisher_p']:.2g}); third fragment below 1.5x the size threshold in "
                     f"{int(r['third_below_1.5x_threshold'])} of {int(r['third_sizes_known'])}.")
        if "detector" in frag:
            by = frag.set_index("detector")
            moments = [(n, t) for n, t in (("confirm_10", "10 tau"), ("main", "20 tau"), ("confirm_40", "40 tau"))
                       if n in by.index]
            if len(moments) > 1:
                lines.append("- Three or more fragments by when they are counted after the split: " + ", ".join(
                    f"{t}: {int(by.loc[n, 'three_or_more'])}/{int(by.loc[n, 'broke'])} (Fisher p = "
                    f"{by.loc[n, 'fisher_p']:.2g})" for n, t in moments) + ".")
    orient = extra.get("orientation")
    if orient is not None and not orient.empty:
        sim = orient[orient["source"] == "simulation"]
        exp = orient[orient["source"] == "experiment"].iloc[0]
        near = sim[sim["h_over_d"] == exp["h_over_d"]]
        text = (f"- Fragments' centre line within 30 deg of the wall (random: 1/3): "
                + ", ".join(f"{r['h_over_d']}: {int(r['along_wall'])}/{int(r['drops'])}" for _, r in sim.iterrows())
                + f"; experiments at h/D = {exp['h_over_d']}: {int(exp['along_wall'])}/{int(exp['drops'])}")
        if len(near):
            text += f" against {int(near.iloc[0]['along_wall'])}/{int(near.iloc[0]['drops'])} simulated"
        lines.append(text + ".")
    lines += _listed(extra.get("orientation_trends"), "Orientation against the wall distance (Spearman, wall drops): ",
                     lambda r: f"with {r['against']}: rho {r['spearman_rho']:+.2f} (p = {r['p']:.2g})")
    lines += _listed(extra.get("migration"), "Body centroid's distance from the wall at T (mean, in D; start in "
                     "brackets): ", lambda r: f"{r['h_at_T']:.2f} ({r['h_over_d']})")
    lines += ["", _markdown(t4[["h_over_d", "n_broke", "length", "length_err", "length_paper", "length_diff_sigma",
                                "time", "time_err", "time_paper", "time_diff_sigma", "h_at_T"]], ".3g")]
    return "\n".join(lines)


def update_readme(readme: Path, block: str, begin: str = README_BEGIN, end: str = README_END) -> None:
    """Replace what lies between the begin and end markers of the README with block."""
    text = Path(readme).read_text()
    if begin not in text or end not in text:
        raise InputError(f"{readme} has no generated block ({begin} ... {end})")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    Path(readme).write_text(head + begin + "\n" + block + "\n" + end + tail)


def write_report(store, out_dir: Path, command: str, readme: Path | None = None) -> dict:
    """Write table3/table4/fits as CSV and Markdown, and the figures, into out_dir."""
    from .provenance import markdown_footer, write_json

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    df = store.frame()
    if df.empty:
        raise InputError(f"the store at {store.root} holds no finished drops")
    df = df.copy()  # Store.frame() is sorted far-to-near, then by seed
    df["h_over_d"] = df["h_over_d"].astype(float)
    refuse_mixed_settings(df, store.root)
    t3, t4 = table3(df), table4(df)
    ft = fits(df, t4)
    sens = sensitivity(df)
    extra = comparison_tables(df, t4, t3)
    settings = df.iloc[0][["n_particles", "method", "rtol", "atol", "dt", "t_max"]].to_dict()
    precision = df.iloc[0].get("precision")  # absent (NaN) in float64 records
    settings["precision"] = precision if isinstance(precision, str) else "float64"
    settings["sensitivity"] = bool(df.iloc[0].get("sensitivity", False))
    footer = markdown_footer(command)
    for name, table in (("table3", t3), ("table4", t4), ("fits", ft), ("sensitivity", sens), *extra.items()):
        if not table.empty:
            table.to_csv(out_dir / f"{name}.csv", index=False)
    coverage = seed_coverage(df)
    missing = store.quarantined()
    missing_note = (f"**{len(missing)} record(s) could not be read and were moved to `{store.corrupt}`; their "
                    f"drops are missing from these tables: {', '.join(m[:-5] for m in missing)}. Run the same "
                    "`tables` command again to recompute them.**" if missing else "")
    md = ["# Tables III and IV from the store", "",
          f"Store: `{store.root}`; {len(df)} drops; settings (every drop): {settings}.", "",
          coverage, "",
          *([missing_note, ""] if missing else []),
          "## Table III: outcome counts (paper's values in the *_paper columns)", "", _markdown(t3), "",
          "## Table IV: (L - V0 T)/D and T/tau over broken drops", "",
          "T/tau is exp(mean ln T/tau); diff_sigma is (ours - paper) / combined error.", "",
          _markdown(t4[["h_over_d", "n_broke", "length", "length_err", "length_paper", "length_err_paper",
                        "length_diff_sigma", "time", "time_err", "time_paper", "time_err_paper",
                        "time_diff_sigma", "h_at_T", "h_at_T_err", "in_paper"]]), "",
          "h_at_T: the body centroid's mean distance from the wall at T, in D (h_over_d is where it started); "
          "rows with in_paper False are not in the paper's Table IV.", "",
          "## Fits", "", _markdown(ft) if not ft.empty else "(too few broken drops)\n"]
    for name, title, note in EXTRA_SECTIONS:
        if name in extra and not extra[name].empty:
            md += [f"## {title}", "", note, "", _markdown(extra[name])]
    if not sens.empty:
        md += ["## Detector sensitivity: Table IV with one parameter moved", "",
               "Shift in units of the main detector's error for that row; n_broke counts drops the variant "
               "confirmed within 60 tau of the main detector's confirmation.", "",
               _markdown(sens[["variant", "h_over_d", "n_broke", "n_broke_main", "length", "length_shift_sigma",
                               "time", "time_shift_sigma"]])]
    md.append(footer)
    (out_dir / "tables.md").write_text("\n".join(md))
    wall = float(df["wall_seconds"].sum())
    # each drop's end: its finished_unix, or its record file's time for stores written before that field
    mtime = {p.stem: p.stat().st_mtime for p in store.drops.glob("*.json")}
    ends = [float(r["finished_unix"]) if "finished_unix" in r and pd.notna(r["finished_unix"]) else mtime[r["key"]]
            for _, r in df.iterrows()]
    starts = [e - float(w) for e, w in zip(ends, df["wall_seconds"])]
    elapsed = (max(ends) - min(starts)) if ends else None
    nfev = int(pd.to_numeric(df["nfev"], errors="coerce").fillna(0).sum()) if "nfev" in df else None
    npz = [p.stat().st_size for p in store.drops.glob("*.npz")]
    write_json(out_dir / "report.json", {"drops": len(df), "drop_wall_seconds_sum": wall,
                                         "elapsed_seconds_first_start_to_last_end": elapsed,
                                         "nfev_sum": nfev,
                                         "drops_with_snapshots": len(npz),
                                         "records_unreadable": len(missing),
                                         "snapshot_kib_per_drop": (sum(npz) / len(npz) / 1024) if npz else None,
                                         "note": "elapsed: first drop start to last drop end; meaningful for "
                                                 "a store filled by one uninterrupted run",
                                         "settings": {k: (None if isinstance(v, float) and np.isnan(v) else v)
                                                      for k, v in settings.items()}}, command)
    summary = summary_markdown(t3, t4, ft, str(out_dir), extra, coverage) + "\n" + (missing_note + "\n\n" if missing else "") \
        + footer
    (out_dir / "summary.md").write_text(summary)
    if readme is not None:
        update_readme(readme, summary)
    _figures(df, t4, out_dir, command)
    if not sens.empty:
        _sensitivity_figure(sens, out_dir, command)
    from .report_figures import migration_figure, orientation_figure, survival_figure

    if not extra["orientation"].empty:
        orientation_figure(extra["orientation"], out_dir, command)
    migration_figure(df, out_dir, command)
    survival_figure(df, out_dir, command)
    return {"table3": t3, "table4": t4, "fits": ft, "sensitivity": sens, **extra, "missing": missing}


EXTRA_SECTIONS = (
    ("claims", "The paper's claims about the dependence on h, tested",
     "Each claim with its test and verdict at the 5 % level ('cannot tell': the test has no power here); "
     "the tables below give the numbers behind each."),
    ("linearity", "(L - V0 T)/D, T and ln T against D/h for h >= D: line and quadratic",
     "Weighted by the rows' SEMs; h = inf at D/h = 0."),
    ("lntime_vs_length", "ln T against L per h/D", "slope_pull: (slope - weighted mean slope) / its error."),
    ("spread", "Spread of L and ln T per h/D", "SD over broken drops, with its standard error."),
    ("skewness", "Skewness of T and ln T per h/D", "D'Agostino's normality test p-values beside."),
    ("breakup_probability", "Fraction broken by T_k per h/D", "Wilson 95 % interval; failed drops left out."),
    ("retained", "Particles retained at T per h/D, and at fixed ln T",
     "Last row: least squares retained/N = a + b ln T + c D/h over all broken drops; the value is c."),
    ("block_spread", "How far blocks of 30 drops sit from the whole ensemble",
     "Per h/D over the complete blocks of 30 seeds (the paper's ensemble size): the SD of the block means "
     "against the blocks' median SEM; each block's rows are in blocks.csv."),
    ("agreement", "Agreement with the paper in two error conventions",
     "'as printed': the paper's errors as they stand.  'consistent with our spread': the paper's error on L "
     "replaced by SD_ours(L)/sqrt(n_paper), the SEM its row would have with our spread (the printed L errors "
     "are about twice that, which cannot be an SEM given how closely ln T follows L).  T errors as printed in both."),
    ("breakup_counts", "Table III per h/D: broken by T_k against the paper",
     "Fisher's exact test on broken / not broken (failed drops left out); with 11 rows, about one in twenty "
     "tests falls below 0.05 by chance."),
    ("lean", "The lean: ours against the paper pooled over its rows, per detector",
     "time_ratio = exp(weighted mean of ln T_ours - ln T_paper); length_shift in D; sigma from the combined "
     "errors as printed.  gap_0 is the rule without the gap; the other rows are the sensitivity variants."),
    ("fragments", "Break-ups into three or more fragments",
     "Fisher's exact test against the paper's count; third_over_threshold is the third fragment's size over "
     "the fragment-size threshold (a third fragment just above it is a small lump, not a third lobe)."),
    ("orientation", "Orientation of the fragments' centre line against the wall",
     "along_wall: angle <= 30 deg between the centre line's horizontal projection and the wall; a random "
     "orientation gives 1/3.  Wilson 95 % interval; two-sided binomial test against 1/3.  The experiment row is "
     "the paper's 23 of 25 drops at h = 2 mm."),
    ("orientation_trends", "Does the orientation follow the distance from the wall?",
     "Spearman rank correlation of the angle with D/h at the start, and with D/h at T (the body centroid's "
     "distance when it breaks), over broken wall drops."),
    ("migration", "Migration away from the wall before break-up",
     "h_at_T: the body centroid's distance from the wall at T, in D; drift = h_at_T - h/D at the start."),
)


def comparison_tables(df: pd.DataFrame, t4: pd.DataFrame, t3: pd.DataFrame | None = None) -> dict[str, pd.DataFrame]:
    from . import comparison
    from .breakup import VARIANTS

    frames = variant_frames(df)
    min_fragment = float(df["detector_min_fragment"].iloc[0])
    from . import claims

    full = claims.blocks(df)
    lt = claims.lntime_vs_length(df)
    return {
        "claims": claims.claims_table(df, t4),
        "linearity": claims.linearity(t4),
        "lntime_vs_length": lt,
        "spread": claims.spread(df),
        "skewness": claims.skewness(df),
        "breakup_probability": claims.breakup_probability(df),
        "retained": claims.retained(df),
        "blocks": full,
        "block_spread": claims.block_spread(full, t4) if not full.empty else pd.DataFrame(),
        "agreement": comparison.agreement(df, t4),
        "breakup_counts": comparison.breakup_counts(t3 if t3 is not None else table3(df)),
        "lean": comparison.lean_by_detector(df, {n: table4(v) for n, v in frames.items()}),
        "fragments": pd.concat(
            [comparison.fragments(df, min_fragment).assign(detector="main")]
            + [comparison.fragments(v, float(params.get("min_fragment", min_fragment))).assign(detector=n)
               for n, v in frames.items() for params in [VARIANTS.get(n, {})]],
            ignore_index=True),
        "orientation": comparison.orientation(df),
        "orientation_trends": comparison.orientation_trends(df),
        "migration": comparison.migration(df),
    }


SETTING_COLUMNS = ("n_particles", "t_max", "method", "rtol", "atol", "dt", "snapshot_dt", "sensitivity",
                   "precision", "max_nfev", "backend")


def setting_of(rec: dict) -> dict:
    """The part of a record or spec's settings that must be equal across one store (all but h/D and seed)."""
    return {k: rec.get(k) for k in sorted(rec) if k in SETTING_COLUMNS or k.startswith("detector_")}


def refuse_new_settings(store, specs) -> None:
    """Before a run: refuse specs whose setting differs from what the store already holds (one line)."""
    if not specs:
        return
    new = setting_of(specs[0].settings())
    for rec in store.records():
        old = setting_of(rec)
        diff = [f"{k} ({old.get(k)} in the store, {new.get(k)} asked)" for k in sorted(set(old) | set(new))
                if old.get(k) != new.get(k)]
        if diff:
            raise InputError(f"the store at {store.root} holds drops with other settings: {'; '.join(diff)}; "
                             "give this run its own --out")


def refuse_mixed_settings(df: pd.DataFrame, root) -> None:
    """One store, one setting (h/D and seed aside): pooling drops run differently would mix their statistics."""
    cols = [c for c in df.columns if c in SETTING_COLUMNS or c.startswith("detector_")]
    differing = []
    for c in cols:
        values = {("absent" if (isinstance(v, float) and math.isnan(v)) or v is None else v) for v in df[c]}
        if len(values) > 1:
            differing.append(f"{c} ({', '.join(sorted(map(str, values)))})")
    if differing:
        raise InputError(f"the store at {root} holds drops run with different settings: {'; '.join(differing)}; "
                         "give each setting its own --out")


def _sensitivity_figure(sens, out_dir, command):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hs = list(dict.fromkeys(sens["h_over_d"]))
    names = list(dict.fromkeys(sens["variant"]))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for ax, q in zip(axes, ("length", "time")):
        for k, name in enumerate(names):
            v = sens[sens["variant"] == name].set_index("h_over_d").reindex(hs)
            ax.plot(np.arange(len(hs)) + 0.06 * (k - len(names) / 2), v[f"{q}_shift_sigma"], "o-", ms=4,
                    label=name)
        ax.axhspan(-1, 1, color="0.9")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(range(len(hs)), hs)
        ax.set_xlabel("h/D")
        ax.set_title(f"shift of {'(L - V0 T)/D' if q == 'length' else 'T/tau'} [main error bars]", fontsize=9)
    axes[0].set_ylabel("(variant - main) / error of main")
    axes[1].legend(fontsize=7, ncol=2)
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "detector_sensitivity.png", dpi=120)
    plt.close(fig)


def _figures(df, t4, out_dir, command):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = t4[t4["n_broke"] > 0].copy()
    finite = ok[ok["h_over_d"] != "inf"]
    hx = finite["h_over_d"].astype(float)
    inf_row = ok[ok["h_over_d"] == "inf"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, q, label in ((axes[0], "length", "(L - V0 T)/D"), (axes[1], "time", "T/tau")):
        ax.errorbar(hx, finite[q], finite[f"{q}_err"], fmt="o", capsize=3, label="this suite")
        ax.errorbar(hx * 1.04, finite[f"{q}_paper"], finite[f"{q}_err_paper"], fmt="s", mfc="none", capsize=3,
                    label="paper (Table IV)")
        if len(inf_row):
            r = inf_row.iloc[0]
            ax.axhline(r[q], color="C0", lw=1)
            ax.axhspan(r[q] - r[f"{q}_err"], r[q] + r[f"{q}_err"], color="C0", alpha=0.15, label="ours, h = inf")
            ax.axhline(r[f"{q}_paper"], color="C1", lw=1, ls="--", label="paper, h = inf")
        if len(finite):  # a wall-free store has no h axis to scale
            ax.set_xscale("log")
        ax.set_xlabel("h/D")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    fig.suptitle("Destabilization length and time against distance from the wall", fontsize=10)
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "length_time_vs_h.png", dpi=120)
    plt.close(fig)

    broke = df[(df["status"] >= 0) & df["broke"].astype(bool)].copy()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    at5 = broke[np.isclose(broke["h_over_d"], 5.0)]
    hist_src = at5 if len(at5) else broke
    axes[0].hist(np.log(hist_src["time"].astype(float)), bins=10)
    axes[0].set_xlabel("ln T/tau")
    axes[0].set_title(f"h/D = {'5' if len(at5) else 'all'} ({len(hist_src)} drops)", fontsize=9)
    hplot = broke["h_over_d"].replace(np.inf, np.nan)
    xs = np.where(np.isfinite(broke["h_over_d"]), broke["h_over_d"], np.nanmax(hplot) * 3 if hplot.notna().any() else 100)
    axes[1].semilogx(xs, broke["retained"], "o", alpha=0.6)
    axes[1].set_xlabel("h/D (rightmost: no wall)")
    axes[1].set_ylabel("particles in the drop at T")
    axes[2].semilogx(xs, broke["orientation_deg"], "o", alpha=0.6)
    axes[2].set_ylim(-5, 95)
    axes[2].set_xlabel("h/D (rightmost: no wall)")
    axes[2].set_ylabel("fragment line to wall [deg] (0: along the wall)")
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "drop_statistics.png", dpi=120)
    plt.close(fig)
