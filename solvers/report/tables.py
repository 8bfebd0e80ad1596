"""Tables III and IV, the paper's two fits, the detector variants and the comparison tables: pure functions.

Each takes the flat frame of a store (Store.frame(), h_over_d as float) and
returns a DataFrame; nothing here writes a file.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from . import paper
from .markdown import h_key as _h_key


def beside_paper(ours: pd.DataFrame, name: str, on: str, quantities=()) -> pd.DataFrame:
    """Join the paper's table `name` as *_paper columns; add (ours - paper)/combined error per quantity."""
    ref = paper.table(name)
    if on == "h_over_d":
        ref["h_over_d"] = ref["h_over_d"].map(lambda s: _h_key(float(s)))
    out = ours.merge(ref, on=on, how="left", suffixes=("", "_paper"))
    for q in quantities:
        out[f"{q}_diff_sigma"] = (out[q] - out[f"{q}_paper"]) / np.hypot(out[f"{q}_err"], out[f"{q}_err_paper"])
    return out


def table3(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for h, g in df.groupby("h_over_d", sort=False):
        ok = g[g["status"] >= 0]
        broke = ok[ok["broke"].astype(bool)]
        rows.append({
            "h_over_d": _h_key(h),
            "breakup_2": int((broke["n_fragments"] == 2).sum()),
            "breakup_3": int((broke["n_fragments"] >= 3).sum()),
            "no_breakup": int((~ok["broke"].astype(bool)).sum()),
            "failed": int((g["status"] < 0).sum()),
            "total": int(len(g)),
        })
    return beside_paper(pd.DataFrame(rows), "III", "h_over_d")


def table4(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for h, g in df.groupby("h_over_d", sort=False):
        b = g[(g["status"] >= 0) & g["broke"].astype(bool)]
        n = len(b)
        length = b["length"].to_numpy(float)
        lnt = np.log(b["time"].to_numpy(float))
        sem = (lambda a: float(a.std(ddof=1) / math.sqrt(len(a))) if len(a) > 1 else float("nan"))
        t_mean = float(math.exp(lnt.mean())) if n else float("nan")
        z = b["z_at_time"].to_numpy(float) if ("z_at_time" in b and math.isfinite(float(h))) else np.array([])
        z = z[np.isfinite(z)]
        rows.append({
            "h_over_d": _h_key(h), "n_broke": n,
            "length": float(length.mean()) if n else float("nan"), "length_err": sem(length),
            "time": t_mean, "time_err": t_mean * sem(lnt),
            "ln_time": float(lnt.mean()) if n else float("nan"), "ln_time_err": sem(lnt),
            # where the body is when it breaks: near-wall drops migrate away first
            "h_at_T": float(z.mean()) if len(z) else float("nan"), "h_at_T_err": sem(z),
            # broke, then failed before the run ended: a failed drop is never averaged, so these are left out
            "broken_then_failed": int(((g["status"] < 0) & g["broke"].astype(bool)).sum()),
        })
    out = beside_paper(pd.DataFrame(rows), "IV", "h_over_d", ("length", "time"))
    out["in_paper"] = out["length_paper"].notna()  # e.g. h/D = 1.77, the experiments' h, is not
    return out


def broken_then_failed(df: pd.DataFrame) -> list[str]:
    """The drops Table IV leaves out although the detector saw them break: they failed afterwards (a particle
    through the wall, ...), and a failed drop is never averaged.  One line each, for the table's notes."""
    x = df[(df["status"] < 0) & df["broke"].astype(bool)]
    return [f"`{r['key']}` (h/D {_h_key(r['h_over_d'])}, seed {int(r['seed'])}): broke at T = {float(r['time']):g} tau, "
            f"then {r['reason']} at t = {float(r['failure_time']):.4g} tau" for _, r in x.iterrows()]


def _linear_fit(x, y, sigma=None):
    """Least squares y = a x + b; parameter errors from the covariance (scaled by the residuals)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    w = None if sigma is None else 1.0 / np.asarray(sigma, float)
    (a, b), cov = np.polyfit(x, y, 1, w=w, cov=True) if len(x) > 3 else (np.polyfit(x, y, 1), np.full((2, 2), np.nan))
    return float(a), float(math.sqrt(cov[0, 0])), float(b), float(math.sqrt(cov[1, 1]))


def fits(df: pd.DataFrame, t4: pd.DataFrame) -> pd.DataFrame:
    """The paper's two fits over its rows (h/D = inf at D/h = 0; extra rows such as 1.77 left out).

    (L - V0 T)/D against D/h: the paper's fit is reproduced by an unweighted least-squares fit of its
    own 11 rows, so that is the row compared with the paper; the fit weighted by our errors stands
    beside it as "..._weighted" (no paper value).  ln T against L: over every broken drop, unweighted.
    """
    rows = []
    ok = t4[(t4["n_broke"] > 1) & t4["in_paper"]] if "in_paper" in t4 else t4[t4["n_broke"] > 1]
    inv_h = ok["h_over_d"].map(lambda s: 0.0 if s == "inf" else 1.0 / float(s))
    if len(ok) >= 2:
        for name, sigma in (("simulation_length_vs_inverse_h", None),
                            ("simulation_length_vs_inverse_h_weighted", ok["length_err"])):
            a, da, b, db = _linear_fit(inv_h, ok["length"], sigma)
            rows.append({"fit": name, "convention": "weighted by our errors" if sigma is not None else
                         "unweighted (the paper's)", "slope": a, "slope_err": da, "intercept": b,
                         "intercept_err": db})
    broke = df[(df["status"] >= 0) & df["broke"].astype(bool)]
    if len(broke) >= 3:
        a, da, b, db = _linear_fit(broke["length"], np.log(broke["time"].astype(float)))
        rows.append({"fit": "simulation_lntime_vs_length", "convention": "unweighted, every broken drop",
                     "slope": a, "slope_err": da, "intercept": b, "intercept_err": db})
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    return beside_paper(out, "fits", "fit", ("slope", "intercept"))


OUTCOME_FIELDS = ("broke", "time", "length", "n_fragments", "retained", "orientation_deg", "split_time",
                  "confirm_time", "z_at_time", "fragment_sizes")


def variant_frames(df: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The store's frame once per detector variant, its outcome columns replaced by the variant's."""
    names = sorted({c.split("/")[1] for c in df.columns if c.startswith("variants/")})
    out = {}
    for name in names:
        v = df.copy()
        for f in OUTCOME_FIELDS:
            key = f"variants/{name}/{f}"
            if key in v:
                v[f] = v[key]
        v["broke"] = v["broke"].fillna(False).astype(bool)
        out[name] = v
    return out


def sensitivity(df: pd.DataFrame) -> pd.DataFrame:
    """Table IV under each one-parameter detector variant, beside the main detector's.

    Shifts are in units of the main row's error (the variants see the same drops,
    so the errors are not independent: this says how far a parameter choice moves
    the statistic against its own statistical spread).
    """
    frames = variant_frames(df)
    if not frames:
        return pd.DataFrame()
    main4 = table4(df).set_index("h_over_d")
    rows = []
    for name, v in frames.items():
        t4 = table4(v).set_index("h_over_d")
        for h, r in t4.iterrows():
            m = main4.loc[h]
            rows.append({"variant": name, "h_over_d": h, "n_broke": int(r["n_broke"]), "n_broke_main": int(m["n_broke"]),
                         "length": r["length"], "length_err": r["length_err"], "time": r["time"],
                         "time_err": r["time_err"],
                         "length_shift_sigma": (r["length"] - m["length"]) / m["length_err"],
                         "time_shift_sigma": (r["time"] - m["time"]) / m["time_err"]})
    return pd.DataFrame(rows)
