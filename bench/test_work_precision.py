"""Work-precision: error at fixed horizons against DOP853 (rtol 1e-12) versus wall time and nfev.

Every adaptive method over rtol 1e-2 .. 1e-8 (atol = 1e-3 rtol); abm4 over dt.
N = 700 drops, free space and h/D = 1.  Error: max over particles and
components of |position - reference| in D at 10 tau and 50 tau.
Writes results/work_precision.{json,md} and results/work_precision_{time,nfev}.png,
and the cost each method pays to reach the paper's accuracy (the error of
ode113 at rtol 1e-3, the paper's setting).
"""
from __future__ import annotations

import numpy as np
import pytest

from common import control_at, publish, reference, scene
from solvers import METHODS, integrate

HORIZONS = (10.0, 50.0)
RTOLS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
DTS = (0.4, 0.2, 0.1, 0.05, 0.025, 0.0125)
FULL_RTOLS = RTOLS + (1e-9, 1e-10)
MAX_STEPS = 50_000  # a run needing more is recorded as failed (max_steps), not waited for
ROWS: list = []


def pytest_generate_tests(metafunc):
    if "level" in metafunc.fixturenames:
        full = metafunc.config.getoption("--full")
        cases = []
        for m, spec in METHODS.items():
            levels = (FULL_RTOLS if full else RTOLS) if spec.adaptive else DTS
            cases += [(m, lv) for lv in levels]
        metafunc.parametrize("method,level", cases, ids=[f"{m}-{lv:g}" for m, lv in cases])


@pytest.mark.parametrize("where", ["free", "h1"])
def test_work_precision(benchmark, method, level, where):
    ref, _ = reference(where, HORIZONS)
    sc = scene(where)
    rhs, y0 = sc.rhs(), sc.y0()
    holder = {}

    def run():
        holder["res"] = integrate(rhs, y0, (0.0, max(HORIZONS)), method, t_eval=list(HORIZONS),
                                  max_steps=MAX_STEPS, control=control_at(method, level))

    benchmark.group = f"work-precision {where}"
    benchmark.pedantic(run, rounds=1, iterations=1)
    res = holder["res"]
    row = {"method": method, "scene": where, "level": level, "adaptive": METHODS[method].adaptive,
           "status": res.status, "reason": res.reason, "message": res.message, "nfev": res.nfev,
           "seconds": benchmark.stats.stats.min}
    for k, h in enumerate(HORIZONS):
        row[f"error_{h:g}"] = float(np.abs(res.y[:, k] - ref[k]).max()) if res.status == 0 else None
    ROWS.append(row)


@pytest.fixture(scope="module", autouse=True)
def report(results_dir, request):
    yield
    if not ROWS:
        return
    cmd = "pytest bench/test_work_precision.py" + (" --full" if request.config.getoption("--full") else "")
    paper_cost = _paper_accuracy_cost(ROWS)
    lines = ["# Work-precision", "", "Error: max |position - DOP853(rtol 1e-12)| in D.", "",
             "| scene | method | rtol or dt | status | nfev | seconds | error @10 tau | error @50 tau |",
             "|---|---|---|---|---|---|---|---|"]
    fmt = (lambda v: "" if v is None else f"{v:.2e}")
    for r in sorted(ROWS, key=lambda r: (r["scene"], r["method"], -r["level"])):
        lines.append(f"| {r['scene']} | {r['method']} | {r['level']:g} | {r['reason']} | {r['nfev']} | "
                     f"{r['seconds']:.2f} | {fmt(r['error_10'])} | {fmt(r['error_50'])} |")
    lines += ["", "## Cost to reach the paper's accuracy", "",
              "Target: the error at 10 tau of ode113 at rtol 1e-3 (the paper's setting). For each method, the "
              "cheapest run of the sweep whose error is at or below it.", "",
              "| scene | target error | method | setting | nfev | seconds |", "|---|---|---|---|---|---|"]
    for r in paper_cost:
        lines.append(f"| {r['scene']} | {r['target']:.2e} | {r['method']} | {r['level']} | {r['nfev']} | "
                     f"{r['seconds']} |")
    publish(results_dir, "work_precision",
            {"horizons_tau": HORIZONS, "rows": ROWS, "cost_to_paper_accuracy": paper_cost}, lines, cmd)
    _charts(ROWS, results_dir, cmd)


def _paper_accuracy_cost(rows):
    out = []
    for where in sorted({r["scene"] for r in rows}):
        target = [r["error_10"] for r in rows if r["scene"] == where and r["method"] == "ode113"
                  and r["level"] == 1e-3 and r["error_10"] is not None]
        if not target:
            continue
        for m in METHODS:
            ok = [r for r in rows if r["scene"] == where and r["method"] == m and r["error_10"] is not None
                  and r["error_10"] <= target[0]]
            best = min(ok, key=lambda r: r["seconds"]) if ok else None
            out.append({"scene": where, "target": target[0], "method": m,
                        "level": f"{best['level']:g}" if best else "not reached in the sweep",
                        "nfev": best["nfev"] if best else "", "seconds": round(best["seconds"], 3) if best else ""})
    return out


def _charts(rows, results_dir, cmd):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for xkey, fname, xlabel in (("seconds", "work_precision_time.png", "wall time [s]"),
                                ("nfev", "work_precision_nfev.png", "right-hand-side evaluations")):
        fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
        for i, where in enumerate(("free", "h1")):
            for j, h in enumerate((10, 50)):
                ax = axes[i, j]
                for m in METHODS:
                    pts = sorted((r[xkey], r[f"error_{h}"]) for r in rows
                                 if r["scene"] == where and r["method"] == m and r[f"error_{h}"] is not None)
                    fails = [r for r in rows if r["scene"] == where and r["method"] == m and r["status"] < 0]
                    if pts:
                        x, e = np.array(pts).T
                        ax.loglog(x, np.maximum(e, 1e-16), "o-", label=m)
                    for r in fails:
                        ax.plot(r[xkey], 1.0, "x", color="k")
                ax.set_title(f"{'free space' if where == 'free' else 'h/D = 1'}, error at {h} tau", fontsize=9)
                ax.set_xlabel(xlabel)
                ax.set_ylabel("max position error [D]")
                ax.grid(True, which="both", alpha=0.3)
                ax.legend(fontsize=7)
        fig.suptitle("Work-precision, N = 700 (x at error 1: failed run)", fontsize=10)
        fig.text(0.01, 0.005, cmd, fontsize=7)
        fig.tight_layout()
        fig.savefig(results_dir / fname, dpi=110)
        plt.close(fig)
