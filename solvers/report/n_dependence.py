"""What the particle number N does to a drop's statistics (issue 14), beside the experiments.

Each function takes {N: frame} (Store.frame() rows, h_over_d as float) and
returns a DataFrame.  Per N and h/D: the break-up time T/tau and ln T, the
length (L - V0 T)/D, the fraction of particles the body keeps at T, the rate of
three or more fragments, the fraction of centre lines along the wall, and the
body's distance from the wall at T, each with its standard error; and the
median evaluations per tau, the integrator's effort.  Drops not
broken by T_k are counted (`censored`): the means of T and L are over broken
drops only, so where T_k censors many (a fifth of the drops at N = 700) they
are biased low.  Censoring does not bias the Kaplan-Meier median of T (with its
95 % interval) or the log-rank test of each N's break-up times against the
smallest N's at the same h/D, which the table gives beside the means.

Power laws q = a N^b are fitted to T (its median and its mean) and L against
N by weighted least squares on ln q (weights from the SEMs), with the
exponent's standard error; `where_model_meets_experiments` asks each power law
at which N it reaches the experiment.

The experiments (paper, Table II) are in the laboratory frame: L/D = L_mm/D_mm
and T/tau = T_s (1/tau).  The model's length is relative to the frame moving
with V0, so its laboratory length is (L - V0 T)/D + V0 T/D.  V0 = F / (6 pi eta a) depends on the particle
radius, and so on N: by the paper's own formula V0 / upsilon = 5 / (6 N d/D), so in D/tau (tau = D / (2
upsilon)) V0 T/D = [5 / (12 N d/D)] T/tau (mobility.v0_in_d_per_tau), with d from model I (N (d/D)^3 =
0.1: the fraction falls as N^(-2/3)) or model II (d = 25 um in D = 1.13 mm: as 1/N).  `lab_frame` gives
the model's L/D under both at each N.  (An earlier version took V0 T/D as 1-3 % of T/tau at every N,
the paper's N = 700 figures, which overstated the laboratory length at larger N.)
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from . import paper
from .comparison import ALONG_WALL_DEG, broken
from .comparison import EXPERIMENT as ALONG_WALL_EXPERIMENT
from .figures import _plt, save_figure, survival_axes, survival_curve
from .markdown import h_key, km_interval, markdown_table
from .statistics import km_quantile, km_times, lifetimes, survival_frame
from ..mobility import radius_for, v0_in_d_per_tau
from .equivalence import equivalence_columns
from .ladder import paired
from .tables import variant_frames

LAB_SIZES = ("I", "II")  # the paper's radius rules, each giving V0 at N
# How the experiments' Table II averages T.  The paper's text (Sec. IV, after its Fig. of the T statistics):
# "the average destabilization time is evaluated as the exponential function of the mean ln(T/tau)
# throughout this paper (both in the numerical simulations and the experiments)"; its appendix writes the
# experiments' mean as the arithmetic (1/n) sum chi_i.  Both readings are compared; the text names the geometric.
EXPERIMENT_T_READING = "geometric"


def v0_fraction(size: str, n: int) -> float:
    """V0 T/D over T/tau, i.e. V0 in D/tau, at N under the paper's radius rule `size`."""
    return v0_in_d_per_tau(radius_for(size, n), n)
EXPERIMENT_MM = {1.77: 2, math.inf: 100}  # h/D of the model row -> the experiment's h in mm (100 mm: far)


def _mean_sem(x) -> tuple[float, float]:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return float("nan"), float("nan")
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else float("nan")


def _fraction(k: int, n: int) -> tuple[float, float]:
    return (k / n, math.sqrt(k * (n - k) / n) / n) if n else (float("nan"), float("nan"))


def n_table(frames: dict[int, pd.DataFrame]) -> pd.DataFrame:
    rows = []
    base_n = min(frames) if frames else None
    for n_particles, df in sorted(frames.items()):
        for h, g in sorted(df.groupby("h_over_d"), key=lambda kv: -kv[0]):
            ok = g[g["status"] >= 0]
            b = broken(g)
            row = {"n_particles": int(n_particles), "h_over_d": h_key(h), "drops": len(g),
                   "failed": int((g["status"] < 0).sum()), "broke": len(b), "censored": len(ok) - len(b)}
            for name, values in (("time", b["time"]), ("ln_time", np.log(b["time"].astype(float))),
                                 ("length", b["length"]),
                                 ("retained_fraction", b["retained"].astype(float) / n_particles),
                                 ("h_at_T", b["z_at_time"] if "z_at_time" in b and math.isfinite(h) else [])):
                row[name], row[f"{name}_err"] = _mean_sem(values)
            # the laboratory length's error per drop, L + f T drop by drop: L and T of one drop are
            # correlated, so the errors of the two means do not add in quadrature (the finite-size block's SE)
            for size in LAB_SIZES:
                f = v0_fraction(size, int(n_particles))
                _, row[f"L_lab_{size}_err_per_drop"] = _mean_sem(b["length"].astype(float) + f * b["time"].astype(float))
            frags = b["n_fragments"].astype(int).to_numpy()
            # the detector's two clocks: if the bending onset T moved with N while the split did not, the
            # bending criterion (not the dynamics) would be what N changes
            lag = (b["split_time"].astype(float) - b["time"].astype(float)) if "split_time" in b else pd.Series([])
            row["split_after_T_median"] = float(lag.median()) if len(lag) else float("nan")
            life = lifetimes(g)
            # the median and the spread of T without the censoring's bias
            km = km_times(life)
            row["km_median_time"], row["km_median_time_lo"], row["km_median_time_hi"] = (
                km["median"], km["median_lo"], km["median_hi"])
            # a standard error read off the 95 % interval, for the power-law weights
            row["km_median_time_err"] = (km["median_hi"] - km["median_lo"]) / (2 * 1.96)
            row["km_q25_time"], row["km_q75_time"] = km["q25"], km["q75"]
            base = frames[base_n]
            base = base[base["h_over_d"] == h]
            row["logrank_p_vs_smallest_n"] = (float(stats.logrank(life, lifetimes(base)).pvalue)
                                              if n_particles != base_n and len(base) else float("nan"))
            # rates with their counts: at 0 of 10 the binomial standard error is 0, which says nothing
            ang = b["orientation_deg"].astype(float).to_numpy() if math.isfinite(h) else np.empty(0)
            for name, k, of in (("three_or_more", int((frags >= 3).sum()), len(frags)),
                                ("along_wall", int((ang <= ALONG_WALL_DEG).sum()), len(ang))):
                row[name], row[f"{name}_err"] = _fraction(k, of)
                # the exact (Clopper-Pearson) 95 % interval: at 0 of 10 the normal error says nothing
                ci = stats.binomtest(k, of).proportion_ci(0.95, method="exact") if of else None
                row[f"{name}_lo"], row[f"{name}_hi"] = (ci.low, ci.high) if ci else (float("nan"), float("nan"))
                row[f"{name}_count"], row[f"{name}_of"] = k, of
            # the integrator's effort: evaluations per tau (do the steps shrink as N grows?)
            per_tau = pd.to_numeric(ok["nfev"], errors="coerce") / ok["t_final"].astype(float)
            row["nfev_per_tau_median"] = float(per_tau.median()) if len(per_tau) else float("nan")
            rows.append(row)
    return pd.DataFrame(rows)


DIP_FRACTIONS = (0.1, 0.25, 0.5, 0.75)  # the fractions broken whose times the dip table compares across N
DIP_CLOCKS = {"T": "time", "split": "split_time"}  # the bending onset, and the split, which no bending rule sets


def dip_table(frames: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """Where in the distribution of T the change with N sits: per N, h/D and clock (T, and the split, which
    the bending criterion does not touch), the Kaplan-Meier time by which 10, 25, 50 and 75 % of the drops
    have broken, with 95 % intervals.  Censoring at T_k does not bias these (a quantile below the censored
    fraction's level is read from drops that all broke before T_k).  Beside them, over broken drops, the
    Spearman correlation of T with the fraction of particles the body keeps at T: a slow drop that has shed
    more of itself would show it negative."""
    rows = []
    for n_particles, df in sorted(frames.items()):
        for h, g in sorted(df.groupby("h_over_d"), key=lambda kv: -kv[0]):
            b = broken(g)
            rho = (stats.spearmanr(b["time"].astype(float), b["retained"].astype(float))
                   if len(b) > 2 and b["retained"].nunique() > 1 and b["time"].nunique() > 1 else None)
            for clock, column in DIP_CLOCKS.items():
                if column not in g:
                    continue
                life = lifetimes(g, column)
                row = {"n_particles": int(n_particles), "h_over_d": h_key(h), "clock": clock, "drops": len(g),
                       "censored": int(life.num_censored())}
                for f in DIP_FRACTIONS:
                    q = km_quantile(life, f)
                    tag = f"t{int(round(100 * f))}"
                    row[tag], row[f"{tag}_lo"], row[f"{tag}_hi"] = q["time"], q["lo"], q["hi"]
                row["rho_T_retained"] = float(rho.statistic) if rho is not None else float("nan")
                row["rho_T_retained_p"] = float(rho.pvalue) if rho is not None else float("nan")
                rows.append(row)
    return pd.DataFrame(rows)


def dip_sentence(dip: pd.DataFrame, small: int, large: int) -> str:
    """What the dip table says about the step from N = small to N = large, in its own numbers: for each h/D
    and clock, the times by which 10 ... 75 % have broken at both sizes, and whether each interval pair
    separates (up, down, or overlapping)."""
    parts = []
    for (h, clock), g in dip.groupby(["h_over_d", "clock"], sort=False):
        a, b = g[g["n_particles"] == small], g[g["n_particles"] == large]
        if a.empty or b.empty:
            continue
        a, b = a.iloc[0], b.iloc[0]
        steps = []
        for f in DIP_FRACTIONS:
            tag = f"t{int(round(100 * f))}"
            if not (np.isfinite(a[tag]) and np.isfinite(b[tag])):
                continue
            up = np.isfinite(a[f"{tag}_hi"]) and b[f"{tag}_lo"] > a[f"{tag}_hi"]
            down = np.isfinite(b[f"{tag}_hi"]) and b[f"{tag}_hi"] < a[f"{tag}_lo"]
            word = "later" if up else "earlier" if down else "intervals overlap"
            steps.append(f"{100 * f:g} % by {a[tag]:.0f} → {b[tag]:.0f} ({word})")
        parts.append(f"h/D = {h}, {clock}: " + ", ".join(steps))
    return "; ".join(parts)


def tolerance_shift(cell: dict[int, pd.DataFrame], reference: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """A tolerance against the paper's at large N (issue 31): per N and h/D, the cell's shifts of mean
    (L - V0 T)/D and of the geometric-mean T from the reference on the seeds both hold, with 90 % intervals
    and the two one-sided tests against the margins declared in equivalence.py; the failures; the log-rank
    p; and the per-seed correlation (the seeds start from the same clouds)."""
    rows = []
    for n_particles, c_all in sorted(cell.items()):
        if n_particles not in reference:
            continue
        r_all = reference[n_particles]
        for h, c in sorted(c_all.groupby("h_over_d"), key=lambda kv: -kv[0]):
            r = r_all[(r_all["h_over_d"] == h) & r_all["seed"].isin(c["seed"])]
            if r.empty:
                continue
            b, rb = broken(c), broken(r)
            eq = equivalence_columns(b["length"].to_numpy(float), rb["length"].to_numpy(float),
                                     b["time"].to_numpy(float), rb["time"].to_numpy(float),
                                     int((c["status"] < 0).sum()), len(c), int((r["status"] < 0).sum()), len(r))
            pr = paired(c, r)
            rows.append({"n_particles": int(n_particles), "h_over_d": h_key(h), "seeds": len(c),
                         "failed": int((c["status"] < 0).sum()), "failed_reference": int((r["status"] < 0).sum()),
                         **{k: eq[k] for k in ("L_shift", "L_lo90", "L_hi90", "T_shift", "T_lo90", "T_hi90",
                                               "L_equivalent", "T_equivalent", "failures_within_margin",
                                               "equivalent")},
                         "logrank_p": float(stats.logrank(lifetimes(c), lifetimes(r)).pvalue),
                         "rho_L": pr["rho_L"], "rho_lnT": pr["rho_lnT"],
                         "nfev_median": float(pd.to_numeric(c["nfev"], errors="coerce").median()),
                         "nfev_median_reference": float(pd.to_numeric(r["nfev"], errors="coerce").median())})
    return pd.DataFrame(rows)


RERUN_FIELDS = ("broke", "time", "length", "n_fragments", "retained", "orientation_deg", "split_time",
                "confirm_time", "z_at_time")  # the main detector's outcome, which a rerun must leave as stored


def rerun_matches(rerun: dict[int, pd.DataFrame], stored: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """Per N: of the drops a rerun (with the variants) shares with the stored run by (h/D, seed), how many
    have the main detector's outcome identical in every field, and which differ."""
    rows = []
    for n_particles, a in sorted(rerun.items()):
        if n_particles not in stored:
            continue
        b = stored[n_particles].set_index(["h_over_d", "seed"])
        a = a.set_index(["h_over_d", "seed"])
        common = a.index.intersection(b.index)
        fields = [f for f in RERUN_FIELDS if f in a and f in b]
        differ = [k for k in common
                  if any(not (a.at[k, f] == b.at[k, f] or (pd.isna(a.at[k, f]) and pd.isna(b.at[k, f])))
                         for f in fields)]
        rows.append({"n_particles": int(n_particles), "shared_drops": len(common),
                     "identical": len(common) - len(differ),
                     "differing": ", ".join(f"h/D {h_key(h)} seed {int(sd)}" for h, sd in differ)})
    return pd.DataFrame(rows)


MAIN_DETECTOR = "main"


def variant_trends(frames: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """Does the N dependence survive each detector variant?  Per variant (the main detector as "main"), h/D
    and step between successive sizes: the change of mean ln T and of mean (L - V0 T)/D over broken drops,
    with its standard error (the sizes are independent samples) and z, and the Kaplan-Meier median of T at
    both ends.  A size enters a variant's rows only where its drops ran with the variants (sensitivity)."""
    per_variant: dict[str, dict[int, pd.DataFrame]] = {}
    for n_particles, df in frames.items():
        per_variant.setdefault(MAIN_DETECTOR, {})[n_particles] = df
        for name, v in variant_frames(df).items():
            per_variant.setdefault(name, {})[n_particles] = v
    rows = []
    for name, by_n in per_variant.items():
        if len(by_n) < 2:
            continue
        t = n_table(by_n).set_index(["n_particles", "h_over_d"])
        sizes = sorted(by_n)
        for h in t.index.get_level_values("h_over_d").unique():
            for small, large in zip(sizes, sizes[1:]):
                if (small, h) not in t.index or (large, h) not in t.index:
                    continue
                a, b = t.loc[(small, h)], t.loc[(large, h)]
                row = {"variant": name, "h_over_d": h, "from_n": small, "to_n": large,
                       "broke_from": int(a["broke"]), "broke_to": int(b["broke"])}
                for q in ("ln_time", "length"):
                    d = b[q] - a[q]
                    se = math.hypot(a[f"{q}_err"], b[f"{q}_err"])
                    row[f"{q}_change"], row[f"{q}_change_err"] = d, se
                    row[f"{q}_change_z"] = d / se if se > 0 else float("nan")
                row["km_median_from"], row["km_median_to"] = a["km_median_time"], b["km_median_time"]
                rows.append(row)
    return pd.DataFrame(rows)


def power_law(n, q, q_err) -> dict:
    """Fit q = a N^b by weighted least squares on ln q, weights from the standard errors.

    The errors of ln q are known (the SEMs), so the exponent's error follows from them even with two
    sizes; with three or more it is inflated by sqrt(chi^2/dof) where the points scatter more than
    their errors (a power law that does not fit), never shrunk below what the SEMs give.  Returned
    with it: the fit at the weighted centre of ln N (ln_n_centre, where level and slope are
    uncorrelated) and its error, which is what an extrapolation needs, and chi^2 with its dof.
    A size without a standard error (a single drop) is left out."""
    nan = float("nan")
    n, q, q_err = (np.asarray(v, float) for v in (n, q, q_err))
    keep = np.isfinite(q) & (q > 0) & np.isfinite(n) & np.isfinite(q_err) & (q_err > 0)
    n, q, q_err = n[keep], q[keep], q_err[keep]
    out = {"exponent": nan, "exponent_err": nan, "prefactor": nan, "points": len(n), "chi2": nan, "dof": len(n) - 2,
           "chi2_p": nan,
           "ln_n_centre": nan, "ln_q_centre": nan, "ln_q_centre_err": nan}
    if len(n) < 2:
        return out
    x, y = np.log(n), np.log(q)
    w = (q / q_err) ** 2
    xc = float(w @ x / w.sum())
    slope = float(w @ ((x - xc) * y) / (w @ (x - xc) ** 2))
    level = float(w @ y / w.sum())  # the fit at xc
    var_slope, var_level = 1.0 / float(w @ (x - xc) ** 2), 1.0 / float(w.sum())
    chi2 = float(w @ (y - level - slope * (x - xc)) ** 2)
    dof = len(n) - 2
    scale = max(1.0, chi2 / dof) if dof > 0 else 1.0
    out.update(exponent=slope, exponent_err=math.sqrt(var_slope * scale), prefactor=math.exp(level - slope * xc),
               chi2=chi2 if dof > 0 else nan, chi2_p=float(stats.chi2.sf(chi2, dof)) if dof > 0 else nan,
               ln_n_centre=xc, ln_q_centre=level,
               ln_q_centre_err=math.sqrt(var_level * scale))
    return out


def meets_experiment(law: dict, target: float) -> dict:
    """Where the fitted power law reaches target (extrapolated): N*, and N* at one standard error either
    side (the level's and the slope's errors, uncorrelated at the centre, propagated to ln N*)."""
    nan = float("nan")
    b, xc, yc = law["exponent"], law["ln_n_centre"], law["ln_q_centre"]
    if not (np.isfinite(b) and np.isfinite(yc) and b != 0 and target > 0):
        return {"n_star": nan, "n_star_lo": nan, "n_star_hi": nan}
    ln_n = xc + (math.log(target) - yc) / b
    err = math.sqrt(law["ln_q_centre_err"] ** 2 + ((ln_n - xc) * law["exponent_err"]) ** 2) / abs(b)
    return {"n_star": math.exp(ln_n), "n_star_lo": math.exp(ln_n - err), "n_star_hi": math.exp(ln_n + err)}


def power_laws(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for h, g in table.groupby("h_over_d", sort=False):
        for q in ("km_median_time", "time", "length"):
            rows.append({"h_over_d": h, "quantity": q,
                         **power_law(g["n_particles"], g[q], g[f"{q}_err"])})
        # the particles lost to the tail: a fraction that falls with N, and plausibly as a power of it
        rows.append({"h_over_d": h, "quantity": "lost_fraction",
                     **power_law(g["n_particles"], 1.0 - g["retained_fraction"], g["retained_fraction_err"])})
    return pd.DataFrame(rows)


def experiments() -> pd.DataFrame:
    """The paper's Table II rows at 2 mm and 100 mm converted to L/D and T/tau (laboratory frame)."""
    t2 = paper.table("II")
    rows = []
    for h, mm in EXPERIMENT_MM.items():
        r = t2[t2["h_mm"] == mm].iloc[0]
        rows.append({"h_over_d": h_key(h), "h_mm": mm, "D_mm": float(r["D_mm"]),
                     "L_over_D": float(r["L_mm"] / r["D_mm"]), "L_over_D_err": float(r["L_mm_err"] / r["D_mm"]),
                     "T_over_tau": float(r["T_s"] * r["inv_tau_per_s"]),
                     "T_over_tau_err": float(r["T_s_err"] * r["inv_tau_per_s"])})
    return pd.DataFrame(rows)


def lab_frame(table: pd.DataFrame) -> pd.DataFrame:
    """The model's laboratory-frame L/D, (L - V0 T)/D + f T/tau with f = V0 in D/tau at that N under each
    of the paper's radius rules, beside the experiment at the matching distance, each difference in
    combined errors."""
    exp = experiments().set_index("h_over_d")
    rows = []
    for _, r in table.iterrows():
        row = {"n_particles": r["n_particles"], "h_over_d": r["h_over_d"], "length": r["length"],
               "time": r["time"]}
        e = exp.loc[r["h_over_d"]] if r["h_over_d"] in exp.index else None
        for size in LAB_SIZES:
            f = v0_fraction(size, int(r["n_particles"]))
            lab = r["length"] + f * r["time"]
            lab_err = r.get(f"L_lab_{size}_err_per_drop", math.hypot(r["length_err"], f * r["time_err"]))
            row[f"v0_{size}"] = f
            row[f"L_lab_{size}"], row[f"L_lab_{size}_err"] = lab, lab_err
            if e is not None:
                row[f"L_lab_{size}_minus_experiment_sigma"] = (lab - e["L_over_D"]) / math.hypot(lab_err, e["L_over_D_err"])
        # the two readings of the experiments' average T (EXPERIMENT_T_READING): arithmetic over broken drops,
        # and exp(mean ln T), Table IV's, with its error carried from ln T
        row["time_geometric"] = math.exp(r["ln_time"])
        row["time_geometric_err"] = row["time_geometric"] * r["ln_time_err"]
        if e is not None:
            row["L_experiment"], row["T_experiment"] = e["L_over_D"], e["T_over_tau"]
            row["T_minus_experiment_sigma"] = (r["time"] - e["T_over_tau"]) / math.hypot(r["time_err"], e["T_over_tau_err"])
            row["T_geometric_minus_experiment_sigma"] = ((row["time_geometric"] - e["T_over_tau"])
                                                         / math.hypot(row["time_geometric_err"], e["T_over_tau_err"]))
        rows.append(row)
    return pd.DataFrame(rows)


POWER_LAW_P = 0.01  # below this chi^2 p the sizes are not on a power law, and it is not extrapolated


def _crossings(n, q, q_err, target) -> tuple[str, str]:
    """From the measured sizes alone: between which neighbouring sizes the model passes the experiment,
    and each size's difference from it in standard errors of the model (the experiment's error is
    in lab_frame's combined figures)."""
    n, q, q_err = (np.asarray(v, float) for v in (n, q, q_err))
    side = np.sign(q - target)
    between = [f"{int(n[i])}–{int(n[i + 1])}" for i in range(len(n) - 1) if side[i] * side[i + 1] < 0]
    return " and ".join(between) or "none", ", ".join(f"{int(k)}: {(v - target) / e:+.1f}" for k, v, e in zip(n, q, q_err))


def where_model_meets_experiments(table: pd.DataFrame, lab: pd.DataFrame) -> pd.DataFrame:
    """Per experiment distance: the model's mean T/tau and its laboratory-frame L/D (at both ends of the
    V0 T range) against N.  First what the sizes run show: between which sizes the model passes the
    experiment.  Then the power law in N and, only where the sizes lie on one (chi^2 p >= POWER_LAW_P),
    the N at which it reaches the experiment, extrapolated where beyond the sizes run."""
    exp = experiments().set_index("h_over_d")
    rows = []
    for h, e in exp.iterrows():
        g, gl = table[table["h_over_d"] == h], lab[lab["h_over_d"] == h]
        g, gl = g[g["broke"] > 1], gl[(g["broke"] > 1).to_numpy()]  # a size needs a standard error
        if g.empty:
            continue
        series = [("mean T/tau", g["time"], g["time_err"], e["T_over_tau"])]
        series += [(f"lab-frame L/D, V0 of model {size}", gl[f"L_lab_{size}"], gl[f"L_lab_{size}_err"], e["L_over_D"])
                   for size in LAB_SIZES]
        n = g["n_particles"].to_numpy(float)
        for what, q, q_err, target in series:
            law = power_law(n, q, q_err)
            p_fit = law["chi2_p"]
            between, sigmas = _crossings(n, q, q_err, target)
            row = {"h_over_d": h, "h_mm": e["h_mm"], "quantity": what, "experiment": target,
                   "model_at_largest_n": float(np.asarray(q, float)[-1]), "largest_n": int(n.max()),
                   "passes_between_sizes": between, "model_minus_experiment_in_model_sem": sigmas,
                   "exponent": law["exponent"], "exponent_err": law["exponent_err"], "power_law_p": p_fit,
                   **meets_experiment(law, target)}
            ns = row["n_star"]
            if np.isfinite(p_fit) and p_fit < POWER_LAW_P:
                row.update(n_star=float("nan"), n_star_lo=float("nan"), n_star_hi=float("nan"))
                row["reading"] = f"not a power law in N (chi^2 p {p_fit:.1g}): nothing extrapolated"
            elif not np.isfinite(ns):
                row["reading"] = "too few sizes"
            elif n.min() <= ns <= n.max():
                row["reading"] = "the power law crosses it within the sizes run"
            elif ns > n.max():
                row["reading"] = "approaches it: reaches it only by extrapolation beyond the largest N"
            else:
                row["reading"] = "moves away from it as N grows: the extrapolated crossing lies below the smallest N"
            rows.append(row)
    return pd.DataFrame(rows)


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


README_MARKERS = ("<!-- large-n:begin (written by python -m solvers large-n --report-only --readme README.md) -->",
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
                     "`solvers/report/n_dependence.py`).")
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
