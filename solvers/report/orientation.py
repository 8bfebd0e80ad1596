"""The break-up's orientation against N beside the wall (issue 41, deliverable 4): does the share of centre
lines along the wall rise with N toward the experiments' 23 of 25, and how many drops would tell?

- The trend: the Cochran-Armitage test of the along-wall counts at h/D = 1.77 with the score ln N (two-sided).
- Against the experiments: at the largest N run, Fisher's exact test of its count against 23/25; its power,
  taking the model's observed fraction there as the truth, and the broken drops (and so drops, at that
  size's broken fraction) a two-sided 5 % test needs for 80 % power, with their CPU cost from the records'
  own cpu_seconds (a loaded machine's numbers, as the store holds them).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from .comparison import EXPERIMENT

ALPHA = 0.05
TARGET_POWER = 0.8
MAX_DROPS_SEARCHED = 2000


def trend(table: pd.DataFrame, h_key: str) -> dict:
    """Cochran-Armitage z and p of the along-wall count against ln N at one h/D (rows of n_dependence)."""
    at = table[(table["h_over_d"] == h_key) & (table["along_wall_of"] > 0)]
    if len(at) < 2:
        return {"z": math.nan, "p": math.nan, "sizes": len(at)}
    x = np.log(at["n_particles"].to_numpy(float))
    k, n = at["along_wall_count"].to_numpy(float), at["along_wall_of"].to_numpy(float)
    p = k.sum() / n.sum()
    var = p * (1 - p) * (np.sum(n * x * x) - np.sum(n * x) ** 2 / n.sum())
    z = float(np.sum(x * (k - n * p)) / math.sqrt(var)) if var > 0 else math.nan
    return {"z": z, "p": float(2 * stats.norm.sf(abs(z))) if math.isfinite(z) else math.nan, "sizes": len(at)}


def _fisher_rejects(n: int, k_exp: int, n_exp: int) -> np.ndarray:
    """For k = 0..n along-wall of n model drops: whether Fisher's two-sided test against k_exp/n_exp rejects."""
    return np.array([stats.fisher_exact([[k, n - k], [k_exp, n_exp - k_exp]]).pvalue < ALPHA for k in range(n + 1)])


def power(p_model: float, n: int, k_exp: int = EXPERIMENT["along_wall"], n_exp: int = EXPERIMENT["drops"]) -> float:
    """The chance that n broken drops at a true along-wall fraction p_model reject equality with k_exp/n_exp."""
    return float(np.sum(stats.binom.pmf(np.arange(n + 1), n, p_model) * _fisher_rejects(n, k_exp, n_exp)))


def drops_for_power(p_model: float, start: int = 2) -> int | None:
    """The fewest broken drops that give TARGET_POWER (a search upward; None past MAX_DROPS_SEARCHED)."""
    if not (0.0 <= p_model <= 1.0):
        return None
    n = max(start, 2)
    while n <= MAX_DROPS_SEARCHED:
        if power(p_model, n) >= TARGET_POWER:
            return n
        n = n + 1 if n < 100 else int(n * 1.05) + 1
    return None


def against_experiment(table: pd.DataFrame, frames: dict, h_key: str) -> dict:
    """At the largest N with orientations at h_key: its count, Fisher's p against the experiments, the power
    its count has, the broken drops and the drops 80 % power needs, and their CPU cost."""
    at = table[(table["h_over_d"] == h_key) & (table["along_wall_of"] > 0)]
    if at.empty:
        return {}
    r = at.sort_values("n_particles").iloc[-1]
    n, k, of = int(r["n_particles"]), int(r["along_wall_count"]), int(r["along_wall_of"])
    k_e, n_e = EXPERIMENT["along_wall"], EXPERIMENT["drops"]
    p_model = k / of
    need = drops_for_power(p_model)
    df = frames.get(n)
    cpu, basis = math.nan, "none"
    broke_share = math.nan
    if df is not None:
        g = df[df["h_over_d"].astype(float) == float(r["h_over_d"])]
        if len(g):
            broke_share = float(g["broke"].astype(bool).mean())
            for col in ("cpu_seconds", "wall_seconds"):  # older stores recorded the wall time only
                if col in g and pd.to_numeric(g[col], errors="coerce").notna().any():
                    cpu, basis = float(pd.to_numeric(g[col], errors="coerce").mean()), col
                    break
    drops = math.ceil(need / broke_share) if need is not None and broke_share > 0 else None
    return {"n_particles": n, "along_wall": k, "of": of, "fraction": p_model, "experiment": f"{k_e}/{n_e}",
            "fisher_p": float(stats.fisher_exact([[k, of - k], [k_e, n_e - k_e]]).pvalue),
            "power_now": power(p_model, of), "broken_drops_for_80_power": need, "broke_share": broke_share,
            "drops_for_80_power": drops, "seconds_per_drop": cpu, "seconds_basis": basis,
            "hours_for_80_power": (drops * cpu / 3600.0) if drops is not None and math.isfinite(cpu) else math.nan}


def sentence(tr: dict, vs: dict, h_key: str) -> str:
    """The large-N block's line on the orientation, every number from the two dicts."""
    if not math.isfinite(tr.get("z", math.nan)):
        return f"- Orientation against N at h/D = {h_key}: too few sizes with broken drops for a trend."
    text = (f"- Orientation against N at h/D = {h_key} (the along-wall share of centre lines, Cochran–Armitage "
            f"trend in ln N over {tr['sizes']} sizes): z {tr['z']:+.2f} (p {tr['p']:.2g})")
    if vs:
        need = vs["broken_drops_for_80_power"]
        text += (f". At N = {vs['n_particles']}: {vs['along_wall']} of {vs['of']} against the experiments' "
                 f"{vs['experiment']} (Fisher p {vs['fisher_p']:.2g}); taking {vs['fraction']:.2f} as the truth, "
                 f"these drops have power {vs['power_now']:.2f} to tell it from the experiments, and 80 % power needs "
                 + (f"{need} broken drops, about {vs['drops_for_80_power']} drops at its broken share "
                    f"{vs['broke_share']:.2f}, about {vs['hours_for_80_power']:.0f} worker-hours at the records' "
                    f"mean {vs['seconds_per_drop'] / 60:.0f} min per drop ({vs['seconds_basis']})"
                    if need is not None and math.isfinite(vs["hours_for_80_power"])
                    else f"more than {MAX_DROPS_SEARCHED} broken drops" if need is None else f"{need} broken drops"))
    return text + "."
