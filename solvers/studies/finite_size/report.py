"""The finite-size study's report (its cells: cells.py): spheres against point forces on the same seeds,
and both against the experiments.

Per phase (size rule, N) and h/D, for the spheres and for the point-force drops of the same seeds:
- T (geometric mean, the tables' T), mean L in the V0 frame and in the laboratory frame, the fraction of
  particles the body keeps at T, >= 3-fragment break-ups, the along-wall fraction (centre line within 30 deg
  of the wall) with exact (Clopper-Pearson) intervals, the body's height at T (migration), failed drops
  and wall crossings;
- the shifts of L and T with 90 % intervals and the two one-sided tests against the margins every study
  uses (equivalence.py), the log-rank test on the censored lifetimes, and the paired per-seed view
  (ladder.paired);
- the laboratory frame with each model's own V0: L_lab = L + V0 T, V0 = F / (6 pi eta a), so V0 / (2
  upsilon) = 5 / (24 N a/D) (mobility.v0_in_d_per_tau), the point drops at the same V0 as the spheres they
  are compared with; the experiments (Table II) at h = 2 mm (h/D = 1.77) and 100 mm (far, h/D = inf).

The direction rule, declared here before any statistic of this study was computed: for each quantity the
spheres' shift from point forces has a two-sided 95 % interval (DIRECTION_Z).  If it excludes zero, the
shift is "toward the experiments" when it has the sign of (experiment - point forces), else "away from the
experiments"; if it includes zero, "not detectably", with the interval.  For the fraction kept, where the
experiments give no number, "toward" means more kept, the paper's hypothesis (its Sec. V: the experimental
drops keep a larger fraction of their particles).

The rule reads the sign only, so a shift that carries a model past the experiment still counts as
"toward".  Beside it each model's distance from the experiment in combined standard errors (the "sigma"
columns) says whether the spheres end nearer; these columns were added after the first ~130 drops of
model I were seen (at h/D = 1.77 point forces already sit on the experiment's T), the rule was not changed.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from . import cells as study
from ...ensemble.frames import cut_frame
from ...ensemble.store import is_store
from ...mobility import POINT_SIZE, radius_for, v0_in_d_per_tau
from ...report.cells import cell_row, paired
from ...report.comparison import ALONG_WALL_DEG, EXPERIMENT, broken
from ...report.equivalence import equivalence_columns, margin_words
from ...report.markdown import h_key, markdown_table
from ...report.templates import render, write_page
from .page import answer, page_context
from ...report.experiments import experiments, mean_sem
from ...report.statistics import kaplan_meier, lifetimes
from ...scene import ball_points
from ...report.figures import save_figure
from ...provenance import markdown_footer
from . import balanced

DIRECTION_Z = 1.959963984540054  # two-sided 95 %
FIGURE_MIN_DROPS = 20  # a cell is drawn once it holds this many drops at a distance
README_MARKERS = ("<!-- finite-size:begin (written by python -m solvers study finite-size report --readme "
                  "docs/finite_size.md) -->", "<!-- finite-size:end -->")
TOWARD, AWAY, NOT_DETECTABLY = "toward the experiments", "away from the experiments", "not detectably"


def _frames(root: Path) -> dict:
    """{phase: (spheres frame, point frame)} over the phase's distances and the seeds both hold."""
    out = {}
    for ph in study.SPHERE_PHASES + tuple(p for p in study.BALANCED_PHASES if p.size != POINT_SIZE):
        cell = cut_frame(ph.path(root))
        ref = cut_frame(study.POINT_STORES[ph.n_particles], study.H_VALUES, study.SEEDS[ph.n_particles])
        if not cell.empty and is_store(study.POINT_STORES[ph.n_particles]):
            out[ph] = (cell, ref)
    return out


def _clopper_pearson(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return float("nan"), float("nan")
    ci = stats.binomtest(k, n).proportion_ci(0.95, method="exact")
    return float(ci.low), float(ci.high)




def summary(df: pd.DataFrame, n_particles: int, h: float, v0: float) -> dict:
    """One model's numbers at one h/D; v0 in D/tau for the laboratory frame."""
    b = broken(df)
    ok = df[df["status"] >= 0]
    T = b["time"].to_numpy(float)
    L = b["length"].to_numpy(float)
    row = {"drops": len(df), "failed": int((df["status"] < 0).sum()),
           "wall_crossings": int(((df["status"] < 0) & (df["reason"] == "wall_crossing")).sum()),
           "broke": len(b), "censored": len(ok) - len(b)}
    lnT, lnT_se = mean_sem(np.log(T))
    row["T"], row["T_lo"], row["T_hi"] = math.exp(lnT), math.exp(lnT - 1.96 * lnT_se), math.exp(lnT + 1.96 * lnT_se)
    row["L"], row["L_se"] = mean_sem(L)
    row["L_lab"], row["L_lab_se"] = mean_sem(L + v0 * T)
    row["kept"], row["kept_se"] = mean_sem(b["retained"].to_numpy(float) / n_particles)
    frags = b["n_fragments"].to_numpy(int)
    k3 = int((frags >= 3).sum())
    row["three_or_more"], row["three_or_more_of"] = k3, len(frags)
    row["three_or_more_lo"], row["three_or_more_hi"] = _clopper_pearson(k3, len(frags))
    if math.isfinite(h):
        ang = b["orientation_deg"].to_numpy(float)
        kw = int((ang <= ALONG_WALL_DEG).sum())
        row["along_wall"], row["along_wall_of"] = kw, len(ang)
        row["along_wall_lo"], row["along_wall_hi"] = _clopper_pearson(kw, len(ang))
        row["z_at_T"], row["z_at_T_se"] = mean_sem(b["z_at_time"].to_numpy(float))
    return row


def initial_overlap(n_particles: int, radius: float, seeds, exclusion: float = 0.0) -> float:
    """The fraction of spheres that overlap another (r < 2a) in the initial clouds of these seeds: the
    paper's protocol places the points uniformly at random, with no excluded volume (about 1 - exp(-8 phi)
    at volume fraction phi)."""
    from scipy.spatial import cKDTree

    hit = []
    for seed in seeds:
        p = ball_points(n_particles, int(seed), exclusion=exclusion)
        pairs = cKDTree(p).query_pairs(2.0 * radius * (1.0 - 1e-12), output_type="ndarray")
        hit.append(len(np.unique(pairs)) / n_particles)
    return float(np.mean(hit)) if hit else float("nan")


def direction(shift: float, se: float, toward_sign: float) -> str:
    """The declared rule: toward / away / not detectably at two-sided 95 %."""
    if not (math.isfinite(shift) and math.isfinite(se)) or abs(shift) <= DIRECTION_Z * se or toward_sign == 0:
        return NOT_DETECTABLY
    return TOWARD if np.sign(shift) == np.sign(toward_sign) else AWAY


def _shift(a: pd.Series, b: pd.Series) -> tuple[float, float]:
    """Difference of means of two independent samples and its standard error."""
    (ma, sa), (mb, sb) = mean_sem(a), mean_sem(b)
    return ma - mb, math.hypot(sa, sb)


def _paired_shift(cell: pd.DataFrame, ref: pd.DataFrame, column: str, scale: float = 1.0) -> tuple[float, float, int]:
    a = broken(cell).set_index("seed")[column].astype(float) * scale
    b = broken(ref).set_index("seed")[column].astype(float) * scale
    common = a.index.intersection(b.index)
    d = (a.loc[common] - b.loc[common]).to_numpy(float)
    if len(d) < 8:
        return float("nan"), float("nan"), len(d)
    return float(d.mean()), float(d.std(ddof=1) / math.sqrt(len(d))), len(d)


def compare(root: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(summary table: one row per phase, h/D and model; shifts table: one row per phase, h/D and quantity)."""
    exp = experiments().set_index("h_over_d")
    rows, shifts = [], []
    for ph, (cell_all, ref_all) in _frames(root).items():
        n = ph.n_particles
        v0 = v0_in_d_per_tau(radius_for(ph.size, n), n)
        for h in study.H_VALUES:
            cell, ref = cell_all[cell_all["h_over_d"] == h], ref_all[ref_all["h_over_d"] == h]
            if cell.empty or ref.empty:
                continue
            ref = ref[ref["seed"].isin(cell["seed"])]  # the seeds both hold: the comparison stays paired
            base = {"phase": ph.name, "size": ph.size, "n_particles": n, "h_over_d": h_key(h),
                    "radius_over_D": radius_for(ph.size, n), "v0_over_2upsilon": v0, "seeds": len(cell),
                    "start": ph.start,
                    "overlapping_at_start": initial_overlap(n, radius_for(ph.size, n), sorted(cell["seed"].unique()),
                                                            float(cell["exclusion"].iloc[0]) if "exclusion" in cell
                                                            and pd.notna(cell["exclusion"].iloc[0]) else 0.0)}
            s_cell, s_ref = summary(cell, n, h, v0), summary(ref, n, h, v0)
            rows.append(base | {"model": f"spheres {ph.size}"} | s_cell)
            rows.append(base | {"model": "point forces"} | s_ref)
            e = exp.loc[h_key(h)] if h_key(h) in exp.index else None
            b, rb = broken(cell), broken(ref)
            eqc = equivalence_columns(b["length"].to_numpy(float), rb["length"].to_numpy(float),
                                      b["time"].to_numpy(float), rb["time"].to_numpy(float),
                                      s_cell["failed"], len(cell), s_ref["failed"], len(ref))
            lr = stats.logrank(lifetimes(cell), lifetimes(ref)).pvalue if len(b) and len(rb) else float("nan")
            cr = cell_row(cell, ref)
            pairing = paired(cell, ref) if ph.start == "uniform" else {"rho_L": float("nan"), "rho_lnT": float("nan")}
            lab_c, lab_r = b["length"] + v0 * b["time"], rb["length"] + v0 * rb["time"]
            quantities = [
                ("L_lab (lab frame, D)", *_shift(lab_c, lab_r), (e["L_over_D"] - s_ref["L_lab"]) if e is not None else 0.0,
                 _paired_shift(cell.assign(lab=cell["length"] + v0 * cell["time"]),
                               ref.assign(lab=ref["length"] + v0 * ref["time"]), "lab")),
                ("ln T", *_shift(np.log(b["time"].astype(float)), np.log(rb["time"].astype(float))),
                 (math.log(e["T_over_tau"]) - math.log(s_ref["T"])) if e is not None else 0.0,
                 _paired_shift(cell.assign(lt=np.log(cell["time"].astype(float))),
                               ref.assign(lt=np.log(ref["time"].astype(float))), "lt")),
                ("fraction kept", *_shift(b["retained"] / n, rb["retained"] / n), 1.0,
                 _paired_shift(cell, ref, "retained", 1.0 / n)),
            ]
            if math.isfinite(h):
                along_c = (b["orientation_deg"].astype(float) <= ALONG_WALL_DEG).astype(float)
                along_r = (rb["orientation_deg"].astype(float) <= ALONG_WALL_DEG).astype(float)
                target = EXPERIMENT["along_wall"] / EXPERIMENT["drops"] if h == EXPERIMENT["h_over_d"] else None
                quantities.append(("along-wall fraction", *_shift(along_c, along_r),
                                   (target - along_r.mean()) if target is not None else 0.0,
                                   (float("nan"), float("nan"), 0)))
            for name, d, se, toward, (pd_, pse, pn) in quantities:
                if ph.start != "uniform":  # other initial clouds: a seed no longer pairs a sphere drop with a point drop
                    pd_, pse, pn = float("nan"), float("nan"), 0
                shifts.append(base | {"quantity": name, "shift": d, "shift_lo95": d - DIRECTION_Z * se,
                                      "shift_hi95": d + DIRECTION_Z * se, "paired_shift": pd_,
                                      "paired_lo95": pd_ - DIRECTION_Z * pse, "paired_hi95": pd_ + DIRECTION_Z * pse,
                                      "paired_seeds": pn, "direction": direction(d, se, toward)})
            rows[-2].update({"logrank_p_vs_point": float(lr), "L_shift_pct": 100 * eqc["L_shift"],
                             "L_shift_lo90_pct": 100 * eqc["L_lo90"], "L_shift_hi90_pct": 100 * eqc["L_hi90"],
                             "T_shift_pct": 100 * eqc["T_shift"], "T_shift_lo90_pct": 100 * eqc["T_lo90"],
                             "T_shift_hi90_pct": 100 * eqc["T_hi90"], "L_equivalent": eqc["L_equivalent"],
                             "T_equivalent": eqc["T_equivalent"], "nfev_median": cr["nfev_median"],
                             "rho_L": pairing["rho_L"], "rho_lnT": pairing["rho_lnT"],
                             "complete": len(cell) >= study.SEEDS[n]})
            rows[-1].update({"nfev_median": float(pd.to_numeric(ref["nfev"], errors="coerce").median())})
            if e is not None:
                for r in rows[-2:]:
                    r["L_lab_minus_experiment_sigma"] = (r["L_lab"] - e["L_over_D"]) / math.hypot(r["L_lab_se"], e["L_over_D_err"])
                    t_se = (r["T_hi"] - r["T_lo"]) / (2 * 1.96)
                    r["T_minus_experiment_sigma"] = (r["T"] - e["T_over_tau"]) / math.hypot(t_se, e["T_over_tau_err"])
                    r["L_experiment"], r["T_experiment"] = e["L_over_D"], e["T_over_tau"]
    return pd.DataFrame(rows), pd.DataFrame(shifts)


def _fmt(v, digits=3):
    return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}g}"


def markdown(table: pd.DataFrame, shifts: pd.DataFrame, command: str) -> str:
    lines = ["# Finite size: RPY spheres against point forces, and both against the experiments", "",
             f"Written by `{command}` (solvers/studies/finite_size/report.py); stores under this directory, point "
             "forces from results/ensemble_300 (N = 700) and results/large_n/N2800, on the same seeds.", "",
             f"Margins for L and T: {margin_words()}. Direction rule (declared before the data): a shift "
             "whose two-sided 95 % interval excludes zero moves toward or away from the experiments; "
             "otherwise \"not detectably\".", ""]
    if table.empty:
        return "\n".join(lines + ["No finite-size drops stored yet."]) + "\n"
    cols = ["phase", "h_over_d", "model", "seeds", "failed", "wall_crossings", "broke", "T", "L", "L_lab",
            "L_lab_minus_experiment_sigma", "T_minus_experiment_sigma", "kept", "three_or_more", "along_wall",
            "along_wall_of", "z_at_T", "nfev_median"]
    t = table[[c for c in cols if c in table]].copy()
    lines += ["## Each model", "", markdown_table(t), ""]
    s = shifts[["phase", "h_over_d", "quantity", "shift", "shift_lo95", "shift_hi95", "paired_shift",
                "paired_lo95", "paired_hi95", "paired_seeds", "direction"]]
    lines += ["## Spheres minus point forces (same seeds)", "", markdown_table(s), ""]
    sph = table[table["model"].str.startswith("spheres")]
    e = sph[["phase", "h_over_d", "L_shift_pct", "L_shift_lo90_pct", "L_shift_hi90_pct", "L_equivalent",
             "T_shift_pct", "T_shift_lo90_pct", "T_shift_hi90_pct", "T_equivalent", "logrank_p_vs_point",
             "rho_L", "rho_lnT", "complete"]]
    lines += ["## L and T against the margins (TOST, 90 % intervals)", "", markdown_table(e), ""]
    return "\n".join(lines) + "\n"


def _ci(lo, hi, digits=2, pct=False):
    f = (lambda v: f"{100 * v:+.{digits - 1}f}") if pct else (lambda v: f"{v:+.{digits}g}")
    return f"[{f(lo)}, {f(hi)}]"


def block(table: pd.DataFrame, shifts: pd.DataFrame, root: Path) -> str:
    """The README's generated block: per phase and distance, the spheres against point forces and the
    experiments, each shift with its interval and the declared rule's word."""
    if table.empty:
        return f"No finite-size drops in `{root}` yet."
    lines = [f"Generated from `{root}` (see its `README.md`, `models.csv`, `shifts.csv`): spheres of the paper's "
             "radius rules against point forces on the same seeds, the paper's protocol otherwise. Laboratory "
             "frame with each model's own V0 (V0/(2 upsilon) = 5/(24 N a/D)); experiments: Table II at 2 mm "
             "(h/D = 1.77) and 100 mm (h/D = inf), 23 of 25 along the wall at 1.77. Shifts: spheres minus point "
             "forces, 95 % intervals; the words follow the rule declared in solvers/studies/finite_size/report.py before "
             "the data.", "",
             "| phase | h/D | a/D | seeds | spheres overlapping at t = 0 | failed (wall) sph / pt | T sph / pt (exp; sph / pt from it) | "
             "L_lab sph / pt (exp; sph / pt from it) | kept sph / pt | >= 3 frag sph / pt | along wall sph / pt (exp) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (ph, h), g in table.groupby(["phase", "h_over_d"], sort=False):
        sp, pt = g.iloc[0], g.iloc[1]
        exp_T = exp_L = ""
        if pd.notna(sp.get("T_experiment")):
            exp_T = (f" ({sp['T_experiment']:.0f}; {sp['T_minus_experiment_sigma']:+.1f} / "
                     f"{pt['T_minus_experiment_sigma']:+.1f} sigma)")
            exp_L = (f" ({sp['L_experiment']:.0f}; {sp['L_lab_minus_experiment_sigma']:+.1f} / "
                     f"{pt['L_lab_minus_experiment_sigma']:+.1f} sigma)")
        along = ""
        if pd.notna(sp.get("along_wall_of")):
            along = (f"{int(sp['along_wall'])}/{int(sp['along_wall_of'])} / {int(pt['along_wall'])}/"
                     f"{int(pt['along_wall_of'])}" + (" (23/25)" if h == "1.77" else ""))
        lines.append(f"| {ph} | {h} | {sp['radius_over_D']:.4f} | {int(sp['seeds'])} | {100 * sp['overlapping_at_start']:.0f} % | "
                     f"{int(sp['failed'])} ({int(sp['wall_crossings'])}) / "
                     f"{int(pt['failed'])} ({int(pt['wall_crossings'])}) | {sp['T']:.0f} / {pt['T']:.0f}{exp_T} | "
                     f"{sp['L_lab']:.0f} / {pt['L_lab']:.0f}{exp_L} | {sp['kept']:.3f} / {pt['kept']:.3f} | "
                     f"{int(sp['three_or_more'])}/{int(sp['three_or_more_of'])} / {int(pt['three_or_more'])}/"
                     f"{int(pt['three_or_more_of'])} | {along} |")
    lines += ["", "| phase | h/D | quantity | shift | 95 % | paired (seeds) | direction |", "|---|---|---|---|---|---|---|"]
    for _, r in shifts.iterrows():
        paired = (f"{r['paired_shift']:+.3g} {_ci(r['paired_lo95'], r['paired_hi95'], 3)} ({int(r['paired_seeds'])})"
                  if r["paired_seeds"] else "")
        lines.append(f"| {r['phase']} | {r['h_over_d']} | {r['quantity']} | {r['shift']:+.3g} | "
                     f"{_ci(r['shift_lo95'], r['shift_hi95'], 3)} | {paired} | {r['direction']} |")
    incomplete = table[table["model"].str.startswith("spheres") & ~table["complete"].astype(bool)]
    if len(incomplete):
        lines += ["", "Still filling: " + ", ".join(f"{r['phase']} h/D {r['h_over_d']} ({int(r['seeds'])} of "
                                                   f"{study.SEEDS[int(r['n_particles'])]} seeds)"
                                                   for _, r in incomplete.iterrows()) + "."]
    return "\n".join(lines)


def figure(root: Path, command: str) -> None:
    """Per distance: the break-up time's survival (Kaplan-Meier) and the fraction kept, point forces against
    each size rule at N = 700 and 2800, on the same seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = _frames(root)
    if not frames:
        return
    fig, axes = plt.subplots(2, len(study.H_VALUES), figsize=(12, 8))
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    for j, h in enumerate(study.H_VALUES):
        curves, point = [], {}
        for ph, (cell, ref) in frames.items():
            c, r = cell[cell["h_over_d"] == h], ref[ref["h_over_d"] == h]
            r = r[r["seed"].isin(c["seed"])]
            style = ":" if ph.start != "uniform" else "-" if ph.n_particles == 700 else "--"
            start = "" if ph.start == "uniform" else f", {ph.start} start"
            curves.append((f"spheres {ph.size}, N = {ph.n_particles}{start} ({len(c)} drops)", c,
                           f"C{1 + study.SIZES.index(ph.size)}", style))
            if len(r) > len(point.get(ph.n_particles, ())):  # point forces once per N, on the most seeds shared
                point[ph.n_particles] = r
        curves += [(f"point forces, N = {n} ({len(r)} drops)", r, "C0", "-" if n == 700 else "--")
                   for n, r in point.items()]
        for label, g, color, style in curves:
            if len(g) < FIGURE_MIN_DROPS:  # a cell just started: its few drops would only squash the axes
                continue
            ok = g[g["status"] >= 0]
            ev = ok["broke"].astype(bool).to_numpy()
            t = np.where(ev, ok["time"].to_numpy(float), ok["t_final"].to_numpy(float))
            x, y = kaplan_meier(t, ev)
            axes[0, j].step(x, y, where="post", ls=style, color=color, label=label)
            kept = broken(g)["retained"].to_numpy(float) / g["n_particles"].astype(float).iloc[0]
            axes[1, j].hist(kept, bins=np.linspace(0, 1, 41), histtype="step", ls=style, color=color, density=True,
                            label=label)
        axes[0, j].set(xscale="log", xlabel="T / tau", ylabel="fraction not yet broken (Kaplan-Meier)",
                       title=f"h/D = {h_key(h)}")
        axes[0, j].set_xticks([200, 300, 500, 1000, 2000, 4000])
        axes[0, j].xaxis.set_major_formatter(ScalarFormatter())
        axes[0, j].xaxis.set_minor_formatter(NullFormatter())
        axes[1, j].set(xlabel="fraction of particles kept at T (broken drops)", ylabel="density")
        for ax in axes[:, j]:
            ax.legend(fontsize=7)
    fig.suptitle("Finite-size spheres (RPY, Swan & Brady) against point forces on the same seeds", fontsize=10)
    save_figure(plt, fig, root, "finite_size.png", command)


def report(root: Path, command: str, readme: Path | None = None, write: bool = True) -> dict:
    """models.csv, shifts.csv, README.md, the figure and the balanced design's files in root (write False: none,
    for a page compared with the committed one); with readme, the study's page there, rewritten whole."""
    root = Path(root)
    table, shifts = compare(root)
    computed = balanced.tables(root)
    text = block(table, shifts, root)
    # a root with no drops has no page to read, only the block that says so
    said = answer(computed[1]) if computed else "not yet answered: no N holds the start x model design's four cells"
    page = text if table.empty else render(__package__, block=text, begin=README_MARKERS[0], end=README_MARKERS[1],
                                           answer=said, **page_context(table, shifts, computed, root))
    if not write:
        return {"models": table, "shifts": shifts, "page": page}
    root.mkdir(parents=True, exist_ok=True)
    table.to_csv(root / "models.csv", index=False)
    shifts.to_csv(root / "shifts.csv", index=False)
    (root / "README.md").write_text(markdown(table, shifts, command) + "\n![finite size](finite_size.png)\n"
                                    + markdown_footer(command))
    figure(root, command)
    effects = balanced.report(root, command, computed)  # issue 41's start x model design, where its four cells hold drops
    if readme is not None:
        write_page(readme, page, *README_MARKERS)
    return {"models": table, "shifts": shifts, "balanced_effects": effects, "page": page}
