"""The statistics this project once computed by hand, kept as the references the library calls are held to
(tests/test_statistics_libraries.py): the k-group log-rank test (now statsmodels' survdiff), the
Aalen-Johansen cumulative incidence (CumIncidenceRight), the Agresti-Caffo bound
(confint_proportions_2indep), Holm's step-down (multipletests) and weighted polynomial least squares
(np.polyfit with w= and cov="unscaled")."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats


def logrank_omnibus(sf: pd.DataFrame) -> dict:
    """The k-group log-rank test: chi2 with k - 1 dof from the observed-minus-expected events per group."""
    groups = sorted(sf["h_over_d"].unique(), key=lambda h: -float(h))
    k = len(groups)
    g = np.searchsorted(np.array([-float(h) for h in groups]), -sf["h_over_d"].astype(float).to_numpy())
    t, e = sf["t"].to_numpy(float), sf["event"].to_numpy(bool)
    u = np.zeros(k)
    v = np.zeros((k, k))
    for tt in np.unique(t[e]):
        risk = t >= tt
        n = risk.sum()
        d = np.sum((t == tt) & e)
        n_g = np.bincount(g[risk], minlength=k).astype(float)
        d_g = np.bincount(g[(t == tt) & e], minlength=k).astype(float)
        u += d_g - d * n_g / n
        if n > 1:
            f = d * (n - d) / (n - 1) / n
            v += f * (np.diag(n_g) - np.outer(n_g, n_g) / n)
    uu, vv = u[:-1], v[:-1, :-1]
    chi2 = float(uu @ np.linalg.solve(vv, uu))
    return {"chi2": chi2, "dof": k - 1, "p": float(stats.chi2.sf(chi2, k - 1))}


def cumulative_incidence(times, causes, cause, at: float) -> float:
    """Aalen-Johansen: sum over event times up to `at` of S(t-) d_cause / n, cause 0 censored."""
    t = np.asarray(times, float)
    c = np.asarray(causes)
    s, cif = 1.0, 0.0
    for u in np.unique(t[(c != 0) & (t <= at)]):
        n = int(np.sum(t >= u))
        d_all = int(np.sum((t == u) & (c != 0)))
        d_k = int(np.sum((t == u) & (c == cause)))
        cif += s * d_k / n
        s *= 1.0 - d_all / n
    return cif


def agresti_caffo_upper(failed: int, n: int, ref_failed: int, ref_n: int, z: float) -> float:
    """One-sided upper bound of p1 - p2, one failure and one success added to each sample."""
    p1, p2 = (failed + 1) / (n + 2), (ref_failed + 1) / (ref_n + 2)
    return (p1 - p2) + z * math.sqrt(p1 * (1 - p1) / (n + 2) + p2 * (1 - p2) / (ref_n + 2))


def holm(p) -> np.ndarray:
    """Holm-adjusted p-values; NaN stays NaN and does not count toward m."""
    p = np.asarray(p, float)
    out = np.full(len(p), np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = len(ok)
    running = 0.0
    for k, i in enumerate(ok[np.argsort(p[ok])]):
        running = max(running, (m - k) * p[i])
        out[i] = min(running, 1.0)
    return out


def wls(x, y, sigma, degree):
    """Weighted polynomial least squares: coefficients (highest first), their unscaled errors, chi2, dof."""
    x, y, w = np.asarray(x, float), np.asarray(y, float), 1.0 / np.asarray(sigma, float)
    A = np.vander(x, degree + 1) * w[:, None]
    coef, *_ = np.linalg.lstsq(A, y * w, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    chi2 = float(np.sum((A @ coef - y * w) ** 2))
    return coef, np.sqrt(np.diag(cov)), chi2, len(x) - degree - 1
