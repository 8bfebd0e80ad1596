"""Kernel cost: ours (Numba) against vectorized NumPy and pystokes, free space and wall.

Writes results/kernel_benchmark.{json,md} and the N sweep chart
results/kernel_scaling.png (--full: a denser sweep).  Ratios are formed from timings taken in this
one run on this one machine, so they survive a noisy machine better than
absolute times.
"""
from __future__ import annotations

import time

import numpy as np
import pytest
from common import publish

from reference import peers
from solvers import kernels
from solvers.scene import ball_points

# 7100: the experiments' particle count; 14,200: twice it, to see a cache or memory cliff past it
DEFAULT_N = (100, 400, 700, 1400, 2800, 7100, 14200)
FULL_N = (100, 200, 400, 700, 1000, 1400, 2000, 2800, 4000, 5600, 7100, 10000, 14200)
IMPLS = ("ours", "ours-mixed", "numpy", "pystokes")
WINDOW = 0.3  # seconds of warm-up and of timed rounds per case
_TIMINGS: dict = {}


def ball(n, seed=0):
    return ball_points(n, seed, (0.0, 0.0, 1.0))


def pytest_generate_tests(metafunc):
    if "n" in metafunc.fixturenames:
        full = metafunc.config.getoption("--full")
        metafunc.parametrize("n", FULL_N if full else DEFAULT_N)


def _callable(impl, n, wall):
    p = ball(n)
    if impl.startswith("ours"):
        fn = kernels.VelocityKernel(n, wall, "mixed" if impl == "ours-mixed" else "float64")
        out = np.empty_like(p)
        fn(p, out)  # JIT warm-up (and cache load) before timing
        return lambda: fn(p, out)
    if impl == "numpy":
        if n > 2800:
            pytest.skip("vectorized NumPy needs O(N^2) memory and minutes past N = 2800")
        return lambda: peers.numpy_velocities(p, wall)
    pytest.importorskip("pystokes")
    drop = peers.PystokesDrop(n, wall)
    drop.load(p)
    return drop.raw


@pytest.mark.parametrize("wall", [False, True], ids=["free", "wall"])
@pytest.mark.parametrize("impl", IMPLS)
def test_kernel(benchmark, impl, wall, n):
    fn = _callable(impl, n, wall)
    benchmark.group = f"kernel N={n} {'wall' if wall else 'free'}"
    # Warm up for a fixed time, not a fixed count: a peer's OpenMP threads spin for a while after its
    # last call and steal cycles from whichever implementation runs next (seen as a 1.5x slowdown of
    # ours right after pystokes); then time enough rounds to fill about WINDOW seconds.
    t0 = time.perf_counter()
    fn()
    once = time.perf_counter() - t0
    rounds = int(min(200, max(3, WINDOW / max(once, 1e-9))))
    benchmark.pedantic(fn, rounds=rounds, iterations=1, warmup_rounds=int(min(200, max(1, WINDOW / max(once, 1e-9)))))
    _TIMINGS[(impl, "wall" if wall else "free", n)] = benchmark.stats.stats.min


@pytest.fixture(scope="module", autouse=True)
def report(results_dir, request):
    yield
    if not _TIMINGS:
        return
    rows = []
    for (impl, scene, n), t in sorted(_TIMINGS.items(), key=lambda kv: (kv[0][1], kv[0][2], kv[0][0])):
        ref = _TIMINGS.get(("pystokes", scene, n))
        rows.append({
            "impl": impl, "scene": scene, "n": n, "seconds_min": t,
            "pair_interactions_per_s": n * n / t,
            "speedup_vs_pystokes": (ref / t) if ref else None,
        })
    cmd = "pytest bench/test_kernels.py" + (" --full" if request.config.getoption("--full") else "")
    lines = ["# Kernel benchmark", "", "Minimum over rounds; one velocity evaluation of N identical point forces.", "",
             "| scene | N | impl | time [ms] | pair interactions / s | speed-up vs pystokes |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        sp = f"{r['speedup_vs_pystokes']:.2f}" if r["speedup_vs_pystokes"] else "n/a"
        lines.append(f"| {r['scene']} | {r['n']} | {r['impl']} | {1e3 * r['seconds_min']:.3f} | "
                     f"{r['pair_interactions_per_s']:.3e} | {sp} |")
    publish(results_dir, "kernel_benchmark", {"rows": rows}, lines, cmd)
    ns = sorted({n for (_, _, n) in _TIMINGS})
    if len(ns) > 2:
        _chart(rows, results_dir / "kernel_scaling.png", cmd)


def _chart(rows, path, cmd):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    for ax, scene in zip(axes, ("free", "wall")):
        for impl in IMPLS:
            pts = sorted((r["n"], r["seconds_min"]) for r in rows if r["impl"] == impl and r["scene"] == scene)
            if len(pts) < 2:
                continue
            n, t = np.array(pts).T
            slope = np.polyfit(np.log(n[n >= 400]), np.log(t[n >= 400]), 1)[0] if (n >= 400).sum() > 1 else np.nan
            ax.loglog(n, t, "o-", label=f"{impl} (slope {slope:.2f} for N>=400)")
        ax.set_title(f"{scene}")
        ax.set_xlabel("N")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("seconds per velocity evaluation")
    fig.suptitle("Kernel cost against N", fontsize=11)
    fig.text(0.01, 0.01, cmd, fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
