"""The GPU check, one command: CUDA kernels against the CPU kernels, timings against N, one large drop.

    PYTHONPATH=. python bench/device_check.py --out DIR        (bench/device_check.sh wraps it)

On a GPU machine, with the defaults, it
- checks the CUDA kernels (free space and wall, float64 and mixed; the wall in the ordered and the reciprocal
  sums) against this machine's CPU kernels at N = 700 and 7100: the largest difference over the largest
  velocity;
- times one evaluation at N = 700, 7100, 14,200 and 71,000 on the GPU (kernel alone, and with the
  host-device copies of each call) beside the CPU kernel at the same N, with pair interactions per second,
  and the ordered wall sum's kernel time over the reciprocal one's in the same run;
- times the integrator's own work per step at N = 700 (the step without the evaluations), which
  says whether batching drops per launch is the next step;
- runs one N = 7100 drop (h/D = inf, seed 0, ode113 rtol 1e-3, mixed) to break-up on the GPU.
It writes device_check.json and device_check.md, with the GPU model, driver and versions, into --out.
Small sizes (--sizes, --check-sizes, --drop-n) let the simulator test it (NUMBA_ENABLE_CUDASIM=1).
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np


def best_of(fn, budget_s: float = 2.0, rounds_max: int = 50) -> float:
    fn()  # warm-up (compilation, caches)
    times = []
    start = time.perf_counter()
    while len(times) < rounds_max and (time.perf_counter() - start < budget_s or len(times) < 3):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def gpu_info() -> dict:
    from numba import cuda

    from numba.core import config

    info = {"simulator": bool(config.ENABLE_CUDASIM)}
    try:
        dev = cuda.get_current_device() if hasattr(cuda, "get_current_device") else cuda.current_context().device
        info["name"] = dev.name.decode() if isinstance(dev.name, bytes) else str(dev.name)
        info["compute_capability"] = list(getattr(dev, "compute_capability", ()))
    except Exception as exc:  # the simulator's fake device has fewer fields
        info["name"] = f"unknown ({exc.__class__.__name__})"
    try:
        info["driver"] = ".".join(map(str, cuda.cudadrv.driver.driver.get_version()))
    except Exception:
        info["driver"] = "unknown"
    return info


# (wall, sums): free space, and the wall in both orders of its pairs (mobility.Sums)
SCENES = ((False, "ordered"), (True, "ordered"), (True, "reciprocal"))


def _kernel(n: int, wall: bool, precision: str, backend: str, sums: str):
    from solvers.mobility import POINT_FORCES, geometry_for, make_kernel

    return make_kernel(n, geometry_for(wall), POINT_FORCES, precision, backend, sums=sums)


def reciprocal_speedups(timing: list[dict]) -> list[dict]:
    """Per N and precision, the ordered wall kernel's GPU time over the reciprocal one's (rows of one run)."""
    by = {(r["n"], r["precision"], r["sums"]): r["gpu_s_kernel"] for r in timing if r["wall"]}
    return [{"n": n, "precision": prec, "ordered_over_reciprocal": by[(n, prec, "ordered")] / t}
            for (n, prec, sums), t in by.items() if sums == "reciprocal" and (n, prec, "ordered") in by]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--check-sizes", default="700,7100")
    p.add_argument("--sizes", default="700,7100,14200,71000")
    p.add_argument("--drop-n", type=int, default=7100)
    p.add_argument("--drop-tmax", type=float, default=3920.0)
    p.add_argument("--cpu-max-n", type=int, default=71000, help="largest N timed on the CPU")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    from solvers import kernels
    from solvers.scene import ball_points
    from solvers.provenance import provenance

    report = {"provenance": provenance("python bench/device_check.py " + " ".join(argv or sys.argv[1:])),
              "gpu": gpu_info(), "python": platform.python_version(), "check": [], "timing": []}

    def dump():
        (args.out / "device_check.json").write_text(json.dumps(report, indent=1, default=str))

    for n in [int(v) for v in args.check_sizes.split(",") if v]:
        p_ = ball_points(n, 0, (0.0, 0.0, 1.0))
        for wall, sums in SCENES:
            ref = _kernel(n, wall, "float64", "cpu", sums)(p_, np.empty_like(p_))
            for prec in kernels.PRECISIONS:
                g = _kernel(n, wall, prec, "cuda", sums)(p_, np.empty_like(p_))
                report["check"].append({"n": n, "wall": wall, "sums": sums, "precision": prec,
                                        "max_diff_over_max_velocity": float(np.abs(g - ref).max() / np.abs(ref).max())})
        dump()
    for n in [int(v) for v in args.sizes.split(",") if v]:
        p_ = ball_points(n, 0, (0.0, 0.0, 1.0))
        out = np.empty_like(p_)
        for wall, sums in SCENES:
            for prec in kernels.PRECISIONS:
                k = _kernel(n, wall, prec, "cuda", sums)
                with_copies = best_of(lambda: k(p_, out))
                from numba import cuda

                def launch():
                    k.launch()
                    cuda.synchronize()

                kernel_only = best_of(launch)
                row = {"n": n, "wall": wall, "sums": sums, "precision": prec, "gpu_s_with_copies": with_copies,
                       "gpu_s_kernel": kernel_only, "gpu_pairs_per_s": n * n / kernel_only}
                if n <= args.cpu_max_n:
                    c = _kernel(n, wall, prec, "cpu", sums)
                    cpu_s = best_of(lambda: c(p_, out), budget_s=1.0, rounds_max=5)
                    row.update(cpu_s=cpu_s, cpu_pairs_per_s=n * n / cpu_s, gpu_speedup=cpu_s / with_copies)
                report["timing"].append(row)
                dump()
    # the integrator's own work per step at N = 700: a step whose evaluations cost nothing
    from solvers import Scene, integrate

    sc = Scene(700, math.inf, seed=0, t_max=50.0)
    zero = lambda t, y: np.zeros_like(y) + 1e-3  # noqa: E731  (constant drift: steps grow, cost is overhead)
    t0 = time.perf_counter()
    res = integrate(zero, sc.y0(), (0.0, 50.0), "ode113", max_step=0.05)
    report["integrator_step_s_at_700"] = (time.perf_counter() - t0) / max(1, res.nsteps)
    dump()
    # one large drop to break-up on the GPU
    from solvers.ensemble import DropSpec, run_drop

    spec = DropSpec(Scene(args.drop_n, math.inf, seed=0, t_max=args.drop_tmax), precision="mixed", backend="cuda")
    t0 = time.perf_counter()
    rec = run_drop(spec)
    report["drop"] = {k: rec.to_json().get(k) for k in ("key", "status", "reason", "message", "broke", "time", "length",
                                               "retained", "n_fragments", "nfev", "nsteps", "t_final")}
    report["drop"]["wall_seconds"] = time.perf_counter() - t0
    dump()
    lines = ["# GPU check", "", f"GPU: {report['gpu']}", "", "## CUDA against CPU", "",
             "| N | wall | sums | precision | max diff / max velocity |", "|---|---|---|---|---|"]
    lines += [f"| {r['n']} | {r['wall']} | {r['sums']} | {r['precision']} | {r['max_diff_over_max_velocity']:.2e} |"
              for r in report["check"]]
    lines += ["", "## One evaluation", "",
              "| N | wall | sums | precision | GPU kernel [ms] | GPU with copies [ms] | GPU pairs/s | CPU [ms] | "
              "speed-up |", "|---|---|---|---|---|---|---|---|---|"]
    for r in report["timing"]:
        cpu = f"{1e3 * r['cpu_s']:.3f}" if "cpu_s" in r else "n/a"
        sp = f"{r['gpu_speedup']:.1f}x" if "gpu_speedup" in r else "n/a"
        lines.append(f"| {r['n']} | {r['wall']} | {r['sums']} | {r['precision']} | {1e3 * r['gpu_s_kernel']:.3f} | "
                     f"{1e3 * r['gpu_s_with_copies']:.3f} | {r['gpu_pairs_per_s']:.3e} | {cpu} | {sp} |")
    report["reciprocal_speedup"] = reciprocal_speedups(report["timing"])
    dump()
    lines += ["", "The wall sum's GPU kernel time, ordered over reciprocal, in this run:", ""]
    lines += [f"- N = {r['n']}, {r['precision']}: {r['ordered_over_reciprocal']:.2f}x" for r in report["reciprocal_speedup"]]
    lines += ["", f"Integrator work per step at N = 700 (evaluations excluded): "
                  f"{1e3 * report['integrator_step_s_at_700']:.3f} ms", "",
              f"Drop N = {args.drop_n}: {report['drop']}", "", f"Provenance: {report['provenance']}"]
    (args.out / "device_check.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
