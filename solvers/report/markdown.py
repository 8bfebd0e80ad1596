"""Markdown, written one way: tables, the summary block, the README splice; and the one h/D label.

markdown_table is the one Markdown table writer of the suite (the report and the
benchmarks' result files).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..mobility.models import DEFAULT_WALL_MODEL, POINT_SIZE
from ..validation import InputError
from ..protocol import PAPER_ATOL, PAPER_N, PAPER_RTOL, PAPER_T_MAX


def h_key(h) -> str:
    """h/D as the tables label it: "inf" for no wall, else the shortest form (1.77, 10)."""
    return "inf" if not math.isfinite(float(h)) else f"{float(h):g}"


def markdown_table(df: pd.DataFrame, floatfmt: str = ".3g") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, (float, np.floating)):
                cells.append("" if np.isnan(v) else format(v, floatfmt))
            else:
                cells.append(str(v).replace("|", "\\|"))  # a bare | would end the cell (|skew T|)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def readme_markers(source) -> tuple[str, str]:
    """The begin and end markers of the whole block generated from one store (docs/paper.md holds one per
    store)."""
    source = Path(source).as_posix()
    return (f"<!-- results:begin {source} (written by python -m solvers report {source} --readme docs/paper.md) -->",
            f"<!-- results:end {source} -->")


def headline_markers(source) -> tuple[str, str]:
    """The begin and end markers of a store's headline block, Table IV against the paper (the README's)."""
    source = Path(source).as_posix()
    return (f"<!-- table-iv:begin {source} (written by python -m solvers report {source} --readme README.md) -->",
            f"<!-- table-iv:end {source} -->")


def headline_markdown(t4: pd.DataFrame, source: str, settings: dict | None = None, coverage: str = "") -> str:
    """Table IV against the paper, row by row, with the difference in units of the combined error."""
    caveat = SIGMA_CAVEAT if settings and protocol_differences(settings) else ""
    shown = t4[["h_over_d", "n_broke", "length", "length_err", "length_paper", "length_diff_sigma",
                "time", "time_err", "time_paper", "time_diff_sigma"]]
    if caveat:
        shown = shown.rename(columns={c: c + caveat for c in shown.columns if c.endswith("sigma")})
    head = settings_header(settings, coverage) if settings else []
    return "\n".join([f"Table IV against the paper, generated from `{source}` (every table and figure of it: "
                      "[the paper comparison](docs/paper.md)).", "", *head, "",
                      "length: mean (L - V0 T)/D, time: exp(mean ln T/tau), over the broken drops, with their "
                      "standard errors; *_diff_sigma: (ours - paper) / the combined error of the two rows.", "",
                      markdown_table(shown, ".3g").rstrip("\n")])


def update_blocks(path: Path, blocks) -> int:
    """Write each (block, begin, end) whose markers the file holds; how many it held (none: an InputError)."""
    text = Path(path).read_text()
    held = [(b, begin, end) for b, begin, end in blocks if begin in text and end in text]
    if not held:
        raise InputError(f"{path} has no generated block of this store ({blocks[0][1]} ... {blocks[0][2]})")
    for block, begin, end in held:
        update_readme(path, block, begin, end)
    return len(held)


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


def _perm(r, q: str) -> str:
    p = r.get(f"{q}_block_sd_perm_p")
    return f" (p {p:.2g})" if p is not None and pd.notna(p) else ""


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
    per = f"{int(sizes.min())}" if sizes.min() == sizes.max() else f"{int(sizes.min())} to {int(sizes.max())}"
    where = "at the one h/D" if len(per_h) == 1 else f"per h/D over {len(per_h)} distances"
    seeds = f"seed 0" if whole == 1 else f"seeds 0-{whole - 1}"
    text = (f"Seeds: {per} {where}; {seeds} at every h/D" if whole else "Seeds: no seed is present at every h/D")
    if sizes.min() != sizes.max() or max((max(v) for v in per_h), default=-1) >= whole:
        text += " (the store is still filling: rows rest on different seeds)"
    return text + "."


def num(value, spec: str, missing: str = "too few drops") -> str:
    """A statistic as prose prints it: the number, or what its absence means (never 'nan')."""
    try:
        ok = value is not None and math.isfinite(float(value))
    except (TypeError, ValueError):
        ok = False
    return format(float(value), spec) if ok else missing


def km_interval(median, lo, hi, spec: str = ".0f") -> str:
    """A Kaplan-Meier median with its interval: an upper end censoring leaves open is 'unbounded', a median
    beyond the last event 'not reached (over half unbroken)'."""
    if not (median is not None and math.isfinite(float(median))):
        return "not reached (over half unbroken)"
    return f"{format(median, spec)} [{num(lo, spec, 'unbounded')}, {num(hi, spec, 'unbounded')}]"


SIGMA_CAVEAT = "\u2020"  # marks each sigma column of a run not at the paper's settings


def protocol_differences(settings: dict) -> list[str]:
    """How a store's settings differ from the paper's protocol (empty: it is the paper's)."""
    paper = {"n_particles": PAPER_N, "t_max": PAPER_T_MAX, "method": "ode113", "rtol": PAPER_RTOL,
             "atol": PAPER_ATOL, **PAPER_DEFAULTS}
    out = []
    for k, v in paper.items():
        mine = settings.get(k)
        if mine is None or (isinstance(mine, float) and math.isnan(mine)):
            mine = PAPER_DEFAULTS.get(k)  # a setting a record leaves out is the paper's
        if mine != v:
            out.append(f"{k} {mine} (paper {v})")
    return out


# the settings a record holds only where they differ from the paper's: full images, point forces, uniform
# points (ensemble.spec.DropSpec.settings)
PAPER_DEFAULTS = {"model": DEFAULT_WALL_MODEL, "size": POINT_SIZE, "exclusion": 0.0}


def _model_words(settings: dict) -> str:
    size = settings.get("size") if isinstance(settings.get("size"), str) else POINT_SIZE
    exclusion = settings.get("exclusion")
    body = "point forces" if size == POINT_SIZE else f"spheres of size rule {size}"
    if isinstance(exclusion, (int, float)) and exclusion > 0:
        return f"{body}, hard start (no two centres closer than {exclusion:.4g} D)"
    return f"{body}, uniform start"


def settings_header(settings: dict, seeds: str) -> list[str]:
    """What a summary is, at its top: N, T_k, method and control, precision, model, seeds."""
    control = (f"dt {settings['dt']:g}" if isinstance(settings.get("dt"), (int, float)) and not math.isnan(settings["dt"])
               else f"rtol {settings.get('rtol'):g}, atol {settings.get('atol'):g}")
    model = settings.get("model") if isinstance(settings.get("model"), str) else "blake"
    lines = [f"**What this is:** N = {int(settings['n_particles'])}, T_k = {float(settings['t_max']):g} tau, "
             f"{settings['method']} ({control}), {settings.get('precision', 'float64')} precision, wall model "
             f"{model}, {_model_words(settings)}. {seeds}"]
    differs = protocol_differences(settings)
    if differs:
        lines += ["", f"**Not the paper's protocol** ({'; '.join(differs)}): every sigma column below, marked "
                  f"{SIGMA_CAVEAT}, compares with the paper's numbers at its own settings, so read it as a contrast, "
                  "not as a test of agreement."]
    return lines


def summary_markdown(t3: pd.DataFrame, t4: pd.DataFrame, ft: pd.DataFrame, source: str,
                     extra: dict | None = None, coverage: str | None = None, settings: dict | None = None) -> str:
    """The README's comparison block: generated, never typed."""
    extra = extra or {}
    lines = [f"Generated from `{source}` (see its `tables.md` for every column, machine and versions).", ""]
    if settings:
        lines += settings_header(settings, coverage or "") + [""]
        coverage = None
    caveat = SIGMA_CAVEAT if settings and protocol_differences(settings) else ""
    if coverage:
        lines += [coverage, ""]
    in_paper = t3["total_paper"].notna()
    tot = t3.loc[in_paper, ["breakup_2", "breakup_3", "no_breakup", "failed", "total"]].sum()
    ptot = t3.loc[in_paper, ["breakup_2_paper", "breakup_3_paper", "no_breakup_paper", "total_paper"]].sum()
    rows = int(in_paper.sum())
    where = (f"at h/D = {h_key(t3.loc[in_paper, 'h_over_d'].iloc[0])} (one of the paper's rows)" if rows == 1
             else f"over the paper's {rows} distances")
    lines.append(f"- Outcomes {where}, {int(tot['total'])} drops: "
                 f"{int(tot['breakup_2'])} broke into 2, {int(tot['breakup_3'])} into 3 or more, "
                 f"{int(tot['no_breakup'])} did not break by T_k, {int(tot['failed'])} failed (paper, "
                 f"{int(ptot['total_paper'])} drops: {int(ptot['breakup_2_paper'])}, "
                 f"{int(ptot['breakup_3_paper'])}, {int(ptot['no_breakup_paper'])}).")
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
        lines.append(f"- Three or more fragments (the paper's rows only): {int(r['three_or_more'])} of {int(r['broke'])} break-ups "
                     f"(paper {int(r['paper_three_or_more'])} of {int(r['paper_broke'])}; Fisher p = "
                     f"{r['fisher_p']:.2g}); third fragment below 1.5x the size threshold in "
                     f"{int(r['third_below_1.5x_threshold'])} of {int(r['third_sizes_known'])}.")
        if "detector" in frag:
            by = frag.set_index("detector")
            moments = [(n, t) for n, t in (("confirm_10", "10 tau"), ("main", "20 tau"), ("confirm_40", "40 tau"))
                       if n in by.index]
            if len(moments) > 1:
                lines.append("- Three or more fragments by when they are counted after the split (the paper's rows only): " + ", ".join(
                    f"{t}: {int(by.loc[n, 'three_or_more'])}/{int(by.loc[n, 'broke'])} (Fisher p = "
                    f"{by.loc[n, 'fisher_p']:.2g})" for n, t in moments) + ".")
    orient = extra.get("orientation")
    if orient is not None and not orient.empty and (orient["source"] == "simulation").any():
        sim = orient[orient["source"] == "simulation"]
        exp = orient[orient["source"] == "experiment"].iloc[0]
        near = sim[sim["h_over_d"] == exp["h_over_d"]]
        text = ("- Fragments' centre line within 30 deg of the wall (random: 1/3): "
                + ", ".join(f"{r['h_over_d']}: {int(r['along_wall'])}/{int(r['drops'])}" for _, r in sim.iterrows()))
        if len(near):  # the experiments only beside a simulated row at their distance
            text += (f"; experiments at h/D = {exp['h_over_d']}: {int(exp['along_wall'])}/{int(exp['drops'])} "
                     f"against {int(near.iloc[0]['along_wall'])}/{int(near.iloc[0]['drops'])} simulated")
        lines.append(text + ".")
    lines += _listed(extra.get("orientation_trends"), "Orientation against the wall distance (Spearman, wall drops): ",
                     lambda r: f"with {r['against']}: rho {r['spearman_rho']:+.2f} (p = {r['p']:.2g})")
    lines += _listed(extra.get("migration"), "Body centroid's distance from the wall at T (mean, in D; start in "
                     "brackets): ", lambda r: f"{r['h_at_T']:.2f} ({r['h_over_d']})")
    lines += _listed(extra.get("censoring"), "T beside the censoring (`censoring.csv`; Kaplan-Meier median [95 %], "
                     "restricted mean up to T_k, broken by T_k with failure competing): ",
                     lambda r: f"{r['h_over_d']}: {km_interval(r['km_median_T'], r['km_median_T_lo'], r['km_median_T_hi'])}, "
                     f"{r['rmst_T_k']:.0f} ± {r['rmst_T_k_err']:.0f}, "
                     f"{100 * r['broke_by_T_k_aalen_johansen']:.0f} %", sep="; ")
    lines += _listed(extra.get("migration_all"), "All particles' centroid at T beside the body's, for the drops that "
                     "stored positions (`migration_all.csv`; share of the body's drift due to which particles count "
                     "as body): ", lambda r: f"{r['h_over_d']}: {r['all_h_at_T']:.2f} vs {r['body_h_at_T']:.2f} "
                     f"({100 * r['share_of_body_drift_from_selection']:.0f} %, {int(r['drops'])} drops)")
    lines += _listed(extra.get("block_spread"), "Blocks of 30 drops (the paper's size), SD of the block means "
                     "against their median SEM, L | ln T, per h/D (permutation p of the SD, `block_spread.csv`): ",
                     lambda r: f"{r['h_over_d']} {r['length_block_sd']:.1f}/{r['length_block_sem_median']:.1f}"
                               + _perm(r, "length") + f" | {r['ln_time_block_sd']:.3f}/"
                               f"{r['ln_time_block_sem_median']:.3f}" + _perm(r, "ln_time"))
    among = extra.get("paper_among_blocks")
    if among is not None and len(among) > 1 and str(among.iloc[-1]["h_over_d"]).startswith("z"):
        rows, z = among.iloc[:-1], among.iloc[-1]
        lines.append("- The paper's rows among our blocks of 30 (`paper_among_blocks.csv`), blocks below the paper's "
                     "T | L per h/D: " + ", ".join(f"{r['h_over_d']} {int(r['blocks_below_paper_time'])}/"
                                                 f"{int(r['blocks'])} | {int(r['blocks_below_paper_length'])}"
                                                 for _, r in rows.iterrows())
                     + f"; z of the total against a uniform rank: T {z['blocks_below_paper_time']:+.2f}, "
                       f"L {z['blocks_below_paper_length']:+.2f}.")
    ind = extra.get("row_independence")
    if ind is not None and len(ind):
        lines.append(f"- The same starting cloud at neighbouring h/D (`row_independence.csv`): Spearman rho of T "
                     f"between {ind['spearman_rho'].min():+.2f} and {ind['spearman_rho'].max():+.2f} over "
                     f"{len(ind)} pairs of rows, {int((ind['p'] < 0.05).sum())} with p < 0.05.")
    claims = extra.get("claims")
    if claims is not None and not claims.empty:
        cols = [c for c in ("claim", "verdict", "value", "p_holm", "test") if c in claims]
        lines += ["", "The paper's claims, one by one (`claims.csv`; each test at the 5 % level, 'cannot tell' where "
                  "it has no power; p_holm: its deciding p adjusted by Holm's rule over the whole table, and a "
                  "rejection the family-wise rule does not keep is marked in its verdict):", "",
                  markdown_table(claims[cols]).rstrip("\n")]
    shown = t4[["h_over_d", "n_broke", "length", "length_err", "length_paper", "length_diff_sigma",
                "time", "time_err", "time_paper", "time_diff_sigma", "h_at_T"]]
    if caveat:
        shown = shown.rename(columns={c: c + caveat for c in shown.columns if c.endswith("sigma")})
    lines += ["", markdown_table(shown, ".3g")]
    return "\n".join(lines)


def update_readme(readme: Path, block: str, begin: str, end: str) -> None:
    """Replace what lies between the begin and end markers of the README with block."""
    text = Path(readme).read_text()
    if begin not in text or end not in text:
        raise InputError(f"{readme} has no generated block ({begin} ... {end})")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    Path(readme).write_text(head + begin + "\n" + block + "\n" + end + tail)
