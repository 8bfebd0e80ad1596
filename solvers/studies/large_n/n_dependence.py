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

from ...report.comparison import ALONG_WALL_DEG, broken
from ...report.markdown import h_key
from ...report.statistics import km_quantile, km_times, lifetimes
from ...mobility import radius_for, v0_in_d_per_tau
from ...report.experiments import experiments, mean_sem
from ...report.tables import variant_frames

LAB_SIZES = ("I", "II")  # the paper's radius rules, each giving V0 at N
# How the experiments' Table II averages T.  The paper's text (Sec. IV, after its Fig. of the T statistics):
# "the average destabilization time is evaluated as the exponential function of the mean ln(T/tau)
# throughout this paper (both in the numerical simulations and the experiments)"; its appendix writes the
# experiments' mean as the arithmetic (1/n) sum chi_i.  Both readings are compared; the text names the geometric.
EXPERIMENT_T_READING = "geometric"


def v0_fraction(size: str, n: int) -> float:
    """V0 T/D over T/tau, i.e. V0 in D/tau, at N under the paper's radius rule `size`."""
    return v0_in_d_per_tau(radius_for(size, n), n)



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
                row[name], row[f"{name}_err"] = mean_sem(values)
            # the laboratory length's error per drop, L + f T drop by drop: L and T of one drop are
            # correlated, so the errors of the two means do not add in quadrature (the finite-size block's SE)
            for size in LAB_SIZES:
                f = v0_fraction(size, int(n_particles))
                _, row[f"L_lab_{size}_err_per_drop"] = mean_sem(b["length"].astype(float) + f * b["time"].astype(float))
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
