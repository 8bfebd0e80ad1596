"""The paper's claims about the dependence on h, tested on a large ensemble; and blocks of 30 drops.

Each function takes the flat frame of a store (Store.frame(), h_over_d as
float) and returns a small DataFrame.  A claim's verdict is decided by a
stated test at the 5 % level: "holds" where the data support it, "fails"
where they contradict it, "cannot tell" where the test has no power; the
numbers stand beside the word so a reader can judge.  One multiplicity rule over
the whole claims table (claims_table.MULTIPLICITY): Holm's step-down at a family-wise 5 %, each
claim's deciding p beside its adjusted one (family_wise).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from .comparison import broken
from .markdown import h_key as _h_key
from .statistics import inv_h as _inv_h
from .statistics import seed_carry_over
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
