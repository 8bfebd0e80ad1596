"""Figures of the comparison beyond Table IV: fragment orientation against h, and migration z(t) from the wall."""
from __future__ import annotations

import math

import numpy as np

from .breakup import PATH_DT
from .comparison import ALONG_WALL_NULL, paths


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
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "orientation.png", dpi=120)
    plt.close(fig)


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
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "migration.png", dpi=120)
    plt.close(fig)


def survival_figure(df, out_dir, command):
    """Kaplan-Meier: fraction of drops not yet destabilized against t, per h/D (censored at T_k)."""
    from .claims import kaplan_meier, survival_frame

    sf = survival_frame(df)
    hs = sorted(set(sf["h_over_d"]), reverse=True)
    if not hs:
        return
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, h in enumerate(hs):
        g = sf[sf["h_over_d"] == h]
        t, s = kaplan_meier(g["t"], g["event"])
        colour = plt.cm.viridis(k / max(1, len(hs) - 1))
        ax.step(np.append(t, g["t"].max()), np.append(s, s[-1]), where="post", color=colour,
                label=f"h/D = {'inf' if not math.isfinite(h) else f'{h:g}'} ({len(g)})")
    ax.set_xscale("log")
    ax.set_xlabel("t / tau")
    ax.set_ylabel("fraction not yet destabilized (Kaplan-Meier)")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=7, ncol=2)
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(out_dir / "survival.png", dpi=120)
    plt.close(fig)
