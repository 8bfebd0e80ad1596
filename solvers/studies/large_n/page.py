"""The particle-number study's page: its figures (each statistic against N; survival by N) and its README
block, from the tables n_dependence.py computes."""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from ...report.comparison import EXPERIMENT as ALONG_WALL_EXPERIMENT
from ...report.figures import _plt, save_figure, survival_axes, survival_curve
from ...report.markdown import h_key, km_interval, markdown_table
from ...report.experiments import experiments
from . import n_dependence as nd
from ...paths import committed
from .cells import LARGE_N_H, SIZES
from .n_dependence import EXPERIMENT_T_READING, dip_sentence, lab_frame
from ...report.statistics import survival_frame


def figure(table: pd.DataFrame, out_dir, command: str, lab: pd.DataFrame | None = None) -> None:
    """Each statistic against N, one line per h/D; L and T on log-log axes with the experiments beside.  The
    length is drawn in the laboratory frame, the experiments' (V0 T added with V0 of model I at each N,
    model II's hollow beside it), so that points and bands are in one frame."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    exp = experiments().set_index("h_over_d")
    lab = lab_frame(table) if lab is None else lab
    table = table.merge(lab[["n_particles", "h_over_d", "L_lab_I", "L_lab_I_err", "L_lab_II", "L_lab_II_err"]],
                        on=["n_particles", "h_over_d"], how="left")
    panels = (("time", "T / tau", True), ("L_lab_I", "L / D, laboratory frame", True),
              ("retained_fraction", "fraction kept in the body at T", False),
              ("three_or_more", "rate of >= 3 fragments", False), ("along_wall", "centre line along the wall", False),
              ("h_at_T", "distance from the wall at T / D", False))
    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    for ax, (q, label, loglog) in zip(axes.ravel(), panels):
        for k, (h, g) in enumerate(table.groupby("h_over_d", sort=False)):
            if g[q].notna().any():
                exact = f"{q}_lo" in g  # a rate: its exact binomial interval, not a normal error
                err = ([g[q] - g[f"{q}_lo"], g[f"{q}_hi"] - g[q]] if exact else g[f"{q}_err"])
                ax.errorbar(g["n_particles"], g[q], err, fmt="o-", capsize=3, color=f"C{k}",
                            label=f"model, h/D = {h}" + (" (mean of broken)" if q == "time" else "")
                            + (" (exact 95 %)" if exact else "") + (", V0 of model I" if q == "L_lab_I" else ""))
            if q == "L_lab_I" and g["L_lab_II"].notna().any():
                ax.errorbar(g["n_particles"] * 1.03, g["L_lab_II"], g["L_lab_II_err"], fmt="o", mfc="none",
                            capsize=3, color=f"C{k}", label=f"model, h/D = {h}, V0 of model II")
            if q == "time" and g["km_median_time"].notna().any():  # censoring-free, beside the biased mean
                lo, hi = g["km_median_time_lo"], g["km_median_time_hi"]
                ax.errorbar(g["n_particles"] * 1.03, g["km_median_time"],
                            [g["km_median_time"] - lo, (hi - g["km_median_time"]).fillna(0.0)],
                            fmt="s--", capsize=3, color=f"C{k}", mfc="none",
                            label=f"model, h/D = {h} (Kaplan-Meier median, 95 %)")
            if q in ("time", "L_lab_I") and h in exp.index:
                e = exp.loc[h]
                v, err = (e["T_over_tau"], e["T_over_tau_err"]) if q == "time" else (e["L_over_D"], e["L_over_D_err"])
                ax.axhspan(v - err, v + err, color=f"C{k}", alpha=0.15, label=f"experiment, h = {e['h_mm']:g} mm")
            if q == "along_wall" and h == h_key(ALONG_WALL_EXPERIMENT["h_over_d"]):
                k_e, n_e = ALONG_WALL_EXPERIMENT["along_wall"], ALONG_WALL_EXPERIMENT["drops"]
                ci = stats.binomtest(k_e, n_e).proportion_ci(0.95, method="exact")
                ax.axhspan(ci.low, ci.high, color=f"C{k}", alpha=0.15,
                           label=f"experiments, h = 2 mm: {k_e} of {n_e} (exact 95 %)")
        ax.set_xscale("log")
        sizes = sorted(table["n_particles"].unique())  # ticks at the sizes run, not the log axis's crowded minors
        ax.set_xticks(sizes, [f"{n:g}" for n in sizes])
        ax.minorticks_off()
        if loglog:
            ax.set_yscale("log")
        ax.set_xlabel("N")
        ax.set_ylabel(label)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.suptitle("The drop's statistics against the particle number N: means with standard errors, rates with exact 95 % "
                 "intervals, the length in the laboratory frame", fontsize=10)
    save_figure(plt, fig, out_dir, "n_dependence.png", command)


README_MARKERS = ("<!-- large-n:begin (written by python -m solvers study large-n report --readme docs/large_n.md) -->",
                  "<!-- large-n:end -->")


def readme_block(table: pd.DataFrame, laws: pd.DataFrame, lab: pd.DataFrame, meet: pd.DataFrame, held: str,
                 dip: pd.DataFrame | None = None) -> str:
    """The README's generated block on the N dependence: what is held, one row per N and h/D, the exponents, and
    the laboratory frame beside the experiments.  Every number comes from the tables written beside it."""
    def pm(v, e, fmt=".3g"):
        return "" if not np.isfinite(v) else (f"{v:{fmt}} ± {e:.2g}" if np.isfinite(e) else f"{v:{fmt}}")

    def interval(r):
        v, lo, hi = r["km_median_time"], r["km_median_time_lo"], r["km_median_time_hi"]
        if not np.isfinite(v):
            return "(over half censored)"
        return km_interval(v, lo, hi)

    def rate(r, name):
        if not r[f"{name}_of"]:
            return ""
        return (f"{r[name]:.2f} [{r[f'{name}_lo']:.2f}, {r[f'{name}_hi']:.2f}] ({int(r[f'{name}_count'])} of "
                f"{int(r[f'{name}_of'])})")

    rows = pd.DataFrame({
        "N": table["n_particles"], "h/D": table["h_over_d"], "drops": table["drops"],
        "censored by T_k": table["censored"],
        "median T/τ (Kaplan–Meier, 95 %)": [interval(r) for _, r in table.iterrows()],
        "quartiles of T/τ (Kaplan–Meier)": [f"{r['km_q25_time']:.0f} … {r['km_q75_time']:.0f}"
                                            if np.isfinite(r["km_q75_time"]) else f"{r['km_q25_time']:.0f} … (censored)"
                                            for _, r in table.iterrows()],
        "log-rank p against the smallest N": table["logrank_p_vs_smallest_n"],
        "mean T/τ (broken)": [pm(r["time"], r["time_err"], ".0f") for _, r in table.iterrows()],
        "(L − V0 T)/D (broken)": [pm(r["length"], r["length_err"], ".0f") for _, r in table.iterrows()],
        "fraction kept": [pm(r["retained_fraction"], r["retained_fraction_err"], ".2f") for _, r in table.iterrows()],
        "≥ 3 fragments": [rate(r, "three_or_more") for _, r in table.iterrows()],
        "along the wall": [rate(r, "along_wall") for _, r in table.iterrows()],
        "h at T / D": [pm(r["h_at_T"], r["h_at_T_err"], ".2f") for _, r in table.iterrows()],
        "split − T (median)": table["split_after_T_median"],
        "nfev per τ": table["nfev_per_tau_median"]})
    lines = [f"Held: {held}. `results/large_n/n_dependence.md` has every column with its error.", "",
             markdown_table(rows).rstrip("\n"), ""]
    for _, r in laws.iterrows():
        if np.isfinite(r["exponent"]):
            err = f" ± {r['exponent_err']:.2g}" if np.isfinite(r["exponent_err"]) else ""
            err += (f", χ² {r['chi2']:.1f} / {int(r['dof'])} (p {r['chi2_p']:.2g})" if np.isfinite(r["chi2"])
                    else ", no test of the form")
            what = {"km_median_time": "the median T (censoring-free)", "time": "mean T (broken)",
                    "length": "mean (L − V0 T)/D (broken)", "lost_fraction": "the fraction lost to the tail"}[
                r["quantity"]]
            lines.append(f"- Power law of {what} at h/D = "
                         f"{r['h_over_d']}: exponent {r['exponent']:.3f}{err}, from {int(r['points'])} sizes.")
    exp = experiments().set_index("h_over_d")
    for h, e in exp.iterrows():
        at = lab[lab["h_over_d"] == h]
        if at.empty:
            continue
        lines.append(f"- The experiment at h = {e['h_mm']:g} mm (model h/D = {h}): L/D = {e['L_over_D']:.0f} ± "
                     f"{e['L_over_D_err']:.0f}, T/τ = {e['T_over_tau']:.0f} ± {e['T_over_tau_err']:.0f}. The model's "
                     "laboratory-frame L/D with V0 at each N from model I … model II (V0 T/D = 5/(12 N d/D) T/τ), then "
                     "its T/τ under both readings of the experiments' average, each minus the experiment in combined errors: "
                     + "; ".join(f"N = {int(r['n_particles'])} (V0 T/D = {100 * r['v0_I']:.2g} … "
                                 f"{100 * r['v0_II']:.2g} % of T/τ): {r['L_lab_I']:.0f} … {r['L_lab_II']:.0f} "
                                 f"({r['L_lab_I_minus_experiment_sigma']:+.1f} … "
                                 f"{r['L_lab_II_minus_experiment_sigma']:+.1f} σ), T {r['time_geometric']:.0f} "
                                 f"as exp(mean ln T) ({r['T_geometric_minus_experiment_sigma']:+.1f} σ), "
                                 f"{r['time']:.0f} as the arithmetic mean ({r['T_minus_experiment_sigma']:+.1f} σ)"
                                 for _, r in at.iterrows()) + ". The paper's text says the experiments' T, too, "
                     f"is exp(mean ln T) (the {EXPERIMENT_T_READING} reading; `EXPERIMENT_T_READING` in "
                     "`solvers/studies/large_n/n_dependence.py`).")
    for _, r in meet.iterrows():
        where = ("" if not np.isfinite(r["n_star"]) else
                 f"; the power law equals it at N ≈ {r['n_star']:.3g} (one σ: {r['n_star_lo']:.3g} … "
                 f"{r['n_star_hi']:.3g})")
        passes = ("does not pass it between the sizes run" if r["passes_between_sizes"] == "none"
                  else f"passes it between N = {r['passes_between_sizes']}")
        lines.append(f"- The model's {r['quantity']} against the experiment at h = {r['h_mm']:g} mm "
                     f"({r['experiment']:.0f}): {passes} (model minus experiment in model SEMs, by N: "
                     f"{r['model_minus_experiment_in_model_sem']}); power-law exponent {r['exponent']:.3f} ± "
                     f"{r['exponent_err']:.2g}: {r['reading']}{where}.")
    sizes = sorted(set(table["n_particles"]))
    if dip is not None and len(dip) and len(sizes) > 1:
        rho = dip[dip["clock"] == "T"].set_index(["n_particles", "h_over_d"])["rho_T_retained"]
        lines.append(f"- Where T moves from N = {sizes[0]} to {sizes[1]}, by the Kaplan–Meier times by which 10, 25, "
                     f"50 and 75 % have broken (`results/large_n/t_quantiles_by_n.csv`, 95 % intervals; 'later' and "
                     f"'earlier' where the intervals separate): {dip_sentence(dip, sizes[0], sizes[1])}. Spearman ρ "
                     "of T with the fraction kept at T, over broken drops: "
                     + "; ".join(f"N = {n}: " + ", ".join(f"{rho[(n, h)]:+.2f} (h/D {h})" for h in
                                                         dip.loc[dip["n_particles"] == n, "h_over_d"].unique())
                                 for n in sizes) + ".")
    return "\n".join(lines)


def survival_by_n(frames: dict[int, pd.DataFrame], out_dir, command: str) -> None:
    """Kaplan-Meier survival of the drops against t, one curve per N, one panel per h/D
    (survival_by_n.png): the censoring at T_k and the shift of T with N in one picture."""
    plt = _plt()
    sfs = {n: survival_frame(df) for n, df in sorted(frames.items())}
    hs = sorted({h for sf in sfs.values() for h in sf["h_over_d"]}, reverse=True)
    fig, axes = plt.subplots(1, len(hs), figsize=(6.5 * len(hs), 4.5), squeeze=False)
    for ax, h in zip(axes[0], hs):
        for k, (n, sf) in enumerate(sfs.items()):
            g = sf[sf["h_over_d"] == h]
            if not g.empty:
                survival_curve(ax, g, f"C{k}", f"N = {n} ({len(g)} drops, {int((~g['event']).sum())} censored)")
        survival_axes(ax)
        ax.set_title(f"h/D = {h_key(h)}", fontsize=9)
        ax.legend(fontsize=7)
    save_figure(plt, fig, out_dir, "survival_by_n.png", command)


# The page's word rules (page.md), declared with the template before it was first rendered on the data
Z_DETECT = 2.0  # a change between sizes is "detectable" where |z| reaches this (the block's own z)
ALPHA = 0.05  # a power law is rejected, and a correlation detected, where the p value is below this
VARIANT_TRENDS = "results/large_n_variants/variant_trends.csv"  # the sizes rerun with the detector variants
TOLERANCE_SHIFT = "results/large_n_rtol1e-4/tolerance_shift.csv"  # N = 2800 at rtol 1e-4 against 1e-3


def _direction(z: float, up: str = "rises", down: str = "falls") -> str:
    if not np.isfinite(z):
        return "is not measured"
    return (up if z > 0 else down) if abs(z) >= Z_DETECT else "moves not detectably"


def page_context(table: pd.DataFrame, laws: pd.DataFrame, lab: pd.DataFrame, dip: pd.DataFrame) -> dict:
    """The fields of the page's prose: every number from the tables the report computed in the same call, or
    from the committed tables of the studies it cites (VARIANT_TRENDS, TOLERANCE_SHIFT), read here."""
    sizes = sorted(int(n) for n in table["n_particles"].unique())
    g = (lambda v: f"{v:g}")
    hs = [h_key(h) for h in LARGE_N_H]
    t = table.set_index(["n_particles", "h_over_d"])
    small = sizes[0]
    censored = {h: (int(t.loc[(small, h), "censored"]), int(t.loc[(small, h), "drops"]))
                for h in table["h_over_d"].unique() if (small, h) in t.index}
    v0 = {int(r["n_particles"]): (100 * r["v0_I"], 100 * r["v0_II"]) for _, r in
          lab.drop_duplicates("n_particles").iterrows()}
    rho = {(int(r["n_particles"]), r["h_over_d"]): (r["rho_T_retained"], r["rho_T_retained_p"])
           for _, r in dip[dip["clock"] == "T"].iterrows()}
    law_words = [{"what": {"km_median_time": "the median T", "time": "mean T (broken)", "length": "mean length",
                           "lost_fraction": "the fraction lost to the tail"}[r["quantity"]],
                  "h": r["h_over_d"], "on": bool(np.isfinite(r["chi2_p"]) and r["chi2_p"] >= ALPHA),
                  "p": r["chi2_p"], "points": int(r["points"])} for _, r in laws.iterrows()]
    steps = []
    vt_path = committed(VARIANT_TRENDS)
    if vt_path.exists():
        vt = pd.read_csv(vt_path)
        for (a, b), s in vt.groupby(["from_n", "to_n"], sort=True):
            main = s[s["variant"] == nd.MAIN_DETECTOR]
            other = s[s["variant"] != nd.MAIN_DETECTOR]
            row = {"from": int(a), "to": int(b), "rows": []}
            for q, label in (("ln_time_change_z", "mean ln T (broken)"), ("length_change_z", "mean length (broken)")):
                word_main = {m["h_over_d"]: _direction(m[q]) for _, m in main.iterrows()}
                against = [f"{r['variant']} at h/D {r['h_over_d']} ({_direction(r[q])}, z {r[q]:+.1f})"
                           for _, r in other.iterrows() if _direction(r[q]) != word_main.get(r["h_over_d"])]
                row["rows"].append({
                    "what": label,
                    "main": [{"h": m["h_over_d"], "z": m[q], "word": _direction(m[q])} for _, m in main.iterrows()],
                    "keeps_sign": not against, "against": against})
            unreached = other[other["km_median_from"].isna()]["variant"].unique().tolist()
            row["unreached"] = unreached
            steps.append(row)
    tol = []
    tol_path = committed(TOLERANCE_SHIFT)
    if tol_path.exists():
        for _, r in pd.read_csv(tol_path).iterrows():
            tol.append({"n": int(r["n_particles"]), "h": r["h_over_d"], "seeds": int(r["seeds"]),
                        "equivalent_LT": bool(r["L_equivalent"] and r["T_equivalent"]),
                        "failures_shown": bool(r["failures_within_margin"]), "logrank_p": r["logrank_p"],
                        "failed": int(r["failed"]), "failed_reference": int(r["failed_reference"]),
                        "nfev": r["nfev_median"], "nfev_reference": r["nfev_median_reference"]})
    lag = {int(n): (g["split_after_T_median"].min(), g["split_after_T_median"].max())
           for n, g in table.groupby("n_particles")}
    lr = {h: t.loc[(sizes[1], h), "logrank_p_vs_smallest_n"] for h in table["h_over_d"].unique()
          if len(sizes) > 1 and (sizes[1], h) in t.index}
    lab_rows = [{"n": int(r["n_particles"]), "h": r["h_over_d"], "L_I": r["L_lab_I_minus_experiment_sigma"],
                 "L_II": r["L_lab_II_minus_experiment_sigma"], "T_geo": r["T_geometric_minus_experiment_sigma"],
                 "T_ari": r["T_minus_experiment_sigma"]} for _, r in lab.iterrows()
                if np.isfinite(r["L_experiment"])]
    return {"sizes": sizes, "planned": [{"n": s.n_particles, "seeds": s.seeds} for s in SIZES], "hs": hs,
            "snapshot_seeds": SIZES[0].snapshot_seeds, "small": small, "censored": censored, "v0": v0,
            "rho": rho, "alpha": g(ALPHA), "z_detect": g(Z_DETECT), "laws": law_words, "steps": steps,
            "tolerance": tol, "lag": lag, "logrank_second": lr, "lab": lab_rows,
            "dip_first": nd.dip_sentence(dip, sizes[0], sizes[1]) if len(sizes) > 1 else "",
            "dip_second": nd.dip_sentence(dip, sizes[1], sizes[2]) if len(sizes) > 2 else "",
            "reading": EXPERIMENT_T_READING, "along_wall": ALONG_WALL_EXPERIMENT,
            "largest_drops": {h: int(t.loc[(sizes[-1], h), "drops"]) for h in table["h_over_d"].unique()
                              if (sizes[-1], h) in t.index}}


def answer(meet: pd.DataFrame) -> str:
    """The study's answer in one sentence (meets_experiments.csv as the report computes it): the README's line
    (docs_pages.study_answers) and the top of the page, decided once, here."""
    return ("between which sizes the model passes the experiments (`meets_experiments.csv`): " + "; ".join(
        f"{r['quantity']} at h/D {r['h_over_d']}: {r['passes_between_sizes']}" for _, r in meet.iterrows()) + ".")
