"""Cost of each method at the paper's tolerances on one N = 700 drop: nfev, steps, seconds per tau.

Writes results/integrator_cost.{json,md}.  abm4 has no tolerance: it runs at
dt = 0.1 tau, the largest power-of-two-ish step that its stability sweep in
test_stability.py shows safe on these drops.
"""
from __future__ import annotations

import pytest

from common import paper_control, publish, scene
from solvers import METHODS, integrate

HORIZON = 20.0
ABM4_DT = 0.1
ROWS: list = []


@pytest.mark.parametrize("where", ["free", "h1"])
@pytest.mark.parametrize("method", list(METHODS))
def test_cost_at_paper_tolerance(benchmark, method, where):
    sc = scene(where)
    rhs, y0 = sc.rhs(), sc.y0()
    rhs(0.0, y0)  # JIT warm
    control = paper_control(method, ABM4_DT)
    holder = {}

    def run():
        holder["res"] = integrate(rhs, y0, (0.0, HORIZON), method, control)

    benchmark.group = f"integrator cost {where}"
    benchmark.pedantic(run, rounds=1, iterations=1)
    res = holder["res"]
    ROWS.append({"method": method, "scene": where, **control.options(), "status": res.status, "reason": res.reason,
                 "nfev": res.nfev, "nsteps": res.nsteps, "nfailed": res.nfailed,
                 "nfev_per_tau": res.nfev / HORIZON, "seconds_per_tau": benchmark.stats.stats.min / HORIZON})


@pytest.fixture(scope="module", autouse=True)
def report(results_dir):
    yield
    if not ROWS:
        return
    cmd = "pytest bench/test_integrator_cost.py"
    lines = ["# Integrator cost at the paper's tolerances", "",
             f"One drop (N = 700, seed 0) from t = 0 to {HORIZON:g} tau; adaptive methods at rtol 1e-3, atol 1e-6; "
             f"abm4 at dt = {ABM4_DT} tau.", "",
             "| scene | method | status | nfev | steps | failed steps | nfev / tau | seconds / tau |",
             "|---|---|---|---|---|---|---|---|"]
    for r in sorted(ROWS, key=lambda r: (r["scene"], r["method"])):
        lines.append(f"| {r['scene']} | {r['method']} | {r['reason']} | {r['nfev']} | {r['nsteps']} | "
                     f"{r['nfailed']} | {r['nfev_per_tau']:.1f} | {r['seconds_per_tau']:.4f} |")
    publish(results_dir, "integrator_cost", {"horizon_tau": HORIZON, "n_particles": 700, "rows": ROWS}, lines,
            cmd)
