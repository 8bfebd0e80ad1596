"""Run under NUMBA_ENABLE_CUDASIM=1 by test_cuda_simulator.py: CUDA kernels against the CPU kernels and the
dense reference; prints one JSON line of worst errors in units of each test's tolerance."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from solvers.testing.strategies import conditioning_tolerance, sphere_tolerance  # noqa: E402

from reference import rpy, tensors  # noqa: E402
from solvers import Scene, integrate, kernels  # noqa: E402
from solvers.mobility import FREE_SPACE, WALL, FiniteSize, make_kernel  # noqa: E402

RNG_SEED = 20261213
EPS_RATIO = np.finfo(np.float32).eps / np.finfo(float).eps
out = {"cases": 0, "worst_float64_vs_dense": 0.0, "worst_mixed_vs_float64": 0.0, "worst_float64_vs_cpu": 0.0,
       "sphere_cases": 0, "worst_sphere_float64_vs_dense": 0.0, "worst_sphere_mixed_vs_dense": 0.0,
       "reciprocal_cases": 0, "worst_reciprocal_float64_vs_dense": 0.0, "worst_reciprocal_float64_vs_cpu": 0.0,
       "worst_reciprocal_mixed_vs_dense": 0.0, "reciprocal_repeats_identical": True}
rng = np.random.default_rng(RNG_SEED)
for n in (1, 2, 7, 40, 130):  # 130 > TILE: more than one shared-memory tile
    for spread in (0.05, 0.5):
        p = rng.normal(scale=spread, size=(n, 3)) + [0.0, 0.0, 1.0 + 3 * spread]
        for wall in (False, True):
            tol = conditioning_tolerance(p, wall)[:, None]
            dense = tensors.drop_velocities(p, wall)
            cpu = kernels.VelocityKernel(n, wall)(p, np.empty_like(p))
            g64 = kernels.VelocityKernel(n, wall, "float64", backend="cuda")(p, np.empty_like(p))
            g32 = kernels.VelocityKernel(n, wall, "mixed", backend="cuda")(p, np.empty_like(p))
            out["worst_float64_vs_dense"] = max(out["worst_float64_vs_dense"], float(np.max(np.abs(g64 - dense) / tol)))
            out["worst_float64_vs_cpu"] = max(out["worst_float64_vs_cpu"], float(np.max(np.abs(g64 - cpu) / (2 * tol))))
            out["worst_mixed_vs_float64"] = max(out["worst_mixed_vs_float64"],
                                                float(np.max(np.abs(g32 - dense) / (4 * EPS_RATIO * tol))))
            out["cases"] += 1
# the reciprocal wall sum (two fixed-order kernels over RTILE-wide tile pairs): the dense reference, the CPU's
# reciprocal sum, and the same bits when called again (Python threads run the simulated block truly
# interleaved, so an accumulator two threads could add into at once would show here)
# (each simulated barrier costs ~30 ms, so the sizes are few: within one tile, a tile exactly, one past it,
# three tiles with a partial last)
for n in (1, 2, 7, 32, 33, 70):
    for spread in (0.05, 0.5):
        p = rng.normal(scale=spread, size=(n, 3)) + [0.0, 0.0, 1.0 + 3 * spread]
        tol = conditioning_tolerance(p, True)[:, None]
        dense = tensors.drop_velocities(p, True)
        cpu = make_kernel(n, WALL, sums="reciprocal")(p, np.empty_like(p))
        k64 = make_kernel(n, WALL, precision="float64", backend="cuda", sums="reciprocal")
        g64 = k64(p, np.empty_like(p))
        g32 = make_kernel(n, WALL, precision="mixed", backend="cuda", sums="reciprocal")(p, np.empty_like(p))
        out["worst_reciprocal_float64_vs_dense"] = max(out["worst_reciprocal_float64_vs_dense"],
                                                       float(np.max(np.abs(g64 - dense) / tol)))
        out["worst_reciprocal_float64_vs_cpu"] = max(out["worst_reciprocal_float64_vs_cpu"],
                                                     float(np.max(np.abs(g64 - cpu) / (2 * tol))))
        out["worst_reciprocal_mixed_vs_dense"] = max(out["worst_reciprocal_mixed_vs_dense"],
                                                     float(np.max(np.abs(g32 - dense) / (4 * EPS_RATIO * tol))))
        if n == 70:
            out["reciprocal_repeats_identical"] &= bool(np.array_equal(k64(p, np.empty_like(p)), g64))
        out["reciprocal_cases"] += 1
twin = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.5, 0.0, 1.0]])
out["reciprocal_coincident_finite"] = bool(np.isfinite(
    make_kernel(3, WALL, backend="cuda", sums="reciprocal")(twin, np.empty_like(twin))[:2]).all())
# finite-size spheres (RPY, Swan & Brady), overlapping and within a of the wall, against the dense reference
A = 0.05
for n in (1, 2, 7, 40, 130):
    p = rng.normal(scale=3 * A, size=(n, 3)) + [0.0, 0.0, 4 * A]
    p[0, 2] = 0.5 * A
    for wall in (False, True):
        tol = sphere_tolerance(p, A, wall)[:, None]
        dense = rpy.drop_velocities(p, A, wall)
        geo = WALL if wall else FREE_SPACE
        g64 = make_kernel(n, geo, FiniteSize(A), "float64", "cuda")(p, np.empty_like(p))
        g32 = make_kernel(n, geo, FiniteSize(A), "mixed", "cuda")(p, np.empty_like(p))
        out["worst_sphere_float64_vs_dense"] = max(out["worst_sphere_float64_vs_dense"],
                                                   float(np.max(np.abs(g64 - dense) / tol)))
        out["worst_sphere_mixed_vs_dense"] = max(out["worst_sphere_mixed_vs_dense"],
                                                 float(np.max(np.abs(g32 - dense) / (4 * EPS_RATIO * tol))))
        out["sphere_cases"] += 1
# a drop end to end on the CUDA backend, with the same integrator: the same trajectory to rounding
scene = Scene(16, 1.5, seed=2, t_max=4.0)
a = integrate(scene.rhs("float64", "cuda"), scene.y0(), (0.0, 4.0), "ode113")
b = integrate(scene.rhs("float64"), scene.y0(), (0.0, 4.0), "ode113")
out["drop_status"] = [a.status, b.status]
out["drop_max_difference"] = float(np.max(np.abs(a.y_final - b.y_final)))
out["drop_nfev"] = [a.nfev, b.nfev]
# and in the reciprocal sums, against the CPU's reciprocal drop (over a shorter time: its barriers are slow here)
a = integrate(scene.rhs("float64", "cuda", sums="reciprocal"), scene.y0(), (0.0, 1.0), "ode113")
b = integrate(scene.rhs("float64", sums="reciprocal"), scene.y0(), (0.0, 1.0), "ode113")
out["reciprocal_drop_status"] = [a.status, b.status]
out["reciprocal_drop_max_difference"] = float(np.max(np.abs(a.y_final - b.y_final)))
out["reciprocal_drop_nfev"] = [a.nfev, b.nfev]
print(json.dumps(out))
