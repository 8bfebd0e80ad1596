"""Statistical work-precision: one setting's ensemble (a "cell") against a reference cell, per h/D.

A cell is a store (or part of one) run with one method, tolerance or step and
precision.  Beside the reference, per h/D, it reports what issue 12 asks: the
Table III counts and fraction broken by T_k, the fraction of >= 3-fragment
break-ups, mean L and mean ln T with SEMs, their shifts from the reference in
% with a 95 % interval, the log-rank test on the censored break-up times, the
k-sample Anderson-Darling test on L, the cost per drop (median and 90th
percentile nfev, CPU seconds), and the minimum detectable shift at these
sample sizes (2 sigma of the difference, from the measured spreads).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from .comparison import broken
from .equivalence import equivalence_columns
from .statistics import lifetimes, seed_carry_over

Z95 = 1.959963984540054  # two-sided 95 % normal quantile
# cells are costed alike: CPU seconds per drop only from drops run on one Numba thread (one worker per
# core, the study's run condition), since with more threads a drop's CPU time includes their waiting
COST_THREADS = 1
# ... and on one CPU model (cost_cpu): the study's drops run on whatever machine a session is lent, and CPU
# seconds from two models do not compare.  Records made before they named their CPU carry UNRECORDED_CPU.
UNRECORDED_CPU = "unrecorded"


# the minimum detectable shift: 2 sigma of the difference (a shift of that size is seen by a
# single test at about 5 % about half the time)
DETECTABLE_SIGMAS = 2.0


def detectable_shift(length_sd_pct, ln_time_sd, sigmas):
    """The shifts of mean L and of T (in %) that lie `sigmas` spreads of the difference from zero."""
    return sigmas * length_sd_pct, 100 * (np.exp(sigmas * np.asarray(ln_time_sd, float)) - 1.0)


def _at_cost_threads(df: pd.DataFrame) -> pd.Series:
    """The drops that ran on COST_THREADS Numba threads (False where the record does not say)."""
    if "threads" not in df:
        return pd.Series(False, index=df.index)
    return pd.to_numeric(df["threads"], errors="coerce") == COST_THREADS


def _cpu_of(df: pd.DataFrame) -> pd.Series:
    if "cpu" not in df:
        return pd.Series(UNRECORDED_CPU, index=df.index)
    return df["cpu"].fillna(UNRECORDED_CPU).astype(str)


def cost_cpu(cells: dict[str, pd.DataFrame]) -> str:
    """The CPU model every cell is costed on: the one that ran most of the study's drops at COST_THREADS
    (ties broken by name, so the choice does not depend on the order of the cells)."""
    counts = pd.concat([_cpu_of(c)[_at_cost_threads(c)] for c in cells.values()] or [pd.Series(dtype=str)])
    if counts.empty:
        return UNRECORDED_CPU
    tally = counts.value_counts()
    return sorted(tally[tally == tally.max()].index)[0]


def _costed(df: pd.DataFrame, cpu: str) -> pd.Series:
    """The drops whose CPU seconds enter the cost: run at COST_THREADS on the cost CPU."""
    return _at_cost_threads(df) & (_cpu_of(df) == cpu)


def _measured(df: pd.DataFrame, column: str) -> np.ndarray:
    """The column's values where a record holds them (a store older than the field has no column)."""
    if column not in df:
        return np.empty(0)
    return pd.to_numeric(df[column], errors="coerce").dropna().to_numpy(float)


def _two_sided_p(shift: float, sem: float) -> float:
    """Normal two-sided p of a shift with this standard error (nan where the error is not measured)."""
    if not (math.isfinite(shift) and math.isfinite(sem) and sem > 0):
        return float("nan")
    return float(2 * stats.norm.sf(abs(shift) / sem))


def _mean_sem(a: np.ndarray) -> tuple[float, float]:
    if len(a) < 2:
        return (float(a.mean()) if len(a) else float("nan")), float("nan")
    return float(a.mean()), float(a.std(ddof=1) / math.sqrt(len(a)))


def cell_row(cell: pd.DataFrame, ref: pd.DataFrame, cpu: str = UNRECORDED_CPU) -> dict:
    """One h/D of one cell against the same h/D of the reference; CPU cost from drops run on `cpu`."""
    b, rb = broken(cell), broken(ref)
    ok = cell[cell["status"] >= 0]
    L, rL = b["length"].to_numpy(float), rb["length"].to_numpy(float)
    lt, rlt = np.log(b["time"].to_numpy(float)), np.log(rb["time"].to_numpy(float))
    mL, sL = _mean_sem(L)
    rmL, rsL = _mean_sem(rL)
    mt, st = _mean_sem(lt)
    rmt, rst = _mean_sem(rlt)
    # shifts in %: L as a ratio of means (delta method), T as exp of the difference of mean ln T
    dL = mL / rmL - 1.0
    sdL = abs(mL / rmL) * math.hypot(sL / mL, rsL / rmL) if mL and rmL else float("nan")
    dlt, sdlt = mt - rmt, math.hypot(st, rst)
    nfev = _measured(cell, "nfev")
    # the worker's CPU time where the record has it at COST_THREADS on the cost CPU (older drops only have
    # their wall time, which on a busy machine includes waiting for a core: the two are never pooled)
    cpu_seconds = _measured(cell[_costed(cell, cpu)], "cpu_seconds")
    every_cpu = _measured(cell, "cpu_seconds")
    wall = _measured(cell[_cpu_of(cell) == cpu], "wall_seconds")  # seconds, too, compare on one CPU model only
    row = {
        "drops": len(cell), "failed": int((cell["status"] < 0).sum()),
        "breakup_2": int((b["n_fragments"] == 2).sum()), "breakup_3": int((b["n_fragments"] >= 3).sum()),
        "no_breakup": int((~ok["broke"].astype(bool)).sum()),
        "fraction_broken": len(b) / len(ok) if len(ok) else float("nan"),
        "fraction_three_or_more": int((b["n_fragments"] >= 3).sum()) / len(b) if len(b) else float("nan"),
        "length": mL, "length_err": sL, "ln_time": mt, "ln_time_err": st,
        "length_shift_pct": 100 * dL, "length_shift_ci_pct": 100 * Z95 * sdL,
        "time_shift_pct": 100 * (math.exp(dlt) - 1.0),
        "time_shift_ci_low_pct": 100 * (math.exp(dlt - Z95 * sdlt) - 1.0),
        "time_shift_ci_high_pct": 100 * (math.exp(dlt + Z95 * sdlt) - 1.0),
        # the same two shifts as two-sided z tests, for the verdict's family of tests
        "length_shift_p": _two_sided_p(dL, sdL),
        "time_shift_p": _two_sided_p(dlt, sdlt),
        # the spread of each difference under no shift, from the measured spreads: what can be seen
        "length_shift_sd_pct": 100 * math.hypot(sL / rmL, rsL / rmL) if rmL else float("nan"),
        "ln_time_shift_sd": sdlt,
        "nfev_median": float(np.median(nfev)) if len(nfev) else float("nan"),
        "nfev_p90": float(np.percentile(nfev, 90)) if len(nfev) else float("nan"),
        "cpu_seconds_median": float(np.median(cpu_seconds)) if len(cpu_seconds) else float("nan"),
        # for totals: what is left to run
        "cpu_seconds_mean": float(cpu_seconds.mean()) if len(cpu_seconds) else float("nan"),
        "cpu_seconds_drops": len(cpu_seconds), "cost_cpu": cpu,
        # every drop's CPU seconds, whatever CPU ran it: for what more drops would cost, never to rank cells
        "cpu_seconds_mean_any_cpu": float(every_cpu.mean()) if len(every_cpu) else float("nan"),
        "wall_seconds_median": float(np.median(wall)) if len(wall) else float("nan"),
    }
    row["min_detectable_length_pct"], row["min_detectable_time_pct"] = detectable_shift(
        row["length_shift_sd_pct"], sdlt, DETECTABLE_SIGMAS)
    # a setting that loses drops to a numerical failure (a pair through the wall) does not reproduce the
    # ensemble even where its other drops agree: the failure counts are a test of their own
    failed, ref_failed = row["failed"], int((ref["status"] < 0).sum())
    row["failed_p"] = (float(stats.fisher_exact([[failed, len(cell) - failed],
                                                 [ref_failed, len(ref) - ref_failed]]).pvalue)
                       if len(cell) and len(ref) else float("nan"))
    # issue 31: the 90 % bounds of both shifts and the TOST against the declared margins (equivalence.py)
    row.update(equivalence_columns(L, rL, b["time"].to_numpy(float), rb["time"].to_numpy(float), failed, len(cell),
                                   ref_failed, len(ref)))
    bias = failure_censoring_shift(cell, ref)
    row["failure_bias_time_pct"], row["failure_bias_length_pct"] = bias["time_pct"], bias["length_pct"]
    # the cells share their seeds: the two-sample tests assume chaos has erased the common start
    carry = seed_carry_over(cell, ref)
    row["seed_rho"], row["seed_rho_p"] = carry["spearman_rho"], carry["p"]
    try:
        row["logrank_p"] = float(stats.logrank(lifetimes(cell), lifetimes(ref)).pvalue)
    except ValueError:
        row["logrank_p"] = float("nan")
    if len(L) >= 2 and len(rL) >= 2:
        # permutation p (seeded): SciPy's table p would be clipped to [0.001, 0.25]
        row["anderson_darling_L_p"] = float(stats.anderson_ksamp([L, rL], variant="midrank",
                                                                 method=stats.PermutationMethod(
            n_resamples=999, random_state=np.random.default_rng(12))).pvalue)
        row["ks_L_p"] = float(stats.ks_2samp(L, rL).pvalue)
    return row


FAILURE_DRAWS = 2000  # Monte Carlo draws of failure_censoring_shift
FAILURE_SEED = 20261214  # its seed: the table is reproducible


def failure_censoring_shift(cell: pd.DataFrame, ref: pd.DataFrame, draws: int = FAILURE_DRAWS) -> dict:
    """The shifts of T and of mean L (in %, as time_shift_pct and length_shift_pct) that the cell's
    failures alone would make in the reference.

    The means are taken over the drops that broke, and a drop can fail only while it has not yet broken:
    a setting that loses drops loses long-lived ones, and its means fall although no drop moved (the
    log-rank test, which censors a failed drop where it stopped, is not biased so).  Model: each
    failure, at one of the cell's failure times, takes a drop at random among those the reference has
    not yet seen break by then, as many failures in proportion as the cell had.  A measured shift much
    larger than this is not explained by the lost drops."""
    failed_at = cell.loc[cell["status"] < 0, "t_final"].to_numpy(float)
    kept = ref[ref["status"] >= 0]
    if not len(failed_at) or not len(kept):
        return {"time_pct": 0.0, "length_pct": 0.0}
    broke = kept["broke"].astype(bool).to_numpy()
    T = np.where(broke, kept["time"].to_numpy(float), np.inf)  # never broke: alive to the end
    L = kept["length"].to_numpy(float)
    if not broke.any():
        return {"time_pct": float("nan"), "length_pct": float("nan")}
    lnT, mL = np.log(T[broke]).mean(), L[broke].mean()
    rng = np.random.default_rng(FAILURE_SEED)
    rate = len(failed_at) / len(cell)
    dt, dL = np.full(draws, np.nan), np.full(draws, np.nan)
    for i in range(draws):
        alive = np.ones(len(T), bool)
        for t in rng.choice(failed_at, rng.binomial(len(T), rate)):
            candidates = np.flatnonzero(alive & (T > t))
            if len(candidates):
                alive[rng.choice(candidates)] = False
        left = alive & broke
        if left.any():
            dt[i], dL[i] = np.log(T[left]).mean() - lnT, L[left].mean() / mL - 1.0
    return {"time_pct": float(100 * (math.exp(np.nanmean(dt)) - 1.0)), "length_pct": float(100 * np.nanmean(dL))}


def compare_cells(cells: dict[str, pd.DataFrame], reference: str) -> pd.DataFrame:
    """Every cell against the reference cell, per h/D present in both (the reference compared with itself too)."""
    ref = cells[reference]
    cpu = cost_cpu(cells)
    rows = []
    for name, cell in cells.items():
        for h in sorted(set(cell["h_over_d"].astype(float)) & set(ref["h_over_d"].astype(float)), reverse=True):
            r = cell_row(cell[cell["h_over_d"].astype(float) == h], ref[ref["h_over_d"].astype(float) == h], cpu)
            rows.append({"cell": name, "h_over_d": "inf" if not math.isfinite(h) else f"{h:g}", **r})
    return pd.DataFrame(rows)


# The verdict's family: per h/D both shifts, both whole-distribution tests and the failure counts.  A
# cell is judged on all of them at once (two h/D: ten tests), so each is held to FAMILY_ALPHA / (their
# number): at 0.05 each, a cell identical to the reference would be called different up to 40 % of the time.
VERDICT_TESTS = ("length_shift_p", "time_shift_p", "logrank_p", "anderson_darling_L_p", "failed_p")
FAMILY_ALPHA = 0.05


def family_z(family_size: int, alpha: float = FAMILY_ALPHA) -> float:
    """The |z| one shift test must exceed for the verdict to reject (two-sided, Bonferroni over the family)."""
    return float(stats.norm.isf(alpha / (2 * family_size)))


def with_family_detectable(table: pd.DataFrame, family_size: int) -> pd.DataFrame:
    """The table with the shifts the verdict itself sees about half the time: family_z spreads of the
    difference, not DETECTABLE_SIGMAS.  Holding ten tests to one error rate costs power; this says how much."""
    L, T = detectable_shift(table["length_shift_sd_pct"], table["ln_time_shift_sd"], family_z(family_size))
    return table.assign(family_detectable_length_pct=L, family_detectable_time_pct=T)


def equivalent(rows: pd.DataFrame | pd.Series) -> bool:
    """The cell's shifts of L and T lie within the declared margins (TOST) and its failures within theirs,
    at every h/D it holds (equivalence.py)."""
    frame = rows.to_frame().T if isinstance(rows, pd.Series) else rows
    return "equivalent" in frame and bool(len(frame)) and bool(frame["equivalent"].astype(bool).all())


def not_equivalent_because(rows: pd.DataFrame) -> str:
    """Which criterion fails where, in words ("L at h/D 1, failures at h/D 1")."""
    parts = [f"{name} at h/D {r['h_over_d']}" for _, r in rows.iterrows()
             for name, col in (("L", "L_equivalent"), ("T", "T_equivalent"), ("failures", "failures_within_margin"))
             if not bool(r.get(col, False))]
    return ", ".join(parts)


def deciding_test(rows: pd.DataFrame | pd.Series) -> dict:
    """The test of a cell's family closest to rejecting: its name, h/D and p, and the family's
    Bonferroni-adjusted p (min(1, m p) over the m tests measured), which is what the verdict compares
    with FAMILY_ALPHA.  A user whose cell is called different sees which test said so."""
    frame = rows.to_frame().T if isinstance(rows, pd.Series) else rows
    tests = [c for c in VERDICT_TESTS if c in frame]
    p = frame[tests].to_numpy(float)
    ok = np.isfinite(p)
    if not ok.any():
        return {"test": "", "h_over_d": "", "p": math.nan, "adjusted_p": 1.0}
    i, j = np.unravel_index(np.argmin(np.where(ok, p, np.inf)), p.shape)
    h = frame["h_over_d"].iloc[i] if "h_over_d" in frame else ""
    return {"test": tests[j], "h_over_d": h, "p": float(p[i, j]),
            "adjusted_p": float(min(1.0, ok.sum() * p[i, j]))}


def indistinguishable(rows: pd.DataFrame | pd.Series, alpha: float = FAMILY_ALPHA) -> bool:
    """No test of the cell's family rejects at family-wise error alpha (Bonferroni; Holm's procedure rejects
    nothing exactly when it does not): the cell is not distinguished from the reference at this power.  A
    weaker statement than equivalence (equivalent, below), which bounds the shifts."""
    return deciding_test(rows)["adjusted_p"] >= alpha


def paired(cell: pd.DataFrame, ref: pd.DataFrame) -> dict:
    """Per-seed view over the seeds broken in both: correlation of L and of ln T, and the paired shifts'
    standard errors against the unpaired ones (a ratio near 1: the pairing buys nothing)."""
    a = broken(cell).set_index("seed")
    b = broken(ref).set_index("seed")
    common = a.index.intersection(b.index)
    out = {"paired_seeds": len(common)}
    if len(common) < 8:
        return out | {"rho_L": float("nan"), "rho_lnT": float("nan"), "paired_se_ratio_L": float("nan"),
                      "paired_se_ratio_lnT": float("nan")}
    La, Lb = a.loc[common, "length"].to_numpy(float), b.loc[common, "length"].to_numpy(float)
    ta, tb = np.log(a.loc[common, "time"].to_numpy(float)), np.log(b.loc[common, "time"].to_numpy(float))
    out["rho_L"] = float(np.corrcoef(La, Lb)[0, 1])
    out["rho_lnT"] = float(np.corrcoef(ta, tb)[0, 1])
    # SE of a paired mean difference over that of two independent means of the same samples
    out["paired_se_ratio_L"] = float(np.std(La - Lb, ddof=1) / math.hypot(La.std(ddof=1), Lb.std(ddof=1)))
    out["paired_se_ratio_lnT"] = float(np.std(ta - tb, ddof=1) / math.hypot(ta.std(ddof=1), tb.std(ddof=1)))
    return out
