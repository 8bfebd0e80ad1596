"""The statistics the report and the benchmarks share: censored lifetimes, Kaplan-Meier, log-rank tests,
the pooling of chaotic replicas.

Two censorings, on purpose: `lifetimes` censors a drop that did not break (or
whose run failed) where its run stopped, for comparing two settings drop for
drop; `survival_frame` leaves failed runs out and censors at T_k, for the
hazard against h within one ensemble.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.duration.survfunc import CumIncidenceRight, survdiff

from .tables import table4


def inv_h(h) -> float:
    """D/h, the score of the wall distance: 0 with no wall."""
    return 0.0 if not math.isfinite(float(h)) else 1.0 / float(h)


def lifetimes(g: pd.DataFrame, clock: str = "time"):
    """Break-up times as censored data: drops that did not break (or failed) are censored where they stopped.
    clock: the record's column that times the break-up ("time", T; or "split_time", the split)."""
    ok = (g["status"] >= 0) & g["broke"].astype(bool) & g[clock].notna()
    return stats.CensoredData(uncensored=g.loc[ok, clock].to_numpy(float),
                              right=g.loc[~ok, "t_final"].to_numpy(float))


KM_CONFIDENCE = 0.95  # every Kaplan-Meier interval the reports print or draw


def _km(times, events):
    """scipy's Kaplan-Meier estimate of S from times and events (True: broke), and its pointwise band
    (Greenwood form; undefined where S is 0 or 1, harmless there)."""
    e = np.asarray(events, bool)
    t = np.asarray(times, float)
    return _km_of(stats.CensoredData(uncensored=t[e], right=t[~e]))


def _km_of(data: "stats.CensoredData", confidence: float = KM_CONFIDENCE):
    sf = stats.ecdf(data).sf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return sf, sf.confidence_interval(confidence)


def kaplan_meier_band(times, events):
    """(t, S, low, high) from 0 and just after each distinct event time, for step plots with their band;
    the estimate and band km_times and km_quantile read."""
    if not np.asarray(events, bool).any():
        return np.array([0.0]), np.array([1.0]), np.array([1.0]), np.array([1.0])
    sf, band = _km(times, events)
    lo = np.nan_to_num(band.low.probabilities, nan=0.0)
    hi = np.nan_to_num(band.high.probabilities, nan=1.0)
    return np.r_[0.0, sf.quantiles], np.r_[1.0, sf.probabilities], np.r_[1.0, lo], np.r_[1.0, hi]


def kaplan_meier(times, events):
    """Survival S(t) from 0 and just after each distinct event time, (t, S), for step plots."""
    t, s, _, _ = kaplan_meier_band(times, events)
    return t, s


def _first_below(curve, level: float) -> float:
    below = np.flatnonzero(curve.probabilities <= level)
    return float(curve.quantiles[below[0]]) if len(below) else float("nan")


def _crossing(sf, band, level: float) -> tuple[float, float, float]:
    """Where S falls to `level`, and where the band does (the lower band first): Brookmeyer and Crowley's
    interval for that quantile; nan where censoring stops a curve above the level."""
    return _first_below(sf, level), _first_below(band.low, level), _first_below(band.high, level)


def km_quantile(data: "stats.CensoredData", fraction_broken: float) -> dict:
    """The time by which `fraction_broken` of the drops have broken (S falls to 1 - fraction_broken), with
    its interval."""
    time, lo, hi = _crossing(*_km_of(data), 1.0 - fraction_broken)
    return {"time": time, "lo": lo, "hi": hi}


def km_times(data: "stats.CensoredData") -> dict:
    """From one Kaplan-Meier estimate: the median lifetime with its interval and the quartiles (S falls to
    3/4 and to 1/4).  Each is nan where censoring stops S above its level (the median: more than half
    censored)."""
    sf, band = _km_of(data)
    median, lo, hi = _crossing(sf, band, 0.5)
    return {"median": median, "median_lo": lo, "median_hi": hi, "q25": _first_below(sf, 0.75),
            "q75": _first_below(sf, 0.25)}


def survival_frame(df: pd.DataFrame) -> pd.DataFrame:
    """Per drop (failed runs left out): time to break-up, or T_k if it never broke (censored); with its
    seed where the frame has one, for pairing drops that started from the same cloud."""
    ok = df[df["status"] >= 0]
    broke = ok["broke"].astype(bool)
    t = np.where(broke, ok["time"].astype(float), ok["t_max"].astype(float))
    out = pd.DataFrame({"h_over_d": ok["h_over_d"].to_numpy(float), "t": t, "event": broke.to_numpy()})
    if "seed" in ok:
        out["seed"] = ok["seed"].to_numpy()
    return out


def seed_carry_over(a: pd.DataFrame, b: pd.DataFrame, min_pairs: int = 8) -> dict:
    """Does the starting cloud carry over from one run of a seed to another (another h/D, another setting)?
    Spearman rho of min(T, T_k) over the seeds both hold.  Near zero, chaos has erased the start by
    break-up and the two are independent samples, as the two-sample tests assume."""
    pa, pb = survival_frame(a), survival_frame(b)
    pair = pa[["seed", "t"]].merge(pb[["seed", "t"]], on="seed")
    if len(pair) < min_pairs or pair["t_x"].nunique() < 2 or pair["t_y"].nunique() < 2:
        return {"seeds": len(pair), "spearman_rho": float("nan"), "p": float("nan")}
    r = stats.spearmanr(pair["t_x"], pair["t_y"])
    return {"seeds": len(pair), "spearman_rho": float(r.statistic), "p": float(r.pvalue)}


def logrank_trend(sf: pd.DataFrame) -> dict:
    """Log-rank test for a trend of the break-up hazard with the score D/h across the h/D groups."""
    score = sf["h_over_d"].map(inv_h).to_numpy(float)
    t, e = sf["t"].to_numpy(float), sf["event"].to_numpy(bool)
    u = v = 0.0
    for tt in np.unique(t[e]):
        risk = t >= tt
        n = risk.sum()
        d = np.sum((t == tt) & e)
        s_risk = score[risk]
        mean_s = s_risk.mean()
        u += np.sum(score[(t == tt) & e]) - d * mean_s
        if n > 1:
            v += d * (n - d) / (n - 1) * np.mean((s_risk - mean_s) ** 2)
    z = u / math.sqrt(v) if v > 0 else float("nan")
    return {"z": z, "p": float(2 * stats.norm.sf(abs(z))) if math.isfinite(z) else float("nan")}


def logrank_omnibus(sf: pd.DataFrame) -> dict:
    """The k-group log-rank test (no ordering of the h/D groups): chi2 with k - 1 dof, and its p
    (statsmodels' survdiff; held against the hand-written test it replaced, reference/statistics_by_hand.py)."""
    k = sf["h_over_d"].nunique()
    if k < 2:
        return {"chi2": float("nan"), "dof": 0, "p": float("nan")}
    chi2, p = survdiff(sf["t"].to_numpy(float), sf["event"].to_numpy(int), sf["h_over_d"].astype(float).to_numpy())
    return {"chi2": float(chi2), "dof": k - 1, "p": float(p)}


def logrank_p(a: pd.DataFrame, b: pd.DataFrame, h: float) -> float:
    """Log-rank test that two frames' break-up times at h have one distribution (censored as lifetimes), two-sided p."""
    return float(stats.logrank(lifetimes(a[a["h_over_d"].astype(float) == h]),
                               lifetimes(b[b["h_over_d"].astype(float) == h])).pvalue)


def compare_settings(frames: dict, baseline: str, hs) -> pd.DataFrame:
    """Table IV of each labelled frame (N = 700, seeds below 30) at the h/D in hs, with its shifts from the
    baseline's rows in combined errors, a log-rank p against the baseline, and the evaluations per drop."""

    tables = []
    for label, df in frames.items():
        df = df[df["h_over_d"].astype(float).isin(hs) & (df["n_particles"] == 700) & (df["seed"] < 30)].copy()
        t4 = table4(df)
        t4.insert(0, "settings", label)
        hv = [math.inf if h == "inf" else float(h) for h in t4["h_over_d"]]
        t4["n_drops"] = [int((df["h_over_d"].astype(float) == h).sum()) for h in hv]
        t4["n_failed"] = [int(((df["h_over_d"].astype(float) == h) & (df["status"] < 0)).sum()) for h in hv]
        t4["logrank_p"] = [logrank_p(df, frames[baseline], h) if label != baseline else float("nan") for h in hv]
        # the cost of the statistic: velocity evaluations per drop (robust to machine load, unlike seconds)
        nfev = [pd.to_numeric(df.loc[df["h_over_d"].astype(float) == h, "nfev"], errors="coerce") for h in hv]
        t4["nfev_median"] = [float(v.median()) for v in nfev]
        t4["nfev_max"] = [float(v.max()) for v in nfev]
        tables.append(t4)
    out = pd.concat(tables, ignore_index=True)
    b = out[out["settings"] == baseline].set_index("h_over_d")
    for q in ("length", "time"):
        out[f"{q}_shift_sigma"] = [
            (r[q] - b.loc[r["h_over_d"], q]) / math.hypot(r[f"{q}_err"], b.loc[r["h_over_d"], f"{q}_err"])
            for _, r in out.iterrows()]
    return out


def is_replica(label: str) -> bool:
    """Runs of the baseline's method and tolerance (any precision or kernel build): chaotic replicas of one ensemble."""
    return label.startswith("ode113 rtol 1e-3") or label.startswith("ode113 rtol 0.001")


def against_pool(out: pd.DataFrame, frames: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Replica spread (chi^2 of the replicas' rows about their weighted mean) and each other run against the pool.

    If the quoted errors (SEM over ~25 broken drops) describe how much a row moves between chaotic replicas,
    chi^2 / dof is about 1.  Each other run is then compared with the replicas' weighted mean, and its break-up
    times with all replica drops pooled (log-rank).
    """
    candidates = [lab for lab in dict.fromkeys(out["settings"]) if is_replica(lab)]
    spread, versus = [], []
    for h in dict.fromkeys(out["h_over_d"]):
        hv = math.inf if h == "inf" else float(h)
        # two runs by the same code and settings are one sample, not two: keep the first of any that ended
        # drop for drop identically (the mixed statistics store and the mixed protocol share their drops)
        reps, seen = [], set()
        for lab in candidates:
            g = frames[lab][frames[lab]["h_over_d"].astype(float) == hv]
            outcome = tuple(sorted(zip(g["seed"], g["broke"].astype(bool), g["time"].fillna(-1.0))))
            if outcome not in seen:
                seen.add(outcome)
                reps.append(lab)
        r = out[(out["h_over_d"] == h) & out["settings"].isin(reps)]
        row = {"h_over_d": h, "replicas": len(r), "replica_runs": "; ".join(reps)}
        pool = {}
        for q in ("length", "time"):
            w = 1.0 / r[f"{q}_err"].to_numpy() ** 2
            x = r[q].to_numpy()
            mean = float((w * x).sum() / w.sum())
            stat = float((w * (x - mean) ** 2).sum())
            row.update({f"{q}_pool": mean, f"{q}_pool_err": float(w.sum() ** -0.5), f"{q}_chi2": stat,
                        f"{q}_chi2_p": float(stats.chi2.sf(stat, len(r) - 1)) if len(r) > 1 else float("nan")})
            pool[q] = (mean, float(w.sum() ** -0.5))
        spread.append(row)
        pooled = pd.concat([frames[lab][frames[lab]["h_over_d"].astype(float) == hv] for lab in reps])
        for _, o in out[(out["h_over_d"] == h) & ~out["settings"].isin(candidates)].iterrows():
            v = {"settings": o["settings"], "h_over_d": h, "n_drops": o["n_drops"], "n_failed": o["n_failed"]}
            for q in ("length", "time"):
                m, e = pool[q]
                v[f"{q}_shift_sigma"] = (o[q] - m) / math.hypot(o[f"{q}_err"], e)
            v["logrank_p"] = logrank_p(frames[o["settings"]], pooled, hv)
            versus.append(v)
    return pd.DataFrame(spread), pd.DataFrame(versus)


def restricted_mean(times, events, horizon: float) -> tuple[float, float]:
    """Restricted mean lifetime up to `horizon` (the area under the Kaplan-Meier curve) and its standard error
    (the usual Greenwood-type variance, Klein & Moeschberger eq. 4.5.2): a censoring-aware summary of T that
    a mean over broken drops is not."""
    t = np.minimum(np.asarray(times, float), horizon)
    e = np.asarray(events, bool) & (np.asarray(times, float) <= horizon)
    order = np.argsort(t, kind="stable")
    t, e = t[order], e[order]
    uniq = np.unique(t[e])
    n_at, d_at, surv, s = [], [], [], 1.0
    for u in uniq:
        n = int(np.sum(t >= u))
        d = int(np.sum((t == u) & e))
        s *= 1.0 - d / n
        n_at.append(n)
        d_at.append(d)
        surv.append(s)
    edges = np.r_[0.0, uniq, horizon]
    levels = np.r_[1.0, surv]
    area = float(np.sum(levels * np.diff(edges)))
    var = 0.0
    for i, (n, d) in enumerate(zip(n_at, d_at)):
        tail = float(np.sum(levels[i + 1:] * np.diff(edges[i + 1:])))  # area beyond this event time
        if n > d:
            var += tail * tail * d / (n * (n - d))
    return area, math.sqrt(var)


def cumulative_incidence(times, causes, cause, at: float) -> float:
    """Aalen-Johansen cumulative incidence of `cause` by time `at`, the other causes competing (a drop that
    fails cannot break afterwards) and cause 0 censored (statsmodels' CumIncidenceRight)."""
    t = np.asarray(times, float)
    c = np.asarray(causes, int)
    if not np.any((c == cause) & (t <= at)):
        return 0.0
    with np.errstate(divide="ignore", invalid="ignore"):  # its variance, which we do not use, divides by 0
        ci = CumIncidenceRight(t, c)                       # where every drop at risk ends at one time
    curve = ci.cinc[int(cause) - 1]
    steps = np.searchsorted(ci.times, at, side="right")  # the curve as it stands at `at`
    return float(curve[steps - 1]) if steps else 0.0
