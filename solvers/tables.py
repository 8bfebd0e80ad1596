"""Tables III and IV, the paper's two fits, and the figures, from a results store.

Table IV conventions, as in the paper: over the drops that broke,
(L - V0 T)/D is the mean with its standard error; T/tau is exp(mean ln T/tau)
and its error is propagated from the standard error s of mean ln T/tau as
T * s.  Each row stands beside the paper's value with the difference in units
of the combined error sqrt(ours^2 + paper^2).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from reference import paper


def _h_key(h) -> str:
    return "inf" if not math.isfinite(float(h)) else f"{float(h):g}"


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
    out = pd.DataFrame(rows)
    ref = paper.table("III").astype({"h_over_d": str})
    ref["h_over_d"] = ref["h_over_d"].map(lambda s: _h_key(float(s)))
    return out.merge(ref, on="h_over_d", how="left", suffixes=("", "_paper"))


def table4(df: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for h, g in df.groupby("h_over_d", sort=False):
        b = g[(g["status"] >= 0) & g["broke"].astype(bool)]
        n = len(b)
        length = b["length"].to_numpy(float)
        lnt = np.log(b["time"].to_numpy(float))
        sem = (lambda a: float(a.std(ddof=1) / math.sqrt(len(a))) if len(a) > 1 else float("nan"))
        t_mean = float(math.exp(lnt.mean())) if n else float("nan")
        rows.append({
            "h_over_d": _h_key(h), "n_broke": n,
            "length": float(length.mean()) if n else float("nan"), "length_err": sem(length),
            "time": t_mean, "time_err": t_mean * sem(lnt),
            "ln_time": float(lnt.mean()) if n else float("nan"), "ln_time_err": sem(lnt),
        })
    out = pd.DataFrame(rows)
    ref = paper.table("IV").astype({"h_over_d": str})
    ref["h_over_d"] = ref["h_over_d"].map(lambda s: _h_key(float(s)))
    out = out.merge(ref, on="h_over_d", how="left", suffixes=("", "_paper"))
    for q in ("length", "time"):
        out[f"{q}_diff_sigma"] = (out[q] - out[f"{q}_paper"]) / np.hypot(out[f"{q}_err"], out[f"{q}_err_paper"])
    return out


def _linear_fit(x, y, sigma=None):
    """Least squares y = a x + b; parameter errors from the covariance (scaled by the residuals)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    w = None if sigma is None else 1.0 / np.asarray(sigma, float)
    (a, b), cov = np.polyfit(x, y, 1, w=w, cov=True) if len(x) > 3 else (np.polyfit(x, y, 1), np.full((2, 2), np.nan))
    return float(a), float(math.sqrt(cov[0, 0])), float(b), float(math.sqrt(cov[1, 1]))


def fits(df: pd.DataFrame, t4: pd.DataFrame) -> pd.DataFrame:
    rows = []
    ok = t4[t4["n_broke"] > 1]
    inv_h = ok["h_over_d"].map(lambda s: 0.0 if s == "inf" else 1.0 / float(s))
    if len(ok) >= 2:
        a, da, b, db = _linear_fit(inv_h, ok["length"], ok["length_err"])
        rows.append({"fit": "simulation_length_vs_inverse_h", "slope": a, "slope_err": da, "intercept": b,
                     "intercept_err": db})
    broke = df[(df["status"] >= 0) & df["broke"].astype(bool)]
    if len(broke) >= 3:
        a, da, b, db = _linear_fit(broke["length"], np.log(broke["time"].astype(float)))
        rows.append({"fit": "simulation_lntime_vs_length", "slope": a, "slope_err": da, "intercept": b,
                     "intercept_err": db})
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    ref = paper.table("fits")[["fit", "slope", "slope_err", "intercept", "intercept_err"]]
    out = out.merge(ref, on="fit", how="left", suffixes=("", "_paper"))
    for q in ("slope", "intercept"):
        out[f"{q}_diff_sigma"] = (out[q] - out[f"{q}_paper"]) / np.hypot(out[f"{q}_err"], out[f"{q}_err_paper"])
    return out


def _markdown(df: pd.DataFrame, floatfmt: str = ".3g") -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, (float, np.floating)):
                cells.append("" if np.isnan(v) else format(v, floatfmt))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_report(store, out_dir: Path, command: str) -> dict:
    """Write table3/table4/fits as CSV and Markdown, and the figures, into out_dir."""
    from .provenance import markdown_footer, write_json

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    df = store.frame()
    if df.empty:
        raise ValueError(f"the store at {store.root} holds no finished drops")
    df = df.copy()
    df["h_over_d"] = df["h_over_d"].astype(float)
    order = sorted(df["h_over_d"].unique(), key=lambda h: -h)
    df["h_over_d"] = pd.Categorical(df["h_over_d"], categories=order, ordered=True)
    df = df.sort_values(["h_over_d", "seed"])
    df["h_over_d"] = df["h_over_d"].astype(float)
    t3, t4 = table3(df), table4(df)
    ft = fits(df, t4)
    settings = df.iloc[0][["n_particles", "method", "rtol", "atol", "dt", "t_max"]].to_dict()
    footer = markdown_footer(command)
    for name, table in (("table3", t3), ("table4", t4), ("fits", ft)):
        table.to_csv(out_dir / f"{name}.csv", index=False)
    md = ["# Tables III and IV from the store", "",
          f"Store: `{store.root}`; {len(df)} drops; settings of the first drop: {settings}.", "",
          "## Table III: outcome counts (paper's values in the *_paper columns)", "", _markdown(t3), "",
          "## Table IV: (L - V0 T)/D and T/tau over broken drops", "",
          "T/tau is exp(mean ln T/tau); diff_sigma is (ours - paper) / combined error.", "",
          _markdown(t4[["h_over_d", "n_broke", "length", "length_err", "length_paper", "length_err_paper",
                        "length_diff_sigma", "time", "time_err", "time_paper", "time_err_paper",
                        "time_diff_sigma"]]), "",
          "## Fits", "", _markdown(ft) if not ft.empty else "(too few broken drops)\n", footer]
    (out_dir / "tables.md").write_text("\n".join(md))
    wall = float(df["wall_seconds"].sum())
    write_json(out_dir / "report.json", {"drops": len(df), "drop_wall_seconds_sum": wall,
                                         "settings": {k: (None if isinstance(v, float) and np.isnan(v) else v)
                                                      for k, v in settings.items()}}, command)
    _figures(df, t4, out_dir, command)
    return {"table3": t3, "table4": t4, "fits": ft}


def _figures(df, t4, out_dir, command):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = t4[t4["n_broke"] > 0].copy()
    finite = ok[ok["h_over_d"] != "inf"]
    hx = finite["h_over_d"].astype(float)
    inf_row = ok[ok["h_over_d"] == "inf"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, q, label in ((axes[0], "length", "(L - V0 T)/D"), (axes[1], "time", "T/tau")):
        ax.errorbar(hx, finite[q], finite[f"{q}_err"], fmt="o", capsize=3, label="this suite")
        ax.errorbar(hx * 1.04, finite[f"{q}_paper"], finite[f"{q}_err_paper"], fmt="s", mfc="none", capsize=3,
                    label="paper (Table IV)")
        if len(inf_row):
            r = inf_row.iloc[0]
            ax.axhline(r[q], color="C0", lw=1)
            ax.axhspan(r[q] - r[f"{q}_err"], r[q] + r[f"{q}_err"], color="C0", alpha=0.15, label="ours, h = inf")
            ax.axhline(r[f"{q}_paper"], color="C1", lw=1, ls="--", label="paper, h = inf")
        ax.set_xscale("log")
        ax.set_xlabel("h/D")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    fig.suptitle("Destabilization length and time against distance from the wall", fontsize=10)
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "length_time_vs_h.png", dpi=120)
    plt.close(fig)

    broke = df[(df["status"] >= 0) & df["broke"].astype(bool)].copy()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    at5 = broke[np.isclose(broke["h_over_d"], 5.0)]
    hist_src = at5 if len(at5) else broke
    axes[0].hist(np.log(hist_src["time"].astype(float)), bins=10)
    axes[0].set_xlabel("ln T/tau")
    axes[0].set_title(f"h/D = {'5' if len(at5) else 'all'} ({len(hist_src)} drops)", fontsize=9)
    hplot = broke["h_over_d"].replace(np.inf, np.nan)
    xs = np.where(np.isfinite(broke["h_over_d"]), broke["h_over_d"], np.nanmax(hplot) * 3 if hplot.notna().any() else 100)
    axes[1].semilogx(xs, broke["retained"], "o", alpha=0.6)
    axes[1].set_xlabel("h/D (rightmost: no wall)")
    axes[1].set_ylabel("particles in the drop at T")
    axes[2].semilogx(xs, broke["orientation_deg"], "o", alpha=0.6)
    axes[2].set_ylim(-5, 95)
    axes[2].set_xlabel("h/D (rightmost: no wall)")
    axes[2].set_ylabel("fragment line to wall [deg] (0: along the wall)")
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "drop_statistics.png", dpi=120)
    plt.close(fig)
