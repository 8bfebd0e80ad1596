"""Equivalence of a cell with its reference: two one-sided tests (TOST) against margins declared here.

One decision for every study that compares 300-drop cells with a 300-drop reference (the statistical
work-precision study, the model ladder).  "Not distinguished" (no test rejects, at a stated power) is the
weaker statement; "equivalent within +-m" is claimed only where the 90 % interval of the shift lies inside
+-m (TOST at 5 % each side).  The margins were declared before the verdicts they decide were computed:

- MARGIN_LENGTH, MARGIN_TIME: mean (L - V0 T)/D and the geometric mean T.  Sized so that 300 unpaired drops
  per side show equivalence with >= 80 % power when nothing shifts: the standard error of a difference is
  2.9 % in L and 4.5 % in T at the reference's spread, and margin = (1.645 + 0.84) SE, rounded up.  They
  are comparable to the paper's own row errors (its printed Table IV errors: median 13 % in L, 10 % in T),
  so "equivalent" means that no paper-sized ensemble could tell the cell from its reference.
- MARGIN_FAILED: the cell loses at most this much more of its drops to numerical failures than the
  reference (one-sided 95 % upper bound of the difference of failed fractions, Agresti-Caffo): 2 points,
  the largest failed fraction full images show at any distance of results/ensemble_300 (4 of 300 at h/D =
  0.75), rounded up.
- STRICT_MARGINS: the tighter example margins of issue 29 (+-5 % L, +-8 % T), reported beside them; at 300
  drops per side they can be met only by shifts well under 1 %.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats
from statsmodels.stats.proportion import confint_proportions_2indep

MARGIN_LENGTH = 0.08
MARGIN_TIME = 0.12
MARGIN_FAILED = 0.02
STRICT_MARGINS = (0.05, 0.08)  # (L, T)
TOST_Z = 1.6448536269514722  # one-sided 5 %: the 90 % interval


def ratio_interval(a: np.ndarray, b: np.ndarray, z: float = TOST_Z) -> tuple[float, float, float]:
    """mean(a)/mean(b) - 1 and its interval at z (delta method, independent samples)."""
    if len(a) < 2 or len(b) < 2:
        return (math.nan,) * 3
    ma, mb = a.mean(), b.mean()
    sa, sb = a.std(ddof=1) / math.sqrt(len(a)), b.std(ddof=1) / math.sqrt(len(b))
    d = ma / mb - 1.0
    sd = abs(ma / mb) * math.hypot(sa / ma, sb / mb)
    return d, d - z * sd, d + z * sd


def log_interval(a: np.ndarray, b: np.ndarray, z: float = TOST_Z) -> tuple[float, float, float]:
    """exp(mean ln a - mean ln b) - 1 and its interval at z (independent samples)."""
    if len(a) < 2 or len(b) < 2:
        return (math.nan,) * 3
    la, lb = np.log(a), np.log(b)
    d = la.mean() - lb.mean()
    sd = math.hypot(la.std(ddof=1) / math.sqrt(len(la)), lb.std(ddof=1) / math.sqrt(len(lb)))
    return math.expm1(d), math.expm1(d - z * sd), math.expm1(d + z * sd)


DECIDE_CAP = 100.0  # beyond this many times the drops, "what would decide it" says only that it is out of reach


def seeds_to_decide(row, seeds: int):
    """What would decide a cell that is not shown equivalent: the seeds per h/D, for the cell and its
    reference alike, at which its L and T 90 % intervals would lie inside their margins, were the measured
    shift and spread to stay (each side of an interval narrows as 1/sqrt(seeds)).  None where a measured shift
    is at or beyond its margin (no number of drops shows that equivalent), nan where the row already is, inf
    beyond DECIDE_CAP times the seeds.  row: a cells.csv row (L_shift, L_lo90, L_hi90, and T_)."""
    factor = 1.0
    for q, margin in (("L", MARGIN_LENGTH), ("T", MARGIN_TIME)):
        shift, lo, hi = (float(row[f"{q}_{c}"]) for c in ("shift", "lo90", "hi90"))
        if not all(map(math.isfinite, (shift, lo, hi))):
            return math.nan
        if within(lo, hi, margin):
            continue
        if abs(shift) >= margin:
            return None
        # each side of the interval against its own margin (the intervals of T are not symmetric)
        factor = max(factor, ((hi - shift) / (margin - shift)) ** 2, ((shift - lo) / (margin + shift)) ** 2)
    if factor == 1.0:
        return math.nan
    return drops_at(seeds, factor)


def drops_at(drops: int, factor: float) -> float:
    """The drops at which an interval `factor`**0.5 times too wide would fit (it narrows as 1/sqrt(drops)):
    inf beyond DECIDE_CAP times the drops, where the answer says only that it is out of reach."""
    return math.inf if factor > DECIDE_CAP else math.ceil(drops * factor)


def _hours(seconds: float) -> str:
    """CPU-hours to two significant figures, never in exponent notation."""
    return f"{seconds / 3600:.2g}" if seconds < 360000 else f"{seconds / 3600:.0f}"


def what_would_decide(rows, seeds: int, reference_cpu: dict) -> str:
    """One cell not shown equivalent (its cells.csv rows, one per h/D), in words: the seeds per h/D that would
    decide it (seeds_to_decide, the widest h/D) and what they cost, the cell's extra drops and its
    reference's at their mean CPU seconds per drop (reference_cpu: {h/D: seconds}; any CPU model)."""
    failures = any(not bool(r["failures_within_margin"]) for r in rows)
    tail = "; its failures outside their margin too" if failures else ""
    if any(not all(math.isfinite(float(r[f"{q}_shift"])) for q in ("L", "T")) for r in rows):
        return "no shift to extrapolate: its L or T is not measured (too few broken drops)"
    need = [seeds_to_decide(r, seeds) for r in rows]
    if any(n is None for n in need):
        return "no number of drops: a measured shift is at its margin" + tail
    need = [n for n in need if not (isinstance(n, float) and math.isnan(n))]
    if not need:
        return ("L and T within their margins, only the failures outside theirs (more drops decide that only "
                "if the excess is below the margin)") if failures else "already decided"
    most = max(need)
    if math.isinf(most):
        return f"more than {DECIDE_CAP:g} times the drops" + tail
    extra = most - seeds
    own = sum(extra * float(r["cpu_seconds_mean_any_cpu"]) for r in rows)
    ref = sum(extra * reference_cpu.get(r["h_over_d"], math.nan) for r in rows)
    if math.isfinite(own + ref):
        hours = f", about {_hours(own + ref)} CPU-hours with the reference's"
    elif math.isfinite(own):
        hours = f", about {_hours(own)} CPU-hours for its own drops, the reference's besides"
    else:
        hours = ""
    return f"{most} seeds per h/D ({extra} more{hours})" + tail


def within(lo: float, hi: float, margin: float) -> bool:
    """TOST: the 90 % interval [lo, hi] lies inside (-margin, +margin)."""
    return bool(-margin < lo and hi < margin)


def failed_difference_bound(failed: int, n: int, ref_failed: int, ref_n: int, z: float = TOST_Z) -> float:
    """One-sided upper bound of p_cell - p_ref (Agresti-Caffo: one failure and one success added to each;
    statsmodels' confint_proportions_2indep, whose two-sided interval at 2 (1 - Phi(z)) has this upper end)."""
    _, hi = confint_proportions_2indep(failed, n, ref_failed, ref_n, method="agresti-caffo", compare="diff",
                                       alpha=2 * stats.norm.sf(z))
    return float(hi)


def equivalence_columns(L, rL, T, rT, failed: int, n: int, ref_failed: int, ref_n: int) -> dict:
    """The 90 % intervals of both shifts, the TOST at the declared and the strict margins, the failure bound."""
    out = {}
    out["L_shift"], out["L_lo90"], out["L_hi90"] = ratio_interval(np.asarray(L, float), np.asarray(rL, float))
    out["T_shift"], out["T_lo90"], out["T_hi90"] = log_interval(np.asarray(T, float), np.asarray(rT, float))
    for tag, (mL, mT) in (("", (MARGIN_LENGTH, MARGIN_TIME)), ("strict_", STRICT_MARGINS)):
        out[f"{tag}L_equivalent"] = within(out["L_lo90"], out["L_hi90"], mL)
        out[f"{tag}T_equivalent"] = within(out["T_lo90"], out["T_hi90"], mT)
    out["failed_diff_bound"] = failed_difference_bound(failed, n, ref_failed, ref_n)
    out["failures_within_margin"] = bool(out["failed_diff_bound"] < MARGIN_FAILED)
    out["equivalent"] = bool(out["L_equivalent"] and out["T_equivalent"] and out["failures_within_margin"])
    return out


def margin_words() -> str:
    return (f"+-{100 * MARGIN_LENGTH:g} % in mean L, +-{100 * MARGIN_TIME:g} % in the geometric mean T (90 % "
            f"intervals, two one-sided tests), at most {100 * MARGIN_FAILED:g} points more drops lost to failures")
