"""Issue 41's balanced 2 x 2, start {uniform, hard} x model {point forces, spheres I}, at N = 700 and 2800,
read by the rule declared in censored.py before its new cells ran.

The four cells at one N: the point-force store the finite-size study pairs with (uniform clouds), model I
from the same uniform clouds, model I from its hard clouds (random sequential addition at 2a), and point
forces from exactly those hard clouds (start hard-I).  Each pair of cells that shares a start shares its
clouds seed for seed.  L is in the laboratory frame at model I's V0 for all four (L + V0 T, as the finite-size
report compares point forces with the spheres); T_k is the drops' own.

Written: balanced_cells.csv (per cell and h/D: the censoring-robust numbers and the broken-only ones
beside), balanced_effects.csv (main effects and interaction with 95 % intervals and the declared direction
word), balanced_starts.csv (what the two starts are: density fluctuations at two scales, the outer shell),
and balanced.md.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import cells as study
from ...ensemble.frames import cut_frame
from ...mobility import POINT_SIZE, radius_for, v0_in_d_per_tau
from ...report import censored
from ...report.markdown import h_key, km_interval, markdown_table, num
from ...report.experiments import experiments
from ...report.paper import table as paper_table
from ...scene import ball_points
from ...provenance import markdown_footer

UNIFORM, HARD = "uniform", "hard"
POINT, SPHERES = "point forces", "spheres I"
STARTS_SAMPLE_SEEDS = 50  # clouds per start for their description (the first seeds of every cell)
SMALL_BALL = 0.15  # D: the radius of the balls the local density is counted in
OUTER_SHELL = 0.4  # D from the centre: the shell the hard start enriches
EXPERIMENT_H_OF_TABLE_I = {1.77: 1.8, math.inf: 87.7}  # Table I's nearest and farthest rows: every drop broke


def cell_paths(n: int, root: Path) -> dict:
    """{(start, model): store path} of the 2 x 2 at N."""
    return {(UNIFORM, POINT): study.POINT_STORES[n], (UNIFORM, SPHERES): Path(root) / f"I_N{n}",
            (HARD, SPHERES): Path(root) / f"I_N{n}_hard", (HARD, POINT): Path(root) / f"{POINT_SIZE}_N{n}_hard-I"}


def frames(n: int, root: Path) -> dict:
    """{(start, model): frame} cut to the study's distances and seeds, with L_lab; {} unless all four hold drops."""
    v0 = v0_in_d_per_tau(radius_for("I", n), n)
    out = {}
    for cell, path in cell_paths(n, root).items():
        df = cut_frame(path, study.H_VALUES, study.SEEDS[n])
        if df.empty:  # no drops at the study's distances and seeds: as good as absent
            return {}
        out[cell] = df.assign(L_lab=df["length"].astype(float) + v0 * df["time"].astype(float))
    return out


def _experiment_counts(h: float) -> tuple[int, int]:
    t1 = paper_table("I")
    row = t1[t1["h_over_d"] == EXPERIMENT_H_OF_TABLE_I[h]].iloc[0]
    return int(row["no_breakup"]), int(row["total"])


def balanced_at(cells: dict, h: float) -> dict:
    """The cells at one h/D on the seeds all four hold there: the design stays balanced while cells fill."""
    at = {k: df[df["h_over_d"] == h] for k, df in cells.items()}
    common = set.intersection(*(set(g["seed"]) for g in at.values()))
    return {k: g[g["seed"].isin(common)] for k, g in at.items()}


def cells_table(n: int, cells: dict) -> pd.DataFrame:
    exp = experiments().set_index("h_over_d")
    rows = []
    for h in study.H_VALUES:
        for (start, model), g in balanced_at(cells, h).items():
            if g.empty:
                continue
            horizon = float(g["t_max"].iloc[0])
            t = censored.t_summary(g, horizon)
            lengths = censored.ranked_lengths(g, "L_lab")
            b = g[(g["status"] >= 0) & g["broke"].astype(bool)]
            fisher = censored.unbroken_vs_experiment(g, *_experiment_counts(h))
            e = exp.loc[h_key(h)]
            rows.append({"n_particles": n, "h_over_d": h_key(h), "start": start, "model": model, **t,
                         "median_L_lab_ranked": censored.median_ranked(lengths),
                         "broken_mean_L_lab": float(b["L_lab"].mean()) if len(b) else math.nan,
                         "fisher_p_unbroken_vs_experiment": fisher["fisher_p"],
                         "experiment_unbroken": f"{fisher['exp_unbroken']}/{fisher['exp_drops']}",
                         "experiment_T": float(e["T_over_tau"]), "experiment_L": float(e["L_over_D"]),
                         "seeds": int(g["seed"].nunique())})
    return pd.DataFrame(rows)


def effects_table(n: int, cells: dict) -> pd.DataFrame:
    out = []
    for h in study.H_VALUES:
        at = balanced_at(cells, h)
        if any(len(g) < 2 for g in at.values()):
            continue
        f = censored.factorial(at, float(next(iter(at.values()))["t_max"].iloc[0]), length="L_lab")
        out.append(f.assign(n_particles=n, h_over_d=h_key(h), drops=min(len(g) for g in at.values())))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def pairing_table(n: int, cells: dict) -> pd.DataFrame:
    """Per start and h/D, the two models on the same clouds: Spearman correlation over seeds of min(T, T_k)
    and of the ranked L_lab (unbroken longest).  Near 0, chaos has made the shared seeds independent and a
    paired comparison would buy nothing; the declared rule treats the cells as independent either way."""
    from scipy import stats

    rows = []
    for h in study.H_VALUES:
        at = balanced_at(cells, h)
        for start in (UNIFORM, HARD):
            a, b = (at[(start, m)][at[(start, m)]["status"] >= 0].set_index("seed") for m in (POINT, SPHERES))
            common = a.index.intersection(b.index)
            if len(common) < 8:
                continue
            a, b = a.loc[common], b.loc[common]

            def life(d):
                return np.where(d["broke"].astype(bool), d["time"].astype(float), d["t_max"].astype(float))

            def ranked(d):
                return np.where(d["broke"].astype(bool), d["L_lab"].astype(float), np.inf)

            rows.append({"n_particles": n, "h_over_d": h_key(h), "start": start, "seeds": len(common),
                         "rho_min_T_Tk": float(stats.spearmanr(life(a), life(b)).statistic),
                         "rho_L_lab_ranked": float(stats.spearmanr(ranked(a), ranked(b)).statistic)})
    return pd.DataFrame(rows)


def describe_starts(n: int, seeds: int = STARTS_SAMPLE_SEEDS) -> pd.DataFrame:
    """Uniform against hard clouds (model I's 2a) on the same seeds: count variance over mean in balls of
    SMALL_BALL about interior points, the variance of the count in a half ball (a plane through the centre),
    and the fraction in the outer shell against the uniform expectation."""
    rng = np.random.default_rng(41)
    probes = rng.uniform(-1, 1, (4000, 3))
    probes = probes[np.linalg.norm(probes, axis=1) < 0.5 - SMALL_BALL][:200]  # ball centres wholly inside
    normal = rng.normal(size=(seeds, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    rows = []
    for start, exclusion in ((UNIFORM, 0.0), (HARD, 2 * radius_for("I", n))):
        small, half, shell = [], [], []
        for s in range(seeds):
            p = ball_points(n, s, exclusion=exclusion)
            counts = (np.linalg.norm(p[None, :, :] - probes[:, None, :], axis=2) < SMALL_BALL).sum(axis=1)
            small.append(counts.var() / counts.mean())
            half.append(int((p @ normal[s] > 0).sum()))
            shell.append(float((np.linalg.norm(p, axis=1) > OUTER_SHELL).mean()))
        rows.append({"n_particles": n, "start": start, "exclusion_D": exclusion,
                     f"count_var_over_mean_r{SMALL_BALL:g}": float(np.mean(small)),
                     "half_ball_count_var": float(np.var(half, ddof=1)), "half_ball_poisson_var": n / 4.0,
                     f"outer_shell_fraction_r>{OUTER_SHELL:g}": float(np.mean(shell)),
                     "outer_shell_uniform": 1.0 - (2 * OUTER_SHELL) ** 3, "clouds": seeds})
    return pd.DataFrame(rows)


def markdown(cells_t: pd.DataFrame, effects: pd.DataFrame, starts: pd.DataFrame,
             pairing: pd.DataFrame | None = None) -> str:
    lines = ["# Start x model at N = 700 and 2800 (issue 41's balanced design)", "",
             "Decided by the rule declared in `solvers/report/censored.py` before these cells ran: T by the "
             "restricted mean to T_k (RMST), L (laboratory frame, model I's V0 for every cell) by the probabilistic "
             "index with unbroken drops ranked longest; a direction word only where the 95 % interval excludes no "
             "effect. Broken-only means are beside, and decide nothing.", ""]
    if not effects.empty:
        e = effects.assign(value=effects["value"].map(lambda v: num(v, "+.3f")),
                           interval=[f"[{num(a, '+.3f')}, {num(b, '+.3f')}]" for a, b in
                                     zip(effects["lo95"], effects["hi95"])])
        lines += ["## Main effects and interaction", "",
                  "ln RMST T: the log ratio of restricted means; L index - 1/2: P(L_a > L_b) + ties/2 - 1/2. "
                  "Each main effect is the simple effects averaged over the other factor; the interaction is the "
                  "start's effect under spheres minus under point forces.", "",
                  markdown_table(e[["n_particles", "h_over_d", "drops", "quantity", "effect", "value", "interval",
                                    "direction"]]).rstrip("\n"), ""]
    if not cells_t.empty:
        c = cells_t.assign(T_km=[km_interval(m, lo, hi) for m, lo, hi in
                                 zip(cells_t["km_median"], cells_t["km_median_lo"], cells_t["km_median_hi"])],
                           rmst=[f"{a:.0f} ± {s:.0f}" for a, s in zip(cells_t["rmst"], cells_t["rmst_se"])],
                           fisher=cells_t["fisher_p_unbroken_vs_experiment"].map(lambda p: f"{p:.2g}"))
        for col in ("median_L_lab_ranked", "broken_mean_L_lab", "broken_geomean"):
            c[col] = c[col].map(lambda v: num(v, ".1f", "not reached"))
        lines += ["## The cells", "",
                  "unbroken: drops that ran to T_k without breaking (failed drops apart); Fisher: their count "
                  "against the experiments' (Table I: every drop broke).", "",
                  markdown_table(c[["n_particles", "h_over_d", "start", "model", "drops", "failed", "unbroken", "rmst",
                                    "T_km", "broken_geomean", "experiment_T", "median_L_lab_ranked",
                                    "broken_mean_L_lab", "experiment_L", "experiment_unbroken", "fisher"]]).rstrip("\n"),
                  ""]
    if pairing is not None and not pairing.empty:
        lines += ["## Pairing by seed", "", "Point forces against spheres I on the same clouds: Spearman correlation "
                  "over seeds of min(T, T_k) and of the ranked laboratory length. Near 0 the shared seeds are "
                  "independent by break-up and a paired test would be no narrower (the rule above is unpaired).", "",
                  markdown_table(pairing.round(3)).rstrip("\n"), ""]
    if not starts.empty:
        lines += ["## The two starts", "", f"Over the first {int(starts['clouds'].iloc[0])} clouds of each: count "
                  f"variance over mean in balls of radius {SMALL_BALL:g} D (1 for Poisson points), the variance of "
                  "the count in a half ball beside the Poisson value N/4, and the fraction beyond "
                  f"{OUTER_SHELL:g} D from the centre beside the uniform one.", "",
                  markdown_table(starts.round(4)).rstrip("\n"), ""]
    return "\n".join(lines)


def tables(root: Path) -> tuple:
    """The 2 x 2 at every N whose four cells hold drops: (cells, effects, starts, pairing), each one frame (None
    where no N has its four cells)."""
    root = Path(root)
    cells_t, effects, starts, pairing = [], [], [], []
    for n in sorted(study.SEEDS):
        cells = frames(n, root)
        if not cells:
            continue
        cells_t.append(cells_table(n, cells))
        effects.append(effects_table(n, cells))
        starts.append(describe_starts(n))
        pairing.append(pairing_table(n, cells))
    if not cells_t:
        return None
    return tuple(pd.concat(x, ignore_index=True) for x in (cells_t, effects, starts, pairing))


def report(root: Path, command: str = "", computed: tuple | None = None) -> pd.DataFrame:
    """The 2 x 2's files in root (from `computed`, tables(root)'s result, where given); returns the effects."""
    root = Path(root)
    computed = tables(root) if computed is None else computed
    if computed is None:
        return pd.DataFrame()
    cells_t, effects, starts, pairing = computed
    cells_t.to_csv(root / "balanced_cells.csv", index=False)
    effects.to_csv(root / "balanced_effects.csv", index=False)
    starts.to_csv(root / "balanced_starts.csv", index=False)
    pairing.to_csv(root / "balanced_pairing.csv", index=False)
    (root / "balanced.md").write_text(markdown(cells_t, effects, starts, pairing) + "\n" + markdown_footer(command))
    return effects
