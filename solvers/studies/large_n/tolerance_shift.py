"""A run against its reference drop by drop: a tolerance against the paper's at large N (issue 31), and a
rerun against the stored drops it repeats (the same seeds must give the same outcomes)."""
from __future__ import annotations

import pandas as pd
from scipy import stats

from ...report.comparison import broken
from ...report.equivalence import equivalence_columns
from ...report.cells import paired
from ...report.markdown import h_key
from ...report.statistics import lifetimes


def tolerance_shift(cell: dict[int, pd.DataFrame], reference: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """A tolerance against the paper's at large N (issue 31): per N and h/D, the cell's shifts of mean
    (L - V0 T)/D and of the geometric-mean T from the reference on the seeds both hold, with 90 % intervals
    and the two one-sided tests against the margins declared in equivalence.py; the failures; the log-rank
    p; and the per-seed correlation (the seeds start from the same clouds)."""
    rows = []
    for n_particles, c_all in sorted(cell.items()):
        if n_particles not in reference:
            continue
        r_all = reference[n_particles]
        for h, c in sorted(c_all.groupby("h_over_d"), key=lambda kv: -kv[0]):
            r = r_all[(r_all["h_over_d"] == h) & r_all["seed"].isin(c["seed"])]
            if r.empty:
                continue
            b, rb = broken(c), broken(r)
            eq = equivalence_columns(b["length"].to_numpy(float), rb["length"].to_numpy(float),
                                     b["time"].to_numpy(float), rb["time"].to_numpy(float),
                                     int((c["status"] < 0).sum()), len(c), int((r["status"] < 0).sum()), len(r))
            pr = paired(c, r)
            rows.append({"n_particles": int(n_particles), "h_over_d": h_key(h), "seeds": len(c),
                         "failed": int((c["status"] < 0).sum()), "failed_reference": int((r["status"] < 0).sum()),
                         **{k: eq[k] for k in ("L_shift", "L_lo90", "L_hi90", "T_shift", "T_lo90", "T_hi90",
                                               "L_equivalent", "T_equivalent", "failures_within_margin",
                                               "equivalent")},
                         "logrank_p": float(stats.logrank(lifetimes(c), lifetimes(r)).pvalue),
                         "rho_L": pr["rho_L"], "rho_lnT": pr["rho_lnT"],
                         "nfev_median": float(pd.to_numeric(c["nfev"], errors="coerce").median()),
                         "nfev_median_reference": float(pd.to_numeric(r["nfev"], errors="coerce").median())})
    return pd.DataFrame(rows)


RERUN_FIELDS = ("broke", "time", "length", "n_fragments", "retained", "orientation_deg", "split_time",
                "confirm_time", "z_at_time")  # the main detector's outcome, which a rerun must leave as stored


def rerun_matches(rerun: dict[int, pd.DataFrame], stored: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """Per N: of the drops a rerun (with the variants) shares with the stored run by (h/D, seed), how many
    have the main detector's outcome identical in every field, and which differ."""
    rows = []
    for n_particles, a in sorted(rerun.items()):
        if n_particles not in stored:
            continue
        b = stored[n_particles].set_index(["h_over_d", "seed"])
        a = a.set_index(["h_over_d", "seed"])
        common = a.index.intersection(b.index)
        fields = [f for f in RERUN_FIELDS if f in a and f in b]
        differ = [k for k in common
                  if any(not (a.at[k, f] == b.at[k, f] or (pd.isna(a.at[k, f]) and pd.isna(b.at[k, f])))
                         for f in fields)]
        rows.append({"n_particles": int(n_particles), "shared_drops": len(common),
                     "identical": len(common) - len(differ),
                     "differing": ", ".join(f"h/D {h_key(h)} seed {int(sd)}" for h, sd in differ)})
    return pd.DataFrame(rows)
