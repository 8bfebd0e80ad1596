"""The break-up detector's cost per snapshot against N, beside one velocity evaluation (issue 14).

For each N: one snapshot of a torus-like drop (a ball whose particles are
spread into a ring, the shape the detector sees most) measured by the main
detector alone and by the bank of variants (one shared geometry), against one
mixed-precision wall kernel evaluation at the same N; and the memory a drop
holds for its record: the positions kept for the stored event (PRE_ONSET /
SNAPSHOT_DT + 4 snapshots of float32 at most) and the record's z path.  A
snapshot is taken every SNAPSHOT_DT = 2 tau; the integrator makes about 10
evaluations per tau at N = 700, so the detector costs 1/20 of its ratio here
per unit of simulated time.  Writes results/detector_cost.{json,md}.
"""
from __future__ import annotations

import numpy as np
import pytest
from common import best_of, publish

from solvers import kernels
from solvers.breakup import PRE_ONSET, SNAPSHOT_DT, BreakupDetector, DetectorBank, SnapshotGeometry
from solvers.scene import ball_points

SIZES = (700, 1400, 2800, 7100, 14200)
# each figure the best of calls over this many seconds (at least 5): 0.3 s moved them by up to 30 % run to run
BUDGET_S = 1.5
_ROWS: dict = {}


def torus(n: int, seed: int = 0) -> np.ndarray:
    """A ball pulled out into a ring about the gravity (x) axis: radius 1 D, tube ~0.3 D."""
    p = ball_points(n, seed)
    phi = np.arctan2(p[:, 2], p[:, 1])
    ring = np.column_stack([0.6 * p[:, 0], (1.0 + 0.6 * p[:, 1]) * np.cos(phi), (1.0 + 0.6 * p[:, 1]) * np.sin(phi)])
    return ring + np.array([0.0, 0.0, 3.0])


@pytest.mark.parametrize("n", SIZES)
def test_detector_cost_per_snapshot(benchmark, n):
    pos = torus(n)
    y = pos.ravel()
    kernel = kernels.VelocityKernel(n, True, "mixed")
    out = np.empty_like(pos)
    kernel(pos, out)

    def main_detector():
        BreakupDetector(n, x0=0.0)(0.0, y)

    def bank():
        DetectorBank(n, x0=0.0)(0.0, y)

    links = DetectorBank(n, x0=0.0).links

    def neighbours():  # the bank's floor in this design: nearest neighbours, close pairs, labels at its links
        SnapshotGeometry(pos, links).labels(links[-1])

    benchmark.group = f"detector N={n}"
    benchmark.pedantic(main_detector, rounds=3, iterations=1, warmup_rounds=1)
    t_main, t_bank = best_of(main_detector, BUDGET_S), best_of(bank, BUDGET_S)
    t_kernel, t_neighbours = best_of(lambda: kernel(pos, out), BUDGET_S), best_of(neighbours, BUDGET_S)
    held = int(PRE_ONSET / SNAPSHOT_DT) + 4  # snapshots a drop may hold for its stored event
    _ROWS[n] = {"n": n, "detector_s": t_main, "bank_s": t_bank, "kernel_s": t_kernel, "neighbours_s": t_neighbours,
                "detector_over_kernel": t_main / t_kernel, "bank_over_kernel": t_bank / t_kernel,
                "held_snapshot_mib": held * n * 3 * 4 / 2**20}
    assert np.isfinite(t_main) and t_main > 0


@pytest.fixture(scope="module", autouse=True)
def report(results_dir):
    yield
    if not _ROWS:
        return
    rows = [_ROWS[n] for n in sorted(_ROWS)]
    lines = ["# Break-up detector cost per snapshot against N", "",
             "Minimum over rounds; one snapshot of a torus-shaped drop, against one mixed-precision wall kernel "
             f"evaluation at the same N. A snapshot is taken every {SNAPSHOT_DT:g} tau. Held: the positions a drop "
             "may keep at once for its stored event (float32). Neighbours: what the bank cannot skip in this design, the "
             "nearest-neighbour scale, the close pairs at the widest link and the labels at every link.", "",
             "| N | detector [ms] | with variants [ms] | of which neighbours [ms] | kernel [ms] | detector / kernel | "
             "variants / kernel | held positions [MiB] |", "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['n']} | {1e3 * r['detector_s']:.2f} | {1e3 * r['bank_s']:.2f} | {1e3 * r['neighbours_s']:.2f} | "
              f"{1e3 * r['kernel_s']:.2f} | "
              f"{r['detector_over_kernel']:.3f} | {r['bank_over_kernel']:.3f} | {r['held_snapshot_mib']:.1f} |"
              for r in rows]
    publish(results_dir, "detector_cost", {"rows": rows}, lines, "pytest bench/test_detector_cost.py")
