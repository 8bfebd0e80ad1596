"""The report's figures: L and T against h, the drop statistics, the detector variants, orientation, migration, survival."""
from __future__ import annotations

import math

import numpy as np

from ..breakup import PATH_DT
from .comparison import ALONG_WALL_NULL, broken, paths
from .statistics import KM_CONFIDENCE, inv_h, kaplan_meier, kaplan_meier_band, survival_frame
from .markdown import h_key
from . import paper


def save_figure(plt, fig, out_dir, name: str, command: str) -> None:
    """Every figure ends the same way: the command that made it in small print, then the file."""
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / name, dpi=120)
    plt.close(fig)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def orientation_figure(table, out_dir, command):
    """Fraction of centre lines along the wall per h/D with 95 % intervals, the null 1/3, the experiments' 23/25."""
    plt = _plt()
    sim = table[table["source"] == "simulation"].reset_index(drop=True)
    exp = table[table["source"] == "experiment"]
    fig, ax = plt.subplots(figsize=(7, 4))
    xs = np.arange(len(sim))
    ax.errorbar(xs, sim["fraction"], [sim["fraction"] - sim["ci_low"], sim["ci_high"] - sim["fraction"]], fmt="o",
                capsize=3, label="simulation (point particles)")
    for _, r in exp.iterrows():
        at = [i for i, h in enumerate(sim["h_over_d"]) if h == r["h_over_d"]]
        x = (at[0] + 0.15) if at else len(sim)
        ax.errorbar([x], [r["fraction"]], [[r["fraction"] - r["ci_low"]], [r["ci_high"] - r["fraction"]]], fmt="s",
                    color="C3", capsize=3, label=f"experiments, h/D = {r['h_over_d']} ({int(r['along_wall'])}/"
                                                 f"{int(r['drops'])})")
    ax.axhline(ALONG_WALL_NULL, color="k", ls="--", lw=1, label="random orientation (1/3)")
    ax.set_xticks(xs, sim["h_over_d"])
    ax.set_xlabel("h/D at the start")
    ax.set_ylabel("fraction with centre line within 30 deg of the wall")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8)
    save_figure(plt, fig, out_dir, "orientation.png", command)


def migration_figure(df, out_dir, command):
    """z(t)/D of the body centroid per starting h/D: median and interquartile band over drops, to break-up."""
    if "z_path" not in df:
        return
    hs = sorted({float(h) for h in df["h_over_d"] if math.isfinite(float(h))}, reverse=True)
    if not hs:
        return
    plt = _plt()
    t_end = max((p[-1][0] for p in df["z_path"] if isinstance(p, list) and p), default=0.0)
    grid = np.arange(0.0, t_end + PATH_DT, PATH_DT)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    drawn = 0
    for k, h in enumerate(hs):
        z = paths(df, h, grid)
        alive = np.sum(np.isfinite(z), axis=0)
        keep = alive >= max(3, 0.25 * len(z))  # drop the late times where few drops are still running
        if not keep.any():
            continue
        with np.errstate(all="ignore"):
            med = np.nanmedian(z[:, keep], axis=0)
            lo, hi = (np.nanpercentile(z[:, keep], q, axis=0) for q in (25, 75))
        colour = plt.cm.viridis(k / max(1, len(hs) - 1))  # one colour per h, far (dark) to near (light)
        ax.plot(grid[keep], med, color=colour, label=f"h/D = {h:g}")
        ax.fill_between(grid[keep], lo, hi, color=colour, alpha=0.15)
        drawn += 1
    if not drawn:  # too few drops at every h to draw a median
        plt.close(fig)
        return
    ax.set_yscale("log")
    ax.set_xlabel("t / tau (each drop until its confirmed break-up or T_k)")
    ax.set_ylabel("body centroid's distance from the wall, z / D")
    ax.set_title("Migration away from the wall: median and interquartile band (shown while >= 25 % of drops run)",
                 fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    save_figure(plt, fig, out_dir, "migration.png", command)


def survival_curve(ax, g, colour, label: str) -> None:
    """One Kaplan-Meier step curve of a survival_frame's rows (censored at T_k), held flat to the last time."""
    t, s = kaplan_meier(g["t"], g["event"])
    ax.step(np.append(t, g["t"].max()), np.append(s, s[-1]), where="post", color=colour, label=label)


def survival_axes(ax) -> None:
    """The axes every survival figure shares."""
    ax.set_xscale("log")
    ax.set_xlabel("t / tau")
    ax.set_ylabel("fraction not yet destabilized (Kaplan-Meier)")
    ax.set_ylim(0, 1.02)


def survival_figure(df, out_dir, command):
    """Kaplan-Meier per h/D as small multiples, each with its 95 % pointwise band, the farthest distance drawn
    thin in every other panel for reference (censored at T_k); one curve per panel, so no shade has to be told
    from another."""
    sf = survival_frame(df)
    hs = sorted(set(sf["h_over_d"]), reverse=True)
    if not hs:
        return
    plt = _plt()
    cols = min(4, len(hs))
    rows = math.ceil(len(hs) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 2.6 * rows + 0.6), sharex=True, sharey=True,
                             squeeze=False)
    curves = {h: kaplan_meier_band(sf.loc[sf["h_over_d"] == h, "t"], sf.loc[sf["h_over_d"] == h, "event"])
              for h in hs}
    t_end = float(sf["t"].max())
    far = hs[0]
    for ax, h in zip(axes.flat, hs):
        g = sf[sf["h_over_d"] == h]
        if h != far:
            t, s, _, _ = curves[far]
            ax.step(np.append(t, t_end), np.append(s, s[-1]), where="post", color="0.6", lw=0.9,
                    label=f"h/D = {h_key(far)}")
        t, s, lo, hi = curves[h]
        ax.fill_between(np.append(t, t_end), np.append(lo, lo[-1]), np.append(hi, hi[-1]), step="post",
                        color="C0", alpha=0.25, lw=0)
        ax.step(np.append(t, t_end), np.append(s, s[-1]), where="post", color="C0", label=f"h/D = {h_key(h)}")
        ax.set_title(f"h/D = {h_key(h)}: {len(g)} drops, {int((~g['event']).sum())} censored", fontsize=8)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(plt.NullFormatter())  # decades only: minor labels collide in a small panel
        ax.set_ylim(0, 1.02)
        if h != far and ax is axes.flat[1]:
            ax.legend(fontsize=7, loc="lower left")
    for ax in axes.flat[len(hs):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t / tau")
    for ax in axes[:, 0]:
        ax.set_ylabel("not yet destabilized")
    fig.suptitle(f"Kaplan-Meier per h/D with its {100 * KM_CONFIDENCE:g} % pointwise band (Greenwood); grey: "
                 f"h/D = {h_key(far)}, for comparison", fontsize=9)
    save_figure(plt, fig, out_dir, "survival.png", command)


def fits_figure(t4, linearity, paper_fits, out_dir, command):
    """L, T and ln T against D/h: our rows and the paper's, our weighted line and quadratic (h >= D), the paper's line."""
    ok = t4[t4["n_broke"] > 1]
    if ok["h_over_d"].nunique() < 4 or linearity.empty:
        return
    plt = _plt()
    x = ok["h_over_d"].map(inv_h)
    grid = np.linspace(0.0, max(1.0, float(x.max())), 200)
    fitted = grid <= 1.0 + 1e-12
    paper_line = paper_fits.set_index("fit")
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.3))
    for ax, (q, label) in zip(axes, (("length", "(L - V0 T)/D"), ("time", "T/tau"), ("ln_time", "ln T/tau"))):
        ax.errorbar(x, ok[q], ok[f"{q}_err"], fmt="o", capsize=3, label=f"this suite ({int(ok['n_broke'].median())} "
                                                                          "broken drops/row, median)")
        if f"{q}_paper" in ok:
            ax.errorbar(x + 0.012, ok[f"{q}_paper"], ok[f"{q}_err_paper"], fmt="s", mfc="none", capsize=3,
                        label="paper (Table IV)")
        lin = linearity[linearity["quantity"].str.startswith(label)]  # T/tau has no line of its own (ln T's)
        if len(lin):
            r = lin.iloc[0]
            ax.plot(grid[fitted], r["intercept"] + r["slope"] * grid[fitted], color="C0",
                    label=f"line, h >= D (chi2/dof {r['chi2_dof_linear']:.2f})")
            ax.plot(grid[fitted], r["quadratic_intercept"] + r["quadratic_linear_term"] * grid[fitted]
                    + r["quadratic"] * grid[fitted] ** 2, color="C0", ls=":",
                    label=f"quadratic (p of the x^2 term {r['p_quadratic']:.2g})")
        if q == "length" and "simulation_length_vs_inverse_h" in paper_line.index:
            pf = paper_line.loc["simulation_length_vs_inverse_h"]
            ax.plot(grid[fitted], pf["intercept"] + pf["slope"] * grid[fitted], color="C1", ls="--",
                    label=f"paper's line ({pf['intercept']:g} {pf['slope']:+g} D/h)")
        ax.set_xlabel("D/h (0: no wall)")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    fig.suptitle("Destabilization length and time against the inverse distance from the wall", fontsize=10)
    save_figure(plt, fig, out_dir, "fits_vs_inverse_h.png", command)


def lntime_histograms_figure(df, skew, out_dir, command):
    """ln T per h/D on one page, each with the normal of the same mean and SD, and both skewnesses."""
    b = broken(df)
    hs = sorted(set(b["h_over_d"].astype(float)), reverse=True)
    if len(hs) < 2:
        return
    plt = _plt()
    cols = 4
    rows = math.ceil(len(hs) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 2.6 * rows), sharex=True, squeeze=False)
    lt_all = np.log(b["time"].astype(float))
    bins = np.linspace(lt_all.min(), lt_all.max(), 25)
    sk = skew.set_index("h_over_d") if len(skew) else None
    for ax, h in zip(axes.flat, hs):
        lt = np.log(b.loc[np.isclose(b["h_over_d"].astype(float), h), "time"].astype(float))  # isclose(inf, inf)
        ax.hist(lt, bins=bins, density=True, color="C0", alpha=0.7)
        if len(lt) > 2:
            g = np.linspace(bins[0], bins[-1], 200)
            m, s = float(lt.mean()), float(lt.std(ddof=1))
            ax.plot(g, np.exp(-0.5 * ((g - m) / s) ** 2) / (s * math.sqrt(2 * math.pi)), color="k", lw=1)
        key = "inf" if not math.isfinite(h) else f"{h:g}"
        title = f"h/D = {key} ({len(lt)})"
        if sk is not None and key in sk.index:
            title += f"; skew T {sk.loc[key, 'skew_T']:.1f}, ln T {sk.loc[key, 'skew_lnT']:.1f}"
        ax.set_title(title, fontsize=8)
    for ax in axes.flat[len(hs):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("ln T/tau")
    fig.suptitle("ln T per h/D over broken drops, with the normal of the same mean and SD", fontsize=10)
    save_figure(plt, fig, out_dir, "lntime_histograms.png", command)


def retention_orientation_figure(retained, orient, out_dir, command):
    """Retained fraction and along-the-wall fraction against D/h, with errors; the null and the experiments beside."""
    rows = retained[~retained["h_over_d"].astype(str).str.startswith("fit")] if len(retained) else retained
    if len(rows) < 2:
        return
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    x = rows["h_over_d"].map(inv_h)
    axes[0].errorbar(x, rows["retained_fraction"], rows["retained_fraction_err"], fmt="o", capsize=3)
    axes[0].set_xlabel("D/h (0: no wall)")
    axes[0].set_ylabel("particles retained at T / N (mean, SEM)")
    sim = orient[orient["source"] == "simulation"] if len(orient) else orient
    if len(sim):
        xs = sim["h_over_d"].map(inv_h)
        axes[1].errorbar(xs, sim["fraction"], [sim["fraction"] - sim["ci_low"], sim["ci_high"] - sim["fraction"]],
                         fmt="o", capsize=3, label="simulation")
        for _, r in orient[orient["source"] == "experiment"].iterrows():
            axes[1].errorbar([inv_h(r["h_over_d"])], [r["fraction"]],
                             [[r["fraction"] - r["ci_low"]], [r["ci_high"] - r["fraction"]]], fmt="s", color="C3",
                             capsize=3, label=f"experiments ({int(r['along_wall'])}/{int(r['drops'])})")
        axes[1].axhline(ALONG_WALL_NULL, color="k", ls="--", lw=1, label="random orientation (1/3)")
        axes[1].set_ylim(0, 1.02)
        axes[1].set_xlabel("D/h at the start (0: no wall)")
        axes[1].set_ylabel("centre line within 30 deg of the wall (95 % CI)")
        axes[1].legend(fontsize=8)
    save_figure(plt, fig, out_dir, "retention_orientation_vs_h.png", command)


def blocks_figure(block_rows, t4, out_dir, command):
    """Each block of 30 drops per h/D beside the whole ensemble and the paper: the scatter of a 30-drop ensemble."""
    if block_rows.empty or block_rows["block"].nunique() < 2:
        return
    plt = _plt()
    hs = [h for h in t4["h_over_d"] if h in set(block_rows["h_over_d"])]
    whole = t4.set_index("h_over_d").loc[hs]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.3))
    xs = np.arange(len(hs))
    for ax, q, label in ((axes[0], "length", "mean (L - V0 T)/D"),
                         (axes[1], "time", "T/tau, geometric mean exp(mean ln T), as Table IV")):
        for i, h in enumerate(hs):
            g = block_rows[block_rows["h_over_d"] == h]
            ax.plot(np.full(len(g), i) + np.linspace(-0.2, 0.2, len(g)), g[q], "o", color="0.55", ms=4,
                    label="one block of 30 seeds" if i == 0 else None)
        ax.errorbar(xs, whole[q], whole[f"{q}_err"], fmt="_", color="C0", ms=18, mew=2, capsize=4,
                    label="the whole store")
        if f"{q}_paper" in whole:
            ax.errorbar(xs + 0.3, whole[f"{q}_paper"], whole[f"{q}_err_paper"], fmt="s", mfc="none", color="C1",
                        capsize=3, label="paper (30 seeds)")
        ax.set_xticks(xs, hs)
        ax.set_xlabel("h/D")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    fig.suptitle("How far one 30-drop ensemble sits from the whole: every block of 30 seeds per h/D", fontsize=10)
    save_figure(plt, fig, out_dir, "blocks.png", command)


def _sensitivity_figure(sens, out_dir, command):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hs = list(dict.fromkeys(sens["h_over_d"]))
    names = list(dict.fromkeys(sens["variant"]))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for ax, q in zip(axes, ("length", "time")):
        for k, name in enumerate(names):
            v = sens[sens["variant"] == name].set_index("h_over_d").reindex(hs)
            ax.plot(np.arange(len(hs)) + 0.06 * (k - len(names) / 2), v[f"{q}_shift_sigma"], "o-", ms=4,
                    label=name)
        ax.axhspan(-1, 1, color="0.9")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(range(len(hs)), hs)
        ax.set_xlabel("h/D")
        ax.set_title(f"shift of {'(L - V0 T)/D' if q == 'length' else 'T/tau'} [main error bars]", fontsize=9)
    axes[0].set_ylabel("(variant - main) / error of main")
    axes[1].legend(fontsize=7, ncol=2)
    save_figure(plt, fig, out_dir, "detector_sensitivity.png", command)


def report_figures(df, t4, sens, extra, out_dir, command) -> None:
    """Every figure of a store's report, into out_dir."""
    _figures(df, t4, out_dir, command)
    if not sens.empty:
        _sensitivity_figure(sens, out_dir, command)
    if not extra["orientation"].empty:
        orientation_figure(extra["orientation"], out_dir, command)
    migration_figure(df, out_dir, command)
    survival_figure(df, out_dir, command)
    if "linearity" in extra:
        fits_figure(t4, extra["linearity"], paper.table("fits"), out_dir, command)
    if "skewness" in extra:
        lntime_histograms_figure(df, extra["skewness"], out_dir, command)
    if "blocks" in extra:
        blocks_figure(extra["blocks"], t4, out_dir, command)
    if "retained" in extra and "orientation" in extra:
        retention_orientation_figure(extra["retained"], extra["orientation"], out_dir, command)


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
        if len(finite):  # a wall-free store has no h axis to scale
            ax.set_xscale("log")
        ax.set_xlabel("h/D")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    fig.suptitle("Destabilization length and time against distance from the wall", fontsize=10)
    save_figure(plt, fig, out_dir, "length_time_vs_h.png", command)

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
    save_figure(plt, fig, out_dir, "drop_statistics.png", command)
