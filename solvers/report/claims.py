"""The paper's claims about the dependence on h, tested on a large ensemble; and blocks of 30 drops.

Each function takes the flat frame of a store (Store.frame(), h_over_d as
float) and returns a small DataFrame.  A claim's verdict is decided by a
stated test at the 5 % level: "holds" where the data support it, "fails"
where they contradict it, "cannot tell" where the test has no power; the
numbers stand beside the word so a reader can judge.  One multiplicity rule over
the whole claims table (MULTIPLICITY): Holm's step-down at a family-wise 5 %, each
claim's deciding p beside its adjusted one (family_wise).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.stats.multitest import multipletests

from . import comparison
from .comparison import broken
from .markdown import h_key as _h_key
from .markdown import num
from .statistics import inv_h as _inv_h
from .statistics import logrank_omnibus, logrank_trend, seed_carry_over, survival_frame
from .tables import table4

BLOCK = 30  # drops per block: the paper's ensemble size
ALPHA = 0.05


def blocks(df: pd.DataFrame, size: int = BLOCK) -> pd.DataFrame:
    """Table IV's mean L and ln T per h/D for each complete block of `size` seeds (seeds size*b .. size*b+size-1)."""

    rows = []
    for b in range(int(df["seed"].max()) // size + 1):
        sel = df[(df["seed"] >= b * size) & (df["seed"] < (b + 1) * size)]
        counts = sel.groupby("h_over_d")["seed"].nunique()
        complete = counts[counts == size].index
        if not len(complete):
            continue
        t4 = table4(sel[sel["h_over_d"].isin(complete)])
        t4.insert(0, "block", b)
        rows.append(t4[["block", "h_over_d", "n_broke", "length", "length_err", "time", "time_err", "ln_time",
                        "ln_time_err"]])
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()


PERMUTATIONS = 4000
PERMUTATION_SEED = 20261213


def block_spread(block_rows: pd.DataFrame, full_t4: pd.DataFrame, df: pd.DataFrame | None = None,
                 size: int = BLOCK) -> pd.DataFrame:
    """Per h/D: how far 30-drop blocks sit from the whole ensemble, against what their SEMs predict.

    With the drops (df) also a permutation p-value of the block means' SD: the seeds are exchangeable,
    so blocks scattering more than random regroupings of the same drops would mean the store is not
    one ensemble (a change of code, machine or settings across its seed ranges).  Skew-proof, unlike
    the SEM comparison.
    """
    b = broken(df) if df is not None else None
    rows = []
    for h, g in block_rows.groupby("h_over_d", sort=False):
        f = full_t4[full_t4["h_over_d"] == h]
        if len(g) < 2 or f.empty:
            continue
        f = f.iloc[0]
        row = {"h_over_d": h, "blocks": len(g), "length_all": f["length"],
               "length_block_sd": float(g["length"].std(ddof=1)),
               "length_block_sem_median": float(g["length_err"].median()),
               "length_block_range": float(g["length"].max() - g["length"].min()),
               "time_all": f["time"], "ln_time_block_sd": float(g["ln_time"].std(ddof=1)),
               "ln_time_block_sem_median": float(g["ln_time_err"].median()),
               "time_block_min": float(g["time"].min()), "time_block_max": float(g["time"].max())}
        if b is not None:
            mine = b[(b["h_over_d"].map(_h_key) == h) & b["seed"].floordiv(size).isin(g["block"])]
            labels = (mine["seed"] // size).to_numpy(int)
            row["length_block_sd_perm_p"] = _block_sd_permutation_p(mine["length"].to_numpy(float), labels)
            row["ln_time_block_sd_perm_p"] = _block_sd_permutation_p(np.log(mine["time"].to_numpy(float)), labels)
        rows.append(row)
    return pd.DataFrame(rows)


def paper_among_blocks(block_rows: pd.DataFrame, full_t4: pd.DataFrame) -> pd.DataFrame:
    """Per h/D of the paper: how many of our 30-seed blocks lie below the paper's row, in T and in L.

    Were the paper's 30 drops one more block of the same ensemble, that count would be uniform on
    0..blocks; the last row tests the mean count over the rows against that (normal approximation).
    """
    if "time_paper" not in full_t4:
        return pd.DataFrame()
    rows = []
    for _, p in full_t4[full_t4["time_paper"].notna()].iterrows():
        g = block_rows[block_rows["h_over_d"] == p["h_over_d"]]
        if len(g) < 2:
            continue
        rows.append({"h_over_d": p["h_over_d"], "blocks": len(g),
                     "blocks_below_paper_time": int((g["time"] < p["time_paper"]).sum()),
                     "blocks_below_paper_length": int((g["length"] < p["length_paper"]).sum())})
    out = pd.DataFrame(rows)
    if len(out) >= 3:
        b = out["blocks"].to_numpy(float)
        mean, var = np.sum(b / 2), np.sum(((b + 1) ** 2 - 1) / 12)
        z = {q: float((out[f"blocks_below_paper_{q}"].sum() - mean) / math.sqrt(var)) for q in ("time", "length")}
        out = pd.concat([out, pd.DataFrame([{
            "h_over_d": "z of the total (uniform: 0)", "blocks": int(b.sum()),
            "blocks_below_paper_time": z["time"], "blocks_below_paper_length": z["length"]}])], ignore_index=True)
    return out


def _block_sd_permutation_p(x: np.ndarray, labels: np.ndarray) -> float:
    """P(SD of block means >= observed) over random regroupings of the same values into blocks of the same sizes."""
    _, labels = np.unique(labels, return_inverse=True)
    counts = np.bincount(labels)

    def sd(lab):
        return float(np.std(np.bincount(lab, weights=x) / counts, ddof=1))

    observed = sd(labels)
    rng = np.random.default_rng(PERMUTATION_SEED)
    hits = sum(sd(rng.permutation(labels)) >= observed for _ in range(PERMUTATIONS))
    return (hits + 1) / (PERMUTATIONS + 1)


def _wls(x, y, sigma, degree):
    """Weighted polynomial least squares (np.polyfit, weights 1/sigma, unscaled covariance): coefficients
    (highest first), their errors, chi2, dof."""
    x, y, sigma = np.asarray(x, float), np.asarray(y, float), np.asarray(sigma, float)
    coef, cov = np.polyfit(x, y, degree, w=1.0 / sigma, cov="unscaled")
    chi2 = float(np.sum(((np.polyval(coef, x) - y) / sigma) ** 2))
    return coef, np.sqrt(np.diag(cov)), chi2, len(x) - degree - 1


def linearity(t4: pd.DataFrame, h_min: float = 1.0) -> pd.DataFrame:
    """Claim: (L - V0 T)/D and T are approximately linear in D/h for h >~ D.

    Rows with h/D >= h_min (inf at D/h = 0), weighted by their SEMs.  The linear model's chi2/dof
    says whether a straight line is enough; the quadratic term's significance whether it is needed.
    """
    ok = t4[(t4["n_broke"] > 1)].copy()
    ok["x"] = ok["h_over_d"].map(lambda s: 0.0 if s == "inf" else 1.0 / float(s))
    ok = ok[ok["x"] <= 1.0 / h_min + 1e-12]
    rows = []
    # one verdict for T: Table IV's T is exp(mean ln T), so its line is tested on ln T (a test of T itself
    # would reuse the same numbers and differ only by where p falls against 0.05, issue 31)
    for q, y, s in (("(L - V0 T)/D", ok["length"], ok["length_err"]),
                    ("ln T/tau (Table IV's T is exp of its mean)", ok["ln_time"], ok["ln_time_err"])):
        if len(ok) < 4:
            continue
        c1, e1, chi1, dof1 = _wls(ok["x"], y, s, 1)
        c2, e2, chi2, dof2 = _wls(ok["x"], y, s, 2)
        p_lin = float(stats.chi2.sf(chi1, dof1))
        p_quad = float(2 * stats.norm.sf(abs(c2[0] / e2[0])))
        # what a test can say: rejected, or not rejected (which is not "holds": see the quadratic's error)
        if p_lin < ALPHA:
            verdict = "rejected: curved" if p_quad < ALPHA else "rejected: scatter about the line"
        else:
            verdict = ("not rejected" if p_quad >= ALPHA
                       else "not rejected by the line's chi2, but the quadratic term is significant")
        rows.append({"quantity": q, "rows": len(ok), "slope": c1[0], "slope_err": e1[0], "intercept": c1[1],
                     "intercept_err": e1[1], "chi2_dof_linear": chi1 / dof1, "p_linear": p_lin,
                     "quadratic": c2[0], "quadratic_err": e2[0], "p_quadratic": p_quad,
                     "quadratic_linear_term": c2[1], "quadratic_intercept": c2[2], "verdict": verdict})
    return pd.DataFrame(rows)


def lntime_vs_length(df: pd.DataFrame) -> pd.DataFrame:
    """Claim: ln T against L is one line at every h.  Slope per h/D; chi2 of the slopes about their mean."""
    b = broken(df)
    rows = []
    for h, g in sorted(b.groupby("h_over_d"), key=lambda kv: -kv[0]):
        if len(g) < 4:
            continue
        r = stats.linregress(g["length"].astype(float), np.log(g["time"].astype(float)))
        rows.append({"h_over_d": _h_key(h), "drops": len(g), "slope": r.slope, "slope_err": r.stderr,
                     "intercept": r.intercept, "intercept_err": r.intercept_stderr, "r": r.rvalue})
    out = pd.DataFrame(rows)
    if len(out) >= 2:
        out.attrs["equal_slopes"] = _equal_slopes(out)
        out["slope_pull"] = (out["slope"] - out.attrs["equal_slopes"]["mean_slope"]) / out["slope_err"]
        far = out[out["h_over_d"].map(lambda s: s == "inf" or float(s) >= FAR_FROM_WALL)]
        if len(far) >= 2:  # the paper: one line, with deviations only at h/D = 0.75 and 1
            out.attrs["equal_slopes_far"] = _equal_slopes(far)
    return out


def row_independence(df: pd.DataFrame) -> pd.DataFrame:
    """Does the starting cloud carry over between rows?  Each seed starts the same cloud at every h/D.

    Spearman rho, over the seeds two neighbouring rows share, of min(T, T_k) (failed drops left out).
    Near zero means chaos has erased the start by break-up, so the rows are independent samples
    and the fits over h may weight them as such.
    """
    h = df["h_over_d"].astype(float)
    hs = sorted(set(h), reverse=True)
    rows = []
    for a, b in zip(hs, hs[1:]):
        r = seed_carry_over(df[h == a], df[h == b])
        if r["seeds"] < 8:
            continue
        rows.append({"h_over_d": _h_key(a), "next_h_over_d": _h_key(b), **r})
    return pd.DataFrame(rows)


FAR_FROM_WALL = 1.5  # h/D from which the paper calls the ln T - L relation universal (it names 0.75 and 1 apart)


def _equal_slopes(rows: pd.DataFrame) -> dict:
    err = rows["slope_err"].to_numpy(float)
    if not (np.isfinite(err).all() and (err > 0).all()):
        # an exact line (error 0) gives no weight to compare against: the chi2 is undefined, not infinite
        return {"mean_slope": math.nan, "chi2": math.nan, "dof": len(rows) - 1, "p": math.nan, "rows": len(rows)}
    w = 1.0 / rows["slope_err"] ** 2
    mean = float(np.sum(w * rows["slope"]) / np.sum(w))
    chi2 = float(np.sum(((rows["slope"] - mean) / rows["slope_err"]) ** 2))
    return {"mean_slope": mean, "chi2": chi2, "dof": len(rows) - 1, "p": float(stats.chi2.sf(chi2, len(rows) - 1)),
            "rows": len(rows)}


def spread(df: pd.DataFrame) -> pd.DataFrame:
    """Claim: the spread of T and L is wider farther from the wall.  SD per h/D with its standard error."""
    b = broken(df)
    rows = []
    for h, g in sorted(b.groupby("h_over_d"), key=lambda kv: -kv[0]):
        n = len(g)
        if n < 3:
            continue
        sd_l, sd_t = float(g["length"].std(ddof=1)), float(np.log(g["time"].astype(float)).std(ddof=1))
        k = 1.0 / math.sqrt(2 * (n - 1))  # SE of an SD, near-normal data
        sd_T = float(g["time"].astype(float).std(ddof=1))
        rows.append({"h_over_d": _h_key(h), "inv_h": _inv_h(h), "drops": n, "sd_length": sd_l,
                     "sd_length_err": sd_l * k, "sd_ln_time": sd_t, "sd_ln_time_err": sd_t * k,
                     # issue 31: the SD of L beside its coefficient of variation (they may trend apart, since
                     # L itself grows away from the wall), and the SD of T itself, as the paper states it
                     "cv_length": sd_l / float(g["length"].mean()), "sd_time": sd_T})
    return pd.DataFrame(rows)


def skewness(df: pd.DataFrame) -> pd.DataFrame:
    """Claim: ln T is more symmetric than T.  Skewness of each per h/D, D'Agostino's normality test."""
    b = broken(df)
    rows = []
    for h, g in sorted(b.groupby("h_over_d"), key=lambda kv: -kv[0]):
        t = g["time"].to_numpy(float)
        if len(t) < 8:
            continue
        lt = np.log(t)
        rows.append({"h_over_d": _h_key(h), "drops": len(t), "skew_T": float(stats.skew(t)),
                     "skew_lnT": float(stats.skew(lt)), "normal_p_T": float(stats.normaltest(t).pvalue),
                     "normal_p_lnT": float(stats.normaltest(lt).pvalue)})
    return pd.DataFrame(rows)


def breakup_probability(df: pd.DataFrame) -> pd.DataFrame:
    """Claim: break-up by T_k depends on h.  Fraction broken per h/D with a Wilson interval."""
    ok = df[df["status"] >= 0]
    rows = []
    for h, g in sorted(ok.groupby("h_over_d"), key=lambda kv: -kv[0]):
        k, n = int(g["broke"].astype(bool).sum()), len(g)
        ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
        rows.append({"h_over_d": _h_key(h), "drops": n, "broke": k, "fraction": k / n, "ci_low": ci.low,
                     "ci_high": ci.high})
    return pd.DataFrame(rows)


def retained(df: pd.DataFrame) -> pd.DataFrame:
    """Claim: drops near the wall lose more particles.  Retained fraction per h/D; and at fixed ln T.

    The last row is the least-squares fit retained/N = a + b ln T + c D/h over all broken drops: c is
    the wall's effect on retention at fixed break-up time.
    """
    b = broken(df)
    frac = b["retained"].astype(float) / b["n_particles"].astype(float)
    rows = []
    for h, g in sorted(b.groupby("h_over_d"), key=lambda kv: -kv[0]):
        f = frac[g.index]
        rows.append({"h_over_d": _h_key(h), "drops": len(g), "retained_fraction": float(f.mean()),
                     "retained_fraction_err": float(f.std(ddof=1) / math.sqrt(len(f))) if len(f) > 1 else np.nan})
    if len(b) > 3:
        X = np.column_stack([np.ones(len(b)), np.log(b["time"].astype(float)), b["h_over_d"].map(_inv_h)])
        coef, res, *_ = np.linalg.lstsq(X, frac.to_numpy(float), rcond=None)
        resid = frac.to_numpy(float) - X @ coef
        s2 = float(resid @ resid) / (len(b) - 3)
        err = np.sqrt(np.diag(s2 * np.linalg.inv(X.T @ X)))
        rows.append({"h_over_d": "fit: a + b ln T + c D/h", "drops": len(b), "retained_fraction": coef[2],
                     "retained_fraction_err": err[2], "ln_T_coefficient": coef[1], "ln_T_coefficient_err": err[1]})
    return pd.DataFrame(rows)


def claims_table(df: pd.DataFrame, t4: pd.DataFrame, orient: pd.DataFrame | None = None,
                 trends: pd.DataFrame | None = None, mig: pd.DataFrame | None = None) -> pd.DataFrame:
    """One line per claim: the test, its number, the verdict.

    orient, trends and mig are comparison.orientation / orientation_trends / migration of the same
    frame, passed in where the caller already has them (computed here otherwise).
    """
    orient = comparison.orientation(df) if orient is None else orient
    trends = comparison.orientation_trends(df) if trends is None else trends
    mig = comparison.migration(df) if mig is None else mig
    out = []
    lin = linearity(t4)
    for _, r in lin.iterrows():
        out.append({"claim": f"{r['quantity']} linear in D/h for h >= D", "test": "chi2 of the weighted line",
                    "value": f"chi2/dof {r['chi2_dof_linear']:.2f} (p {r['p_linear']:.2g}); quadratic "
                             f"{r['quadratic']:.3g} +- {r['quadratic_err']:.2g} (p {r['p_quadratic']:.2g})",
                    "verdict": r["verdict"], "p": float(r["p_linear"])})
    lt = lntime_vs_length(df)
    for key, name in (("equal_slopes_far", f"ln T vs L: one slope for h/D >= {FAR_FROM_WALL:g}"),
                      ("equal_slopes", "ln T vs L: one slope at every h/D")):
        eq = lt.attrs.get(key)
        if eq:
            out.append({"claim": name, "test": "chi2 of per-h slopes about their weighted mean",
                        "value": f"chi2 {eq['chi2']:.1f} / {eq['dof']} (p {eq['p']:.2g}); mean slope "
                                 f"{eq['mean_slope']:.4f}",
                        "verdict": ("cannot tell" if not math.isfinite(eq["p"])
                                    else "holds" if eq["p"] >= ALPHA else "fails"), "p": float(eq["p"])})
    sp = spread(df)
    if len(sp) >= 4:
        for col, name in (("sd_length", "SD of L"), ("cv_length", "CV of L (SD / mean)"), ("sd_time", "SD of T"),
                          ("sd_ln_time", "SD of ln T")):
            r = stats.spearmanr(sp["inv_h"], sp[col])
            verdict = ("holds" if r.statistic < 0 else "fails") if r.pvalue < ALPHA else "cannot tell"
            out.append({"claim": f"{name} wider farther from the wall", "test": "Spearman rho of SD with D/h",
                        "value": f"rho {r.statistic:+.2f} (p {r.pvalue:.2g})", "verdict": verdict,
                        "p": float(r.pvalue)})
    sk = skewness(df)
    if len(sk):
        more = int(np.sum(np.abs(sk["skew_lnT"]) < np.abs(sk["skew_T"])))
        p = float(stats.binomtest(more, len(sk), 0.5).pvalue)
        out.append({"claim": "ln T more symmetric than T", "test": "|skew ln T| < |skew T| per h (sign test)",
                    "value": f"{more} of {len(sk)} rows (p {p:.2g}); T normal rejected in "
                             f"{int(np.sum(sk['normal_p_T'] < ALPHA))}, ln T in {int(np.sum(sk['normal_p_lnT'] < ALPHA))}",
                    "verdict": "holds" if more > len(sk) / 2 and p < ALPHA else ("fails" if more < len(sk) / 2 and p < ALPHA
                                                                                 else "cannot tell"), "p": p})
    sf = survival_frame(df)
    tr = logrank_trend(sf)
    if math.isfinite(tr["z"]):
        # issue 31: the trend beside the omnibus test and the trend without the rows nearest the wall; it
        # holds only where all three reject (the curves cross, so proportional hazards, which the trend test
        # assumes, is not given)
        omni = logrank_omnibus(sf)
        far = sf[sf["h_over_d"].astype(float) > 1.0]
        tr_far = logrank_trend(far) if far["h_over_d"].nunique() > 2 else {"z": float("nan"), "p": float("nan")}
        every = [tr["p"], omni["p"], tr_far["p"]]
        verdict = ("holds" if all(p < ALPHA for p in every)
                   else "not resolved: the tests disagree" if any(p < ALPHA for p in every) else "cannot tell")
        out.append({"claim": "break-up hazard depends on D/h",
                    "test": "log-rank trend test (score D/h), the omnibus log-rank over the h/D groups, the trend "
                            "without h/D <= 1",
                    "value": f"trend z {num(tr['z'], '+.2f')} (p {num(tr['p'], '.2g', 'none')}); omnibus chi2 "
                             f"{num(omni['chi2'], '.1f')} / {omni['dof']} (p {num(omni['p'], '.2g', 'none')}); trend "
                             f"for h/D > 1 z {num(tr_far['z'], '+.2f', 'too few distances')} "
                             f"(p {num(tr_far['p'], '.2g', 'none')})",
                    "verdict": verdict, "p": float(max(every))})  # it holds only where all three reject
    ret = retained(df)
    fit = ret[ret["h_over_d"].astype(str).str.startswith("fit")] if not ret.empty else ret
    if len(fit):
        r = fit.iloc[0]
        z = r["retained_fraction"] / r["retained_fraction_err"]
        out.append({"claim": "more particles lost near the wall, at fixed ln T", "test": "OLS coefficient of D/h",
                    "value": f"{r['retained_fraction']:+.3f} +- {r['retained_fraction_err']:.3f} per unit D/h",
                    "verdict": ("holds" if z < 0 else "fails") if abs(z) > 1.96 else "cannot tell",
                    "p": float(2 * stats.norm.sf(abs(z)))})
    raw = _retained_raw(df)
    if raw is not None:
        out.append(raw)
    out += _orientation_claims(orient, trends)
    out += _migration_claims(mig)
    return family_wise(pd.DataFrame(out))


MULTIPLICITY = "Holm"  # the one rule over the claims table: Holm's step-down, family-wise ALPHA over every claim


def holm(p) -> np.ndarray:
    """Holm-adjusted p-values (Holm 1979, statsmodels' multipletests); NaN stays NaN and does not count
    toward m."""
    p = np.asarray(p, float)
    out = np.full(len(p), np.nan)
    ok = np.isfinite(p)
    if ok.any():
        out[ok] = multipletests(p[ok], method="holm")[1]
    return out


def family_wise(table: pd.DataFrame) -> pd.DataFrame:
    """Each claim's deciding p beside its Holm-adjusted p over the whole table; a verdict that rested on a
    rejection at ALPHA that the family-wise rule does not keep says so."""
    if table.empty or "p" not in table:
        return table
    table = table.copy()
    table["p_holm"] = holm(table["p"])
    lost = (table["p"] < ALPHA) & ~(table["p_holm"] < ALPHA)
    # a verdict carried by a p below ALPHA: a rejection ("fails", "rejected", "holds" of a trend test); the
    # one-slope claims "hold" by not rejecting, so only their "fails" can be lost
    table.loc[lost, "verdict"] = table.loc[lost, "verdict"] + f" (not after {MULTIPLICITY} over the table)"
    return table


def _retained_raw(df: pd.DataFrame) -> dict | None:
    """The retention claim without holding ln T fixed: rank correlation of each drop's retained/N with D/h."""
    b = broken(df)
    if len(b) < 8 or b["h_over_d"].nunique() < 3 or b["retained"].nunique() < 2:
        return None  # a rank correlation needs a spread of retained counts
    r = stats.spearmanr(b["h_over_d"].map(_inv_h), b["retained"].astype(float) / b["n_particles"].astype(float))
    return {"claim": "more particles lost near the wall, raw", "test": "Spearman rho of retained/N with D/h, per drop",
            "value": f"rho {r.statistic:+.3f} (p {r.pvalue:.2g}, {len(b)} drops)",
            "verdict": ("holds" if r.statistic < 0 else "fails") if r.pvalue < ALPHA else "cannot tell",
            "p": float(r.pvalue)}


def _orientation_claims(orient: pd.DataFrame, trends: pd.DataFrame) -> list[dict]:
    """Orientation against h, and the model against the experiments' 23 of 25 along the wall at h = 2 mm."""
    out = []
    start = trends[trends["against"] == "D/h initial"] if not trends.empty else trends
    if len(start):
        r = start.iloc[0]
        out.append({"claim": "fragment orientation depends on h",
                    "test": "Spearman rho of the angle to the wall with D/h at the start, wall drops",
                    "value": f"rho {r['spearman_rho']:+.3f} (p {r['p']:.2g}, {int(r['drops'])} drops; negative: "
                             "closer to the wall, more along it)",
                    "verdict": "holds" if r["p"] < ALPHA else "cannot tell", "p": float(r["p"])})
    if orient.empty:
        return out
    exp = orient[orient["source"] == "experiment"]
    sim = orient[(orient["source"] == "simulation")]
    if len(exp) and len(sim[sim["h_over_d"] == exp.iloc[0]["h_over_d"]]):
        e, m = exp.iloc[0], sim[sim["h_over_d"] == exp.iloc[0]["h_over_d"]].iloc[0]
        table = [[int(m["along_wall"]), int(m["drops"] - m["along_wall"])],
                 [int(e["along_wall"]), int(e["drops"] - e["along_wall"])]]
        p = float(stats.fisher_exact(table).pvalue)
        out.append({"claim": f"along the wall at h/D = {e['h_over_d']} as in the experiments "
                             f"({int(e['along_wall'])} of {int(e['drops'])})",
                    "test": "Fisher exact, model against experiment; model against a random line (1/3), binomial",
                    "value": f"model {int(m['along_wall'])}/{int(m['drops'])} ({m['fraction']:.2f}) against "
                             f"{e['fraction']:.2f} (p {p:.2g}); model against 1/3: p {m['binomial_p_vs_one_third']:.2g}",
                    "verdict": "fails: the model does not reproduce it" if p < ALPHA else "cannot tell", "p": p})
    return out


def _migration_claims(mig: pd.DataFrame) -> list[dict]:
    """Migration from the wall before break-up: is there one, and does it grow toward the wall?"""
    if len(mig) < 3:
        return []
    z = mig["drift"] / mig["h_at_T_err"]
    r = stats.spearmanr(mig["h_over_d"].map(_inv_h), mig["drift"])
    return [{"claim": "drops migrate away from the wall before break-up, more the closer they start",
             "test": "drift of the centroid's distance (z-test per h/D); Spearman rho of drift with D/h over rows",
             "value": f"drift > 0 at {int(np.sum(z > 1.96))} of {len(mig)} rows; rho {r.statistic:+.2f} (p {r.pvalue:.2g})",
             "verdict": ("holds" if r.statistic > 0 else "fails") if r.pvalue < ALPHA else "cannot tell",
             "p": float(r.pvalue)}]
