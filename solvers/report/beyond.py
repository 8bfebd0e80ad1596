"""The comparison beyond Tables III and IV, one table each: the paper's claims and their tests, the
censoring-aware summaries of T, agreement, lean, fragments, orientation and migration.  Apart from tables.py
(the paper's own tables) so that the modules these tables draw on can use Table IV without a circle."""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..breakup import VARIANTS
from . import claims, comparison
from .claims_table import claims_table
from .markdown import h_key as _h_key
from .statistics import cumulative_incidence, km_times, lifetimes, restricted_mean
from .tables import table3, table4, variant_frames


def censoring(df: pd.DataFrame) -> pd.DataFrame:
    """Per h/D, summaries of T that respect what the means over broken drops ignore: drops unbroken by T_k
    (censored there) and drops that failed first (a competing end).  The Kaplan-Meier median of T with its
    95 % interval and the restricted mean up to T_k (failed drops censored where they stopped); the
    Aalen-Johansen probability of breaking by T_k with failure competing; and, as the sensitivity to the
    failures, the geometric mean T over broken drops with and without the drops that broke and then failed."""
    rows = []
    for h, g in df.groupby("h_over_d", sort=False):
        t_max = float(g["t_max"].iloc[0]) if "t_max" in g else float(g["t_final"].max())
        if "t_final" not in g:  # a frame without run fields (tests): an unbroken drop ran to T_k
            g = g.assign(t_final=t_max)
        ok = (g["status"] >= 0) & g["broke"].astype(bool)
        times = np.where(ok, g["time"].to_numpy(float), g["t_final"].to_numpy(float))
        failed = (g["status"] < 0).to_numpy()
        km = km_times(lifetimes(g))
        rm, rm_se = restricted_mean(times, ok.to_numpy(), t_max)
        # causes: 1 broke (at T; a drop that broke and then failed broke first), 2 failed unbroken (where it
        # failed), 0 unbroken at T_k
        broke_first = (g["broke"].astype(bool) & g["time"].notna()).to_numpy()
        end = np.where(broke_first, g["time"].to_numpy(float), g["t_final"].to_numpy(float))
        cause = np.where(broke_first, 1, np.where(failed, 2, 0))
        b = g[ok]
        also = g[(g["status"] < 0) & g["broke"].astype(bool) & g["time"].notna()]
        lt = np.log(b["time"].to_numpy(float))
        lt_all = np.log(np.r_[b["time"].to_numpy(float), also["time"].to_numpy(float)])
        rows.append({"h_over_d": _h_key(h), "drops": len(g), "broke": int(ok.sum()),
                     "unbroken_by_T_k": int(((g["status"] >= 0) & ~g["broke"].astype(bool)).sum()),
                     "failed": int(failed.sum()), "km_median_T": km["median"], "km_median_T_lo": km["median_lo"],
                     "km_median_T_hi": km["median_hi"], "rmst_T_k": rm, "rmst_T_k_err": rm_se,
                     "broke_by_T_k_aalen_johansen": cumulative_incidence(end, cause, 1, t_max),
                     "failed_by_T_k_aalen_johansen": cumulative_incidence(end, cause, 2, t_max),
                     "T_geomean_broken": float(np.exp(lt.mean())) if len(lt) else float("nan"),
                     "T_geomean_with_broken_then_failed": float(np.exp(lt_all.mean())) if len(lt_all) else float("nan")})
    return pd.DataFrame(rows)


def comparison_tables(df: pd.DataFrame, t4: pd.DataFrame, t3: pd.DataFrame | None = None) -> dict[str, pd.DataFrame]:
    frames = variant_frames(df)
    min_fragment = float(df["detector_min_fragment"].iloc[0])
    full = claims.blocks(df)
    lt = claims.lntime_vs_length(df)
    orient, trends, mig = comparison.orientation(df), comparison.orientation_trends(df), comparison.migration(df)
    return {
        "claims": claims_table(df, t4, orient, trends, mig),
        "linearity": claims.linearity(t4),
        "lntime_vs_length": lt,
        "spread": claims.spread(df),
        "skewness": claims.skewness(df),
        "breakup_probability": claims.breakup_probability(df),
        "retained": claims.retained(df),
        "row_independence": claims.row_independence(df),
        "blocks": full,
        "block_spread": claims.block_spread(full, t4, df) if not full.empty else pd.DataFrame(),
        "paper_among_blocks": claims.paper_among_blocks(full, t4) if not full.empty else pd.DataFrame(),
        "censoring": censoring(df),
        "agreement": comparison.agreement(df, t4),
        "breakup_counts": comparison.breakup_counts(t3 if t3 is not None else table3(df)),
        "lean": comparison.lean_by_detector(df, {n: table4(v) for n, v in frames.items()}),
        "fragments": pd.concat(
            [comparison.fragments(df, min_fragment).assign(detector="main")]
            + [comparison.fragments(v, float(params.get("min_fragment", min_fragment))).assign(detector=n)
               for n, v in frames.items() for params in [VARIANTS.get(n, {})]],
            ignore_index=True),
        "orientation": orient,
        "orientation_trends": trends,
        "migration": mig,
    }
