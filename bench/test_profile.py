"""Where one drop's time goes: kernel, integrator overhead, break-up detector, store I/O (cProfile).

Writes results/profile.{json,md}.  The right-hand side and the detector must
be small beside the kernel; this measures it on a full drop (N = 700, seed 0,
snapshots every 2 tau, one Numba thread as each of the protocol's workers runs) in each preset's own setting: `paper` (its cell, with
the detector variants) and `fast` (its cell, the main detector alone), in free
space and at h/D 2.5, the middle of the paper's wall distances.
"""
from __future__ import annotations

import cProfile
from dataclasses import replace
import os
import math
import pstats
import time

import numba
import pytest
from common import publish

from solvers.cli_tables import PRESETS
from solvers.ensemble import DropSpec, run_drop
from solvers.scene import Scene
from solvers.ensemble.store import Store
from solvers.studies.work_precision.cells import BY_NAME

CASES = {"free": math.inf, "h2.5": 2.5}
PROFILED_PRESETS = ("paper", "fast")
ROWS: list = []


def _cum(stats, pred):
    return sum(v[3] for k, v in stats.stats.items() if pred(k))


@pytest.mark.parametrize("where", sorted(CASES))
@pytest.mark.parametrize("preset", PROFILED_PRESETS)
def test_profile_one_drop(where, preset, tmp_path):
    setting = PRESETS[preset]
    cell, sensitivity = BY_NAME[setting["cell"]], setting["sensitivity"]
    spec = DropSpec(Scene(700, CASES[where], seed=0), method=cell.method, control=cell.control,
                    precision=cell.precision, sums=cell.sums, sensitivity=sensitivity)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)  # the protocol's workers run one thread each (executors._init_worker)
    try:
        ROWS.append({"preset": preset, "cell": setting["cell"], "scene": where, **_profile(spec, tmp_path)})
    finally:
        numba.set_num_threads(threads)


def _profile(spec: DropSpec, tmp_path) -> dict:
    """One drop under cProfile: its outcome, counts and where its time went."""
    run_drop(replace(spec, scene=replace(spec.scene, n_particles=20, t_max=4.0)))  # JIT warm-up outside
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
    where_called = _detector_call(spec.sensitivity)
    detector = _cum(st, lambda k: (k[0], k[1]) == where_called)
    assert detector > 0, f"the detector's __call__ ({where_called}) is not in the profile"
    io = _cum(st, lambda k: k[2] == "write" and k[0].endswith("store.py"))
    assert rec.status >= 0
    return {"variants": spec.sensitivity, "broke": rec.broke, "t_final": rec.run["t_final"], "nfev": rec.run["nfev"],
            "snapshots": int(rec.run["t_final"] // spec.snapshot_dt) + 1, "total_s": total, "kernel_s": kernel,
            "detector_s": detector, "io_s": io, "integrator_and_rest_s": total - kernel - detector - io}


def _detector_call(sensitivity) -> tuple[str, int]:
    """(file, first line) of the detector's __call__, as cProfile names the function."""
    import inspect

    from solvers import breakup

    cls = breakup.DetectorBank if sensitivity else breakup.BreakupDetector
    return inspect.getsourcefile(cls.__call__), inspect.getsourcelines(cls.__call__)[1]


@pytest.fixture(scope="module", autouse=True)
def report(results_dir):
    yield
    if not ROWS:
        return
    cmd = "pytest bench/test_profile.py"
    lines = ["# Where a drop's time goes (cProfile, one process)", "",
             "| preset | cell | scene | detector variants | broke | t reached [tau] | nfev | total [s] | kernel [ms/eval] "
             "| detector [ms/snapshot] | kernel | integrator + rest | detector | store I/O |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in ROWS:
        pct = (lambda k: f"{100 * r[k] / r['total_s']:.1f}%")
        lines.append(f"| {r['preset']} | {r['cell']} | {r['scene']} | {r['variants']} | {r['broke']} | {r['t_final']:.0f} | "
                     f"{r['nfev']} | {r['total_s']:.2f} | {1e3 * r['kernel_s'] / r['nfev']:.3f} | {1e3 * r['detector_s'] / r['snapshots']:.3f} | {pct('kernel_s')} | {pct('integrator_and_rest_s')} | "
                     f"{pct('detector_s')} | {pct('io_s')} |")
    lines += ["", "kernel: the O(N^2) velocity sum with its SoA copy; integrator + rest: ode113's step "
              "arithmetic, sampling, state checks and profiler overhead."]
    publish(results_dir, "profile", {"rows": ROWS}, lines, cmd)
