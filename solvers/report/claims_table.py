"""The claims table: each of the paper's claims on the h-dependence with its test, number and verdict, and
the one multiplicity rule (Holm) over the whole table; the tests themselves are in claims.py."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.stats.multitest import multipletests

from . import comparison
from .claims import ALPHA, FAR_FROM_WALL, linearity, lntime_vs_length, retained, skewness, spread
from .comparison import broken
from .markdown import num
from .statistics import inv_h as _inv_h
from .statistics import logrank_omnibus, logrank_trend, survival_frame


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
