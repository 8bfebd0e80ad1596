"""The comparison with the paper beyond Table IV's rows: error conventions, the lean, fragments, orientation, migration.

Every function takes the flat frame of a store (Store.frame(), h_over_d as
float) or a Table IV built from it, and returns a small DataFrame; the report
writes each as CSV and Markdown.  Nothing here is fitted to the paper: the
paper's values enter only as the thing compared against.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from . import paper
from .markdown import h_key as _h_key
from .tables import table4

ALONG_WALL_DEG = 30.0  # a line of centres within this angle of the wall plane counts as "along the wall"
# The angle is atan2(|dz|, |dy|) of the horizontal projection of the centre line.  For a centre line
# oriented at random, that projection's azimuth is uniform, so P(angle <= 30 deg) = 30 / 90 = 1/3.
ALONG_WALL_NULL = ALONG_WALL_DEG / 90.0
# The experiments at h = 2 mm (h/D = 1.77): centre line along the wall in 23 of 25 drops (paper, Sec. II).
EXPERIMENT = {"h_over_d": 1.77, "along_wall": 23, "drops": 25}


def broken(df: pd.DataFrame) -> pd.DataFrame:
    return df[(df["status"] >= 0) & df["broke"].astype(bool)]


def _paper_rows() -> pd.DataFrame:
    """The paper's Table IV with its Table III count of broken drops per row."""
    t4 = paper.table("IV")
    t3 = paper.table("III")
    t4["n_broke_paper"] = (t3["breakup_2"] + t3["breakup_3"]).to_numpy()
    t4["h_over_d"] = t4["h_over_d"].map(lambda s: _h_key(float(s)))
    return t4


def agreement(df: pd.DataFrame, t4: pd.DataFrame) -> pd.DataFrame:
    """Rows within 1 and 2 combined errors, and chi2, in two conventions for the paper's errors.

    "as printed": the paper's errors as they stand.  "consistent with our spread": the paper's
    error on L replaced by the SEM its row would have with our standard deviation of L and its own
    number of broken drops, SD_ours(L) / sqrt(n_paper).  The paper's L errors are about twice that;
    read as SEMs they imply spreads of L that ln T, which follows L closely, could not have.  Its T
    errors are kept in both conventions: their relative size agrees with ours.
    """
    ref = _paper_rows()
    b = broken(df)
    sd = {(_h_key(h)): float(g["length"].std(ddof=1)) for h, g in b.groupby("h_over_d") if len(g) > 1}
    rows = t4.merge(ref[["h_over_d", "n_broke_paper"]], on="h_over_d", how="inner")
    rows = rows[rows["n_broke"] > 1]
    if rows.empty:
        return pd.DataFrame()
    out = []
    for convention in ("as printed", "consistent with our spread"):
        for q in ("length", "time"):
            paper_err = rows[f"{q}_err_paper"].to_numpy(float)
            if convention != "as printed" and q == "length":
                paper_err = np.array([sd[h] for h in rows["h_over_d"]]) / np.sqrt(rows["n_broke_paper"].to_numpy(float))
            d = (rows[q] - rows[f"{q}_paper"]).to_numpy(float) / np.hypot(rows[f"{q}_err"].to_numpy(float), paper_err)
            chi2 = float(np.sum(d ** 2))
            out.append({"convention": convention, "quantity": q, "rows": len(d),
                        "within_1": int(np.sum(np.abs(d) <= 1)), "within_2": int(np.sum(np.abs(d) <= 2)),
                        "above_paper": int(np.sum(d > 0)), "chi2": chi2, "dof": len(d),
                        "chi2_p": float(stats.chi2.sf(chi2, len(d))),
                        "sign_test_p": float(stats.binomtest(int(np.sum(d > 0)), len(d), 0.5).pvalue)})
    return pd.DataFrame(out)


def lean(t4: pd.DataFrame) -> dict:
    """Pooled over the paper's rows: T ours / paper and L ours - paper, inverse-variance weighted, with sigma."""
    rows = t4[(t4["n_broke"] > 1) & t4["time_paper"].notna()]
    if rows.empty:
        return {}
    dln = np.log(rows["time"].to_numpy(float)) - np.log(rows["time_paper"].to_numpy(float))
    sln = np.hypot(rows["ln_time_err"].to_numpy(float), (rows["time_err_paper"] / rows["time_paper"]).to_numpy(float))
    dl = (rows["length"] - rows["length_paper"]).to_numpy(float)
    sl = np.hypot(rows["length_err"].to_numpy(float), rows["length_err_paper"].to_numpy(float))
    out = {}
    for name, d, s in (("ln_time", dln, sln), ("length", dl, sl)):
        w = 1.0 / s ** 2
        mean = float(np.sum(w * d) / np.sum(w))
        err = float(1.0 / math.sqrt(np.sum(w)))
        out[f"{name}_shift"], out[f"{name}_shift_err"], out[f"{name}_shift_sigma"] = mean, err, mean / err
        out[f"{name}_rows_above"] = int(np.sum(d > 0))
    out["time_ratio"] = math.exp(out["ln_time_shift"])
    out["rows"] = len(rows)
    return out


def lean_by_detector(df: pd.DataFrame, variant_tables: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """The pooled lean for the main detector and for each variant (variant_tables: name -> Table IV)."""

    out = [{"detector": "main", **lean(table4(df))}]
    out += [{"detector": name, **lean(t)} for name, t in variant_tables.items()]
    return pd.DataFrame(out)


def fragments(df: pd.DataFrame, min_fragment: float) -> pd.DataFrame:
    """Break-ups into >= 3 fragments against the paper's (Fisher's exact test), and how big the third one is.

    A third fragment just above the size threshold is likely tail or a small lump that reached the
    threshold, not a third lobe of the torus: third_over_threshold is its size over the threshold.
    Only the paper's rows count (Table III's distances): a store's extra rows, such as h/D = 1.77, have no
    paper counterpart to be compared with.
    """
    t3 = paper.table("III")
    b = broken(df)
    b = b[b["h_over_d"].astype(float).isin(t3["h_over_d"].astype(float).tolist())]
    n = len(b)
    if n == 0:
        return pd.DataFrame()
    three = b[b["n_fragments"] >= 3]
    p3, pn = int(t3["breakup_3"].sum()), int((t3["breakup_2"] + t3["breakup_3"]).sum())
    res = stats.fisher_exact([[len(three), n - len(three)], [p3, pn - p3]])
    n_part = b["n_particles"].astype(int)
    threshold = np.ceil(min_fragment * n_part)
    third = [s[2] / th for s, th in zip(three.get("fragment_sizes", pd.Series(dtype=object)),
                                        threshold[three.index]) if isinstance(s, list) and len(s) >= 3]
    return pd.DataFrame([{
        "broke": n, "three_or_more": len(three), "fraction": len(three) / n if n else float("nan"),
        "paper_three_or_more": p3, "paper_broke": pn, "paper_fraction": p3 / pn, "fisher_p": float(res.pvalue),
        "third_sizes_known": len(third),
        "third_below_1.5x_threshold": int(np.sum(np.array(third) < 1.5)) if third else 0,
        "third_over_threshold_median": float(np.median(third)) if third else float("nan"),
    }])


def orientation(df: pd.DataFrame) -> pd.DataFrame:
    """Per h/D: fraction of break-ups with the centre line within 30 deg of the wall, binomial test against 1/3.

    The experiments' 23/25 at h/D = 1.77 stands as its own row (source "experiment").
    """
    b = broken(df)
    rows = []
    for h, g in sorted(b.groupby("h_over_d"), key=lambda kv: -kv[0]):
        ang = g["orientation_deg"].to_numpy(float)
        k, n = int(np.sum(ang <= ALONG_WALL_DEG)), len(ang)
        ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
        rows.append({"source": "simulation", "h_over_d": _h_key(h), "along_wall": k, "drops": n,
                     "fraction": k / n, "ci_low": ci.low, "ci_high": ci.high,
                     "binomial_p_vs_one_third": float(stats.binomtest(k, n, ALONG_WALL_NULL).pvalue)})
    k, n = EXPERIMENT["along_wall"], EXPERIMENT["drops"]
    ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    rows.append({"source": "experiment", "h_over_d": _h_key(EXPERIMENT["h_over_d"]), "along_wall": k, "drops": n,
                 "fraction": k / n, "ci_low": ci.low, "ci_high": ci.high,
                 "binomial_p_vs_one_third": float(stats.binomtest(k, n, ALONG_WALL_NULL).pvalue)})
    return pd.DataFrame(rows)


def orientation_trends(df: pd.DataFrame) -> pd.DataFrame:
    """Spearman rank correlation of the angle with D/h at the start and with D/z at T (wall drops only)."""
    b = broken(df)
    b = b[np.isfinite(b["h_over_d"].astype(float))]
    out = []
    for name, x in (("D/h initial", 1.0 / b["h_over_d"].astype(float)),
                    ("D/h at T", 1.0 / b["z_at_time"].astype(float) if "z_at_time" in b else None)):
        if x is None or len(b) < 3:
            continue
        ok = np.isfinite(x.to_numpy(float))
        if len(np.unique(x.to_numpy(float)[ok])) < 2:  # one distance: no trend to rank (not a warning)
            continue
        r = stats.spearmanr(x.to_numpy(float)[ok], b["orientation_deg"].to_numpy(float)[ok])
        out.append({"against": name, "drops": int(ok.sum()), "spearman_rho": float(r.statistic),
                    "p": float(r.pvalue)})
    return pd.DataFrame(out)


def migration(df: pd.DataFrame) -> pd.DataFrame:
    """Per finite h/D: the body centroid's distance from the wall at T (mean, SEM, median), over broken drops."""
    b = broken(df)
    rows = []
    for h, g in sorted(b.groupby("h_over_d"), key=lambda kv: -kv[0]):
        if not math.isfinite(float(h)) or "z_at_time" not in g:
            continue
        z = g["z_at_time"].to_numpy(float)
        z = z[np.isfinite(z)]
        if not len(z):
            continue
        rows.append({"h_over_d": _h_key(h), "drops": len(z), "h_at_T": float(z.mean()),
                     "h_at_T_err": float(z.std(ddof=1) / math.sqrt(len(z))) if len(z) > 1 else float("nan"),
                     "h_at_T_median": float(np.median(z)), "drift": float(z.mean() - float(h))})
    return pd.DataFrame(rows)


def migration_all_particles(df: pd.DataFrame, store) -> pd.DataFrame:
    """Per finite h/D, over the broken drops that stored their positions at T (the `onset` snapshot): the
    body centroid's height at T beside the centroid of all particles, and the share of the body's drift
    from the wall that comes from which particles count as body (the wall side sheds its tail, so the
    body's centroid moves off the wall by that alone): (z_body - z_all) / (z_body - h)."""
    b = broken(df)
    if "snapshots_file" not in b:
        return pd.DataFrame()
    rows = []
    for h, g in sorted(b.groupby("h_over_d"), key=lambda kv: -kv[0]):
        if not math.isfinite(float(h)):
            continue
        body, every = [], []
        for _, r in g.iterrows():
            arrays = store.position_arrays(r["key"], r.get("snapshots_file"))
            if not arrays or "onset" not in arrays:
                continue
            every.append(float(arrays["onset"][:, 2].mean()))  # float32, as stored
            body.append(float(r["z_at_time"]))
        if len(body) < 2:
            continue
        zb, za = np.array(body), np.array(every)
        drift = zb.mean() - float(h)
        rows.append({"h_over_d": _h_key(h), "drops": len(zb), "body_h_at_T": float(zb.mean()),
                     "all_h_at_T": float(za.mean()), "all_h_at_T_err": float(za.std(ddof=1) / math.sqrt(len(za))),
                     "body_minus_all": float((zb - za).mean()),
                     "body_minus_all_err": float((zb - za).std(ddof=1) / math.sqrt(len(za))),
                     "share_of_body_drift_from_selection": float((zb - za).mean() / drift) if drift else float("nan")})
    return pd.DataFrame(rows)


def paths(records_frame: pd.DataFrame, h: float, grid: np.ndarray) -> np.ndarray:
    """z(t) of every drop at h on a common time grid (NaN past the drop's last path point): (drops, len(grid))."""
    g = records_frame[np.isclose(records_frame["h_over_d"].astype(float), h)]
    out = np.full((len(g), len(grid)), np.nan)
    for i, p in enumerate(g["z_path"]):
        if not isinstance(p, list) or not p:
            continue
        a = np.asarray(p, float)
        inside = grid <= a[-1, 0]
        out[i, inside] = np.interp(grid[inside], a[:, 0], a[:, 1])
    return out


def breakup_counts(t3: pd.DataFrame) -> pd.DataFrame:
    """Table III per h/D: broken by T_k, ours against the paper's, Fisher's exact test (failed drops left out)."""
    rows = []
    for _, r in t3[t3["total_paper"].notna()].iterrows():
        ours_b = int(r["breakup_2"] + r["breakup_3"])
        ours_n = ours_b + int(r["no_breakup"])
        pap_b = int(r["breakup_2_paper"] + r["breakup_3_paper"])
        pap_n = pap_b + int(r["no_breakup_paper"])
        p = float(stats.fisher_exact([[ours_b, ours_n - ours_b], [pap_b, pap_n - pap_b]]).pvalue)
        rows.append({"h_over_d": r["h_over_d"], "broke": ours_b, "drops": ours_n, "broke_paper": pap_b,
                     "drops_paper": pap_n, "fisher_p": p})
    out = pd.DataFrame(rows)
    if not out.empty:  # how many rows would differ at 5 % by chance alone: 5 % of them
        out.attrs["below_0.05"] = int((out["fisher_p"] < 0.05).sum())
    return out
