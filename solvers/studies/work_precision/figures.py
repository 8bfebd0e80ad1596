"""The statistical work-precision study's charts: the shifts against cost with the declared margins, and the
detail figure (detectability bands, failures, the one-trajectory contrast)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from .cells import BY_NAME, CELLS, REFERENCE, TRAJECTORY_SCENES, TRAJECTORY_WORK_PRECISION
from ...report.equivalence import MARGIN_LENGTH, MARGIN_TIME
from ...report.figures import _plt, save_figure

def _trajectory_rows(path: Path = TRAJECTORY_WORK_PRECISION) -> pd.DataFrame:
    """The trajectory sweep's rows for the study's methods (empty where the sweep has not been published)."""
    if not Path(path).exists():
        return pd.DataFrame()
    rows = pd.DataFrame(json.loads(Path(path).read_text())["rows"])
    return rows[rows["method"].isin({c.method for c in CELLS}) & (rows["status"] >= 0)]


def _chart(table: pd.DataFrame, path: Path, command: str) -> None:
    """The figure for a talk: per distance, the shifts of T and L against cost with their 90 % intervals and
    the declared margins (the TOST the verdicts use), a filled marker where the cell is equivalent at that
    distance; the failures only where some drop failed.  The detectability bands, every failure panel and
    the one-trajectory contrast are in the detail figure."""
    plt = _plt()

    hs = list(dict.fromkeys(table["h_over_d"]))
    lossy = [h for h in hs if int(table.loc[(table["h_over_d"] == h) & (table["cell"] != REFERENCE), "failed"].sum())]
    columns = len(hs) + (1 if lossy else 0)
    fig, axes = plt.subplots(2, columns, figsize=(5.2 * columns, 8.2), squeeze=False)
    methods = sorted({BY_NAME[c].method for c in table["cell"] if c in BY_NAME})
    for j, h in enumerate(hs):
        t = table[(table["h_over_d"] == h) & (table["cell"] != REFERENCE)]
        for i, (q, margin, label) in enumerate((("T", MARGIN_TIME, "shift of T (exp mean ln T) [%]"),
                                                ("L", MARGIN_LENGTH, "shift of mean (L - V0 T)/D [%]"))):
            ax = axes[i, j]
            for k, m, prec, style, g in _method_lines(t, methods):
                y, lo, hi = (100 * g[f"{q}_{c}"] for c in ("shift", "lo90", "hi90"))
                ax.errorbar(g["nfev_median"], y, [y - lo, hi - y], fmt=style, color=f"C{k}", capsize=3,
                            mfc="white", label=f"{m} ({prec}); hollow: not equivalent")
                eq = g["equivalent"].astype(bool).to_numpy()
                ax.plot(g["nfev_median"][eq], y[eq], style[0], color=f"C{k}", zorder=3)  # filled: equivalent here
                _label_cells(ax, g, y, k, below=prec == "float64")
            ref = table[(table["h_over_d"] == h) & (table["cell"] == REFERENCE)]
            if not ref.empty:
                ax.plot(ref["nfev_median"], [0.0], "k*", ms=10, label=f"reference ({BY_NAME[REFERENCE].method} "
                        f"{BY_NAME[REFERENCE].label}, {BY_NAME[REFERENCE].precision})")
            for sign in (-1, 1):
                ax.axhline(sign * 100 * margin, color="k", ls="--", lw=1,
                           label="declared margin (equivalence.py)" if sign > 0 else None)
            ax.axhline(0, color="k", lw=0.6)
            ax.set_xscale("log")
            ax.set_xlabel("cost per drop: median velocity evaluations")
            ax.set_ylabel(label)
            ax.set_title(f"h/D = {h}: 90 % intervals, margin +-{100 * margin:g} %; filled = equivalent (TOST)",
                         fontsize=9)
    clean = [str(h) for h in hs if h not in lossy]
    for i, h in enumerate(lossy[:2]):  # the extra column holds two; the study has two distances
        _failure_panel(axes[i, -1], table[table["h_over_d"] == h], methods, h)
        axes[i, -1].set_title(f"h/D = {h}: drops lost to numerical failures"
                              + (f" (none at h/D = {', '.join(clean)})" if clean else ""), fontsize=9)
    if len(lossy) == 1:  # the free corner takes the legend
        handles, labels = axes[1, 0].get_legend_handles_labels()
        axes[1, -1].axis("off")
        axes[1, -1].legend(handles, labels, loc="center", fontsize=8)
    else:
        axes[1, 0].legend(fontsize=7)
    save_figure(plt, fig, Path(path).parent, Path(path).name,
                command + "  (detail: statistical_work_precision_detail.png)")


def _detail_chart(table: pd.DataFrame, path: Path, command: str) -> None:
    """Every panel: the shifts with their 95 % intervals and the detectability bands, the failures at each
    distance, and one trajectory's error against cost for contrast."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hs = list(dict.fromkeys(table["h_over_d"]))
    traj = _trajectory_rows()
    columns = len(hs) + (1 if not traj.empty else 0)
    # rows: the T and L shifts, then the drops lost to a numerical failure (what the verdicts turn on at h/D = 1)
    fig, axes = plt.subplots(3, columns, figsize=(6 * columns, 11.5), squeeze=False)
    methods = sorted({BY_NAME[c].method for c in table["cell"] if c in BY_NAME})
    for j, h in enumerate(hs):
        t = table[(table["h_over_d"] == h) & (table["cell"] != REFERENCE)]
        for i, (q, lo, hi, band, label) in enumerate((
                ("time_shift_pct", "time_shift_ci_low_pct", "time_shift_ci_high_pct", "detectable_time_pct",
                 "shift of T (exp mean ln T) [%]"),
                ("length_shift_pct", None, None, "detectable_length_pct", "shift of mean (L - V0 T)/D [%]"))):
            ax = axes[i, j]
            for k, m, prec, style, g in _method_lines(t, methods):
                err = ([g[q] - g[lo], g[hi] - g[q]] if lo else g["length_shift_ci_pct"])
                ax.errorbar(g["nfev_median"], g[q], err, fmt=style, color=f"C{k}", capsize=3, label=f"{m} ({prec})")
                _label_cells(ax, g, g[q], k)
            ref = table[(table["h_over_d"] == h) & (table["cell"] == REFERENCE)]
            if not ref.empty:  # where the reference sits: the cost a cheaper setting is weighed against
                ax.plot(ref["nfev_median"], [0.0], "k*", ms=10, label=f"reference ({BY_NAME[REFERENCE].method} "
                        f"{BY_NAME[REFERENCE].label}, {BY_NAME[REFERENCE].precision})")
            for column, shade, what in ((f"family_{band}", "0.95", "seen by the verdict half the time"),
                                        (f"min_{band}", "0.88", "minimum detectable shift (2 sigma)")):
                width = float(table[(table["h_over_d"] == h)][column].median())
                ax.axhspan(-width, width, color=shade, label=what)
            ax.axhline(0, color="k", lw=0.8)
            ax.set_xscale("log")
            ax.set_xlabel("cost per drop: median velocity evaluations")
            ax.set_ylabel(label)
            ax.set_title(f"h/D = {h}", fontsize=9)
        _failure_panel(axes[2, j], table[table["h_over_d"] == h], methods, h)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if not traj.empty:
        _trajectory_panels(axes[:2, -1], traj, methods)
        axes[2, -1].axis("off")  # the legend of the study's panels goes in the free corner
        axes[2, -1].legend(handles, labels, loc="center", fontsize=8)
    else:
        axes[0, 0].legend(fontsize=7)
    fig.text(0.01, 0.005, command, fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _method_lines(rows: pd.DataFrame, methods: list[str]):
    """(colour index, method, precision, line style, its cells sorted by cost): one line per method and precision."""
    for k, m in enumerate(methods):
        for prec, style in (("mixed", "o-"), ("float64", "s--")):
            g = rows[[BY_NAME[c].method == m and BY_NAME[c].precision == prec for c in rows["cell"]]]
            if not g.empty:
                yield k, m, prec, style, g.sort_values("nfev_median")


def _label_cells(ax, g: pd.DataFrame, y, k: int, below: bool = False) -> None:
    """Each point labelled with its cell's rtol or dt (below it, for the second precision of a method, so
    that two cells at nearly one cost do not print over each other)."""
    for x, yy, c in zip(g["nfev_median"], y, g["cell"]):
        ax.annotate(BY_NAME[c].label, (x, yy), xytext=(4, -9 if below else 3), textcoords="offset points",
                    fontsize=6, color=f"C{k}")


def _failure_panel(ax, rows: pd.DataFrame, methods: list[str], h) -> None:
    """Per cell the percentage of drops lost to a numerical failure, with its exact (Clopper-Pearson) 95 %
    interval, against cost; the reference as a star."""
    from scipy import stats

    def pct(r):
        n, k = int(r["drops"]), int(r["failed"])
        ci = stats.binomtest(k, n).proportion_ci(0.95) if n else None
        return 100 * k / n if n else float("nan"), (100 * ci.low, 100 * ci.high) if ci else (float("nan"),) * 2

    for k, _, _, style, g in _method_lines(rows[rows["cell"] != REFERENCE], methods):
        got = [pct(r) for _, r in g.iterrows()]
        y = np.array([v for v, _ in got])
        err = np.array([[v - lo, hi - v] for v, (lo, hi) in got]).T
        ax.errorbar(g["nfev_median"], y, err, fmt=style, color=f"C{k}", capsize=3)
        _label_cells(ax, g, y, k)
    ref = rows[rows["cell"] == REFERENCE]
    if not ref.empty:
        v, (lo, hi) = pct(ref.iloc[0])
        ax.errorbar(ref["nfev_median"], [v], [[v - lo], [hi - v]], fmt="k*", ms=10, capsize=3)
    ax.set_xscale("log")
    ax.set_ylim(bottom=0)
    ax.set_xlabel("cost per drop: median velocity evaluations")
    ax.set_ylabel("drops lost to a numerical failure [%] (95 %)")
    ax.set_title(f"h/D = {h}", fontsize=9)


def _trajectory_panels(axes, traj: pd.DataFrame, methods: list[str]) -> None:
    """For contrast: one trajectory's position error against cost, at the study's two distances."""
    from matplotlib.ticker import NullFormatter

    levels = {(c.method, c.level) for c in CELLS}
    for ax, (h, where) in zip(axes, TRAJECTORY_SCENES.items()):
        for k, m in enumerate(methods):
            g = traj[(traj["method"] == m) & (traj["scene"] == where)].sort_values("nfev")
            if g.empty:
                continue
            ax.plot(g["nfev"], g["error_50"], "o-", color=f"C{k}", label=f"{m}: at 50 tau")
            ax.plot(g["nfev"], g["error_10"], "^:", color=f"C{k}", ms=4, label=f"{m}: at 10 tau")
            for x, y, lv in zip(g["nfev"], g["error_50"], g["level"]):
                if (m, lv) in levels:  # the settings the study runs
                    ax.annotate(f"{lv:g}", (x, y), xytext=(4, 3), textcoords="offset points", fontsize=6,
                                color=f"C{k}")
        ax.axhline(1.0, color="k", lw=0.8, ls="--")  # one drop diameter: the trajectory is lost
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # a span under a decade labels its minor ticks, overlapping
        ax.set_yscale("log")
        ax.set_xlabel("velocity evaluations to 50 tau (one trajectory, seed 0)")
        ax.set_ylabel("max position error against DOP853 rtol 1e-12 [D]")
        ax.set_title(f"for contrast, one trajectory: h/D = {h} (pytest bench/test_work_precision.py)", fontsize=9)
        ax.legend(fontsize=6)
