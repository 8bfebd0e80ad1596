"""Where one drop's time goes: kernel, integrator overhead, break-up detector, store I/O (cProfile).

Writes results/profile.{json,md}.  The right-hand side and the detector must
be small beside the kernel; this measures it on a full drop at the paper's
settings (N = 700, ode113 at rtol 1e-3, snapshots every 2 tau).
"""
from __future__ import annotations

import cProfile
import os
import math
import pstats
import time

import pytest
from common import publish

from solvers.ensemble import DropSpec, run_drop
from solvers.kernels import PRECISIONS
from solvers.scene import Scene
from solvers.ensemble.store import Store

CASES = {"free": math.inf, "h2.5": 2.5}
ROWS: list = []


def _cum(stats, pred):
    return sum(v[3] for k, v in stats.stats.items() if pred(k))


@pytest.mark.parametrize("where", sorted(CASES))
@pytest.mark.parametrize("sensitivity", [False, True], ids=["main-detector", "with-variants"])
@pytest.mark.parametrize("precision", PRECISIONS)
def test_profile_one_drop(where, sensitivity, precision, tmp_path):
    spec = DropSpec(Scene(700, CASES[where], seed=0), sensitivity=sensitivity, precision=precision)
    run_drop(DropSpec(Scene(20, CASES[where], seed=0, t_max=4.0), precision=precision))  # JIT warm-up outside
    prof = cProfile.Profile()
    start = time.perf_counter()
    prof.enable()
    rec = run_drop(spec)
    Store(tmp_path).write(rec)
    prof.disable()
    total = time.perf_counter() - start
    st = pstats.Stats(prof)
    # the velocity sum's call: the backend's pair sum (solvers/mobility/cpu.py), as the interface runs it
    kernel = _cum(st, lambda k: k[2] == "__call__" and k[0].endswith(os.path.join("mobility", "cpu.py")))
    line = _detector_line(sensitivity)
    detector = _cum(st, lambda k: k[0].endswith("breakup.py") and k[1] == line)
    io = _cum(st, lambda k: k[2] == "write" and k[0].endswith("store.py"))
    rows = {"scene": where, "precision": precision, "variants": sensitivity, "broke": rec.broke, "t_final": rec.run["t_final"],
            "nfev": rec.run["nfev"], "total_s": total, "kernel_s": kernel, "detector_s": detector, "io_s": io,
            "integrator_and_rest_s": total - kernel - detector - io}
    ROWS.append(rows)
    assert rec.status >= 0


def _detector_line(sensitivity):
    import inspect

    from solvers import breakup

    cls = breakup.DetectorBank if sensitivity else breakup.BreakupDetector
    return inspect.getsourcelines(cls.__call__)[1]


@pytest.fixture(scope="module", autouse=True)
def report(results_dir):
    yield
    if not ROWS:
        return
    cmd = "pytest bench/test_profile.py"
    lines = ["# Where a drop's time goes (cProfile, one process)", "",
             "| scene | precision | detector variants | broke | t reached [tau] | nfev | total [s] | kernel [ms/eval] "
             "| kernel | integrator + rest | detector | store I/O |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in ROWS:
        pct = (lambda k: f"{100 * r[k] / r['total_s']:.1f}%")
        lines.append(f"| {r['scene']} | {r['precision']} | {r['variants']} | {r['broke']} | {r['t_final']:.0f} | "
                     f"{r['nfev']} | {r['total_s']:.2f} | {1e3 * r['kernel_s'] / r['nfev']:.3f} | {pct('kernel_s')} | {pct('integrator_and_rest_s')} | "
                     f"{pct('detector_s')} | {pct('io_s')} |")
    lines += ["", "kernel: the O(N^2) velocity sum with its SoA copy; integrator + rest: ode113's step "
              "arithmetic, sampling, state checks and profiler overhead."]
    publish(results_dir, "profile", {"rows": ROWS}, lines, cmd)
