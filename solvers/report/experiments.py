"""The experiments the model is held against: the paper's Table II at the two distances the simulations
share with it (2 mm and 100 mm, i.e. h/D = 1.77 and far), in the simulations' units."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from . import paper
from .markdown import h_key

EXPERIMENT_MM = {1.77: 2, math.inf: 100}  # h/D of the model row -> the experiment's h in mm (100 mm: far)


def mean_sem(x) -> tuple[float, float]:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return float("nan"), float("nan")
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else float("nan")


def experiments() -> pd.DataFrame:
    """The paper's Table II rows at 2 mm and 100 mm converted to L/D and T/tau (laboratory frame)."""
    t2 = paper.table("II")
    rows = []
    for h, mm in EXPERIMENT_MM.items():
        r = t2[t2["h_mm"] == mm].iloc[0]
        rows.append({"h_over_d": h_key(h), "h_mm": mm, "D_mm": float(r["D_mm"]),
                     "L_over_D": float(r["L_mm"] / r["D_mm"]), "L_over_D_err": float(r["L_mm_err"] / r["D_mm"]),
                     "T_over_tau": float(r["T_s"] * r["inv_tau_per_s"]),
                     "T_over_tau_err": float(r["T_s_err"] * r["inv_tau_per_s"])})
    return pd.DataFrame(rows)
