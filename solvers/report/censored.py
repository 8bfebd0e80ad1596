"""Censoring-robust comparisons of T and L: the decision rule of issue 41, declared (and committed) before
any drop of its balanced cells (start {uniform, hard} x model {point forces, spheres I}) was computed.

Why: 18-23 % of the paper's point-force drops never break by T_k against 3-4 % of the spheres, so a mean
over broken drops leaves out a different, long-lived part of each cell and can move where the
distribution does not (or stay put where it does).  Every comparison of T or L, between cells or with
the experiments, therefore reads from a statistic that counts the unbroken drops:

- T: the restricted mean lifetime up to T_k (RMST, the area under the Kaplan-Meier curve; unbroken drops
  censored at T_k), compared as the relative shift RMST_a / RMST_b - 1 with a delta-method interval; the
  KM median with its Brookmeyer-Crowley interval is printed beside it (undefined where half never break).
- L: a rank statistic with every unbroken drop ranked longer than every broken one (it never formed the
  two fragments, so its length at break-up is beyond T_k's): the probabilistic index
  P(L_a > L_b) + P(tie)/2 from the Mann-Whitney U, with its normal-approximation interval (tie-corrected
  variance); the median shift in percent (defined while under half are unbroken) with a seeded bootstrap
  interval beside it.
- Failed drops (status < 0) are a competing outcome: counted per cell, left out of both statistics.
- The unbroken fraction by T_k against the experiments' counts (Table I: every experimental drop broke):
  Fisher's exact test, two-sided.

The direction rule: a shift gets a direction word ("longer"/"shorter", or toward/away from the
experiments where the caller gives the experiment's side) only where its two-sided 95 % interval
excludes no effect (RMST shift 0, probabilistic index 1/2); otherwise "not detectably", with the
interval.  The broken-only mean is printed beside these, never alone, and decides nothing.

For a 2 x 2 the main effects are the simple effects averaged over the other factor and the interaction is
their difference, each on the scale above (ln RMST for T, index - 1/2 for L) with the cells' variances
added: the cells are treated as independent even where they share seeds, which for a positive seed
correlation overstates the variance of a difference, so the rule errs toward "not detectably".
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from .statistics import km_times, lifetimes, restricted_mean

DIRECTION_Z = 1.959963984540054  # two-sided 95 %
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 41  # the number: any fixed seed, fixed before the data
NOT_DETECTABLY = "not detectably"


def _ok(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["status"] >= 0]


def _broke(df: pd.DataFrame) -> np.ndarray:
    return (df["broke"].astype(bool) & df["time"].notna()).to_numpy()


def failed(df: pd.DataFrame) -> int:
    """Drops lost to a numerical failure: the competing outcome both statistics leave out."""
    return int((df["status"] < 0).sum())


def unbroken(df: pd.DataFrame) -> int:
    """Drops that ran to T_k without breaking (failed drops not counted)."""
    return int((~_broke(_ok(df))).sum())


def ranked_lengths(df: pd.DataFrame, column: str = "length") -> np.ndarray:
    """Each completed drop's length at break-up, +inf for a drop that never broke (ranked longest)."""
    ok = _ok(df)
    return np.where(_broke(ok), ok[column].to_numpy(float), np.inf)


def rmst(df: pd.DataFrame, horizon: float) -> tuple[float, float]:
    """(RMST to `horizon`, its standard error) over the completed drops, unbroken ones censored."""
    ok = _ok(df)
    events = _broke(ok)
    times = np.where(events, ok["time"].to_numpy(float), ok["t_final"].to_numpy(float))
    return restricted_mean(times, events, horizon)


def t_summary(df: pd.DataFrame, horizon: float) -> dict:
    """T read three ways: RMST (decides), KM median with interval, and the broken-only geometric mean."""
    ok = _ok(df)
    area, se = rmst(df, horizon)
    km = km_times(lifetimes(ok))
    b = ok[_broke(ok)]
    return {"drops": len(df), "failed": failed(df), "unbroken": unbroken(df), "rmst": area, "rmst_se": se,
            "km_median": km["median"], "km_median_lo": km["median_lo"], "km_median_hi": km["median_hi"],
            "broken_geomean": float(np.exp(np.log(b["time"].astype(float)).mean())) if len(b) else math.nan}


def median_ranked(values: np.ndarray) -> float:
    """The median with +inf for the unbroken; inf (undefined as a length) once half never broke."""
    return float(np.median(values)) if len(values) else math.nan


def rmst_shift(a: pd.DataFrame, b: pd.DataFrame, horizon: float) -> dict:
    """RMST_a / RMST_b - 1 with its 95 % interval (delta method on ln RMST)."""
    ra, sa = rmst(a, horizon)
    rb, sb = rmst(b, horizon)
    d, se = math.log(ra / rb), math.hypot(sa / ra, sb / rb)
    return {"log_shift": d, "log_se": se, "shift": math.expm1(d), "lo": math.expm1(d - DIRECTION_Z * se),
            "hi": math.expm1(d + DIRECTION_Z * se)}


def probabilistic_index(a: np.ndarray, b: np.ndarray) -> dict:
    """P(a > b) + P(a = b)/2 from the Mann-Whitney U, its tie-corrected standard error under the null
    (for the p value) and the unequal-variance one (for the interval, Hanley-McNeil form); a, b may hold
    +inf (the unbroken, tied with each other)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    na, nb = len(a), len(b)
    if na < 2 or nb < 2:
        return {"index": math.nan, "se": math.nan, "lo": math.nan, "hi": math.nan, "p": math.nan}
    test = stats.mannwhitneyu(a, b, alternative="two-sided", method="asymptotic")
    index = float(test.statistic) / (na * nb)
    # placements: the share of the other sample each value exceeds (ties half); inf ties inf
    ranks = stats.rankdata(np.r_[a, b])
    ra, rb = ranks[:na], ranks[na:]
    pa = (ra - stats.rankdata(a)) / nb  # for each a: the share of b below it
    pb = (rb - stats.rankdata(b)) / na
    se = math.sqrt(pa.var(ddof=1) / na + pb.var(ddof=1) / nb)
    return {"index": index, "se": se, "lo": index - DIRECTION_Z * se, "hi": index + DIRECTION_Z * se,
            "p": float(test.pvalue)}


def median_shift(a: np.ndarray, b: np.ndarray, seed: int = BOOTSTRAP_SEED) -> dict:
    """median(a)/median(b) - 1 in the ranked lengths (+inf unbroken), with a seeded percentile bootstrap
    interval; nan where either median is undefined (half or more unbroken)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ma, mb = median_ranked(a), median_ranked(b)
    if not (math.isfinite(ma) and math.isfinite(mb)) or mb == 0:
        return {"shift": math.nan, "lo": math.nan, "hi": math.nan}
    rng = np.random.default_rng(seed)
    ia = rng.integers(0, len(a), (BOOTSTRAP_RESAMPLES, len(a)))
    ib = rng.integers(0, len(b), (BOOTSTRAP_RESAMPLES, len(b)))
    with np.errstate(invalid="ignore"):
        boot = np.median(a[ia], axis=1) / np.median(b[ib], axis=1) - 1.0
    boot = boot[np.isfinite(boot)]
    lo, hi = np.quantile(boot, [0.025, 0.975]) if len(boot) else (math.nan, math.nan)
    return {"shift": ma / mb - 1.0, "lo": float(lo), "hi": float(hi)}


def unbroken_vs_experiment(df: pd.DataFrame, exp_unbroken: int, exp_drops: int) -> dict:
    """Fisher's exact test of the unbroken fraction by T_k against the experiments' count."""
    k, n = unbroken(df), len(_ok(df))
    p = stats.fisher_exact([[k, n - k], [exp_unbroken, exp_drops - exp_unbroken]]).pvalue
    return {"unbroken": k, "completed": n, "exp_unbroken": exp_unbroken, "exp_drops": exp_drops, "fisher_p": float(p)}


def direction(lo: float, hi: float, null: float, words: tuple[str, str] = ("longer", "shorter")) -> str:
    """The declared rule: words[0] where the 95 % interval lies above `null`, words[1] below, else
    'not detectably'."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return NOT_DETECTABLY
    if lo > null:
        return words[0]
    if hi < null:
        return words[1]
    return NOT_DETECTABLY


def compare(a: pd.DataFrame, b: pd.DataFrame, horizon: float, length: str = "length") -> dict:
    """Cell a against cell b: T by RMST and L by the probabilistic index decide; the rest beside."""
    t = rmst_shift(a, b, horizon)
    la, lb = ranked_lengths(a, length), ranked_lengths(b, length)
    pi = probabilistic_index(la, lb)
    ms = median_shift(la, lb)
    return {"T_rmst_shift": t["shift"], "T_rmst_lo": t["lo"], "T_rmst_hi": t["hi"],
            "T_direction": direction(t["lo"], t["hi"], 0.0), "L_index": pi["index"], "L_index_lo": pi["lo"],
            "L_index_hi": pi["hi"], "L_mannwhitney_p": pi["p"], "L_direction": direction(pi["lo"], pi["hi"], 0.5),
            "L_median_shift": ms["shift"], "L_median_lo": ms["lo"], "L_median_hi": ms["hi"],
            "failed_a": failed(a), "failed_b": failed(b), "unbroken_a": unbroken(a), "unbroken_b": unbroken(b)}


def factorial(cells: dict, horizon: float, length: str = "length") -> pd.DataFrame:
    """A 2 x 2: cells {(start, model): frame} with two levels of each factor, the first level of each the
    baseline.  Rows: the two main effects and the interaction, for T (ln RMST) and L (index - 1/2)."""
    starts = list(dict.fromkeys(k[0] for k in cells))
    models = list(dict.fromkeys(k[1] for k in cells))
    if len(starts) != 2 or len(models) != 2 or len(cells) != 4:
        raise ValueError(f"a 2 x 2 needs two starts and two models; got {sorted(cells)}")

    def t_effect(a, b):
        s = rmst_shift(cells[a], cells[b], horizon)
        return s["log_shift"], s["log_se"]

    def l_effect(a, b):
        pi = probabilistic_index(ranked_lengths(cells[a], length), ranked_lengths(cells[b], length))
        return pi["index"] - 0.5, pi["se"]

    (s0, s1), (m0, m1) = starts, models
    rows = []
    for quantity, effect in (("ln RMST T", t_effect), ("L index - 1/2", l_effect)):
        start_at = [effect((s1, m), (s0, m)) for m in (m0, m1)]  # the start's simple effect under each model
        model_at = [effect((s, m1), (s, m0)) for s in (s0, s1)]
        for name, (e0, e1) in ((f"start {s1} vs {s0}", start_at), (f"model {m1} vs {m0}", model_at)):
            rows.append(_effect_row(quantity, name, (e0[0] + e1[0]) / 2, math.hypot(e0[1], e1[1]) / 2))
        d, se = start_at[1][0] - start_at[0][0], math.hypot(start_at[0][1], start_at[1][1])
        rows.append(_effect_row(quantity, "interaction", d, se))
    return pd.DataFrame(rows)


def _effect_row(quantity: str, effect: str, value: float, se: float) -> dict:
    lo, hi = value - DIRECTION_Z * se, value + DIRECTION_Z * se
    return {"quantity": quantity, "effect": effect, "value": value, "lo95": lo, "hi95": hi,
            "direction": direction(lo, hi, 0.0, ("positive", "negative"))}
