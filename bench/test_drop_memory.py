"""The memory one drop needs against N, up to the experiments' 7100 (issue 14).

Each N runs one real drop of the paper's protocol (ode113 rtol 1e-3, mixed
precision, the wall at h/D = 1.77, the detector keeping its snapshots for
pictures) for PRE_ONSET + 10 tau, long enough for the ring of stored positions
before the event to fill.  tracemalloc's peak over the run counts every array
the drop allocates (NumPy reports its buffers to it): the integrator's
history, the kernel's work arrays, the detector's geometry and its snapshots.
The hot path allocates nothing once running, so this peak is the drop's
working set.  What it leaves out, the interpreter with NumPy, SciPy, Numba and
LLVM loaded, is the same at every N and is given once, as this process's peak
resident set.  Memory is not a timing: a loaded machine does not move it.
Writes results/drop_memory.{json,md}.
"""
from __future__ import annotations

import resource
import tracemalloc

import pytest
from common import publish

from solvers.breakup import PRE_ONSET
from solvers.ensemble import make_specs, run_drop

SIZES = (700, 2800, 7100)
T_RUN = PRE_ONSET + 10.0
H_OVER_D = 1.77  # the wall: its kernel holds the image terms' work arrays as well
_ROWS: dict = {}


@pytest.fixture(scope="module")
def compiled():
    """One small drop first, so that JIT compilation happens once and outside every trace."""
    run_drop(make_specs(64, [H_OVER_D], 1, t_max=4.0, precision="mixed")[0])


@pytest.mark.parametrize("n", SIZES)
def test_drop_memory(n, compiled):
    (spec,) = make_specs(n, [H_OVER_D], 1, t_max=T_RUN, precision="mixed", snapshot_seeds=1)
    tracemalloc.start()
    try:
        rec = run_drop(spec)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert rec.status >= 0, rec.message
    state_mib = 3 * n * 8 / 2**20  # one float64 state vector, the unit the peak is counted in
    _ROWS[n] = {"n": n, "nfev": rec.run["nfev"], "t_run": T_RUN, "peak_traced_mib": peak / 2**20,
                "state_vectors": peak / 2**20 / state_mib, "bytes_per_particle": peak / n}
    assert peak > 3 * n * 8  # at least the state itself was counted


@pytest.fixture(scope="module", autouse=True)
def report(results_dir):
    yield
    if not _ROWS:
        return
    rows = [_ROWS[n] for n in sorted(_ROWS)]
    process_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
    lines = ["# Memory of one drop against N", "",
             f"One drop (h/D = {H_OVER_D:g}, ode113 rtol 1e-3, mixed precision, snapshots kept for pictures) run "
             f"for {T_RUN:g} tau, long enough to fill the ring of positions kept before the event; peak of every "
             "array it allocated (tracemalloc), in MiB, in float64 state vectors of 3N, and per particle.", "",
             "| N | nfev | peak arrays [MiB] | in state vectors | bytes per particle |", "|---|---|---|---|---|"]
    lines += [f"| {r['n']} | {r['nfev']} | {r['peak_traced_mib']:.1f} | {r['state_vectors']:.0f} | "
              f"{r['bytes_per_particle']:.0f} |" for r in rows]
    lines += ["", f"The whole benchmark process, interpreter and JIT-compiled code included, peaked at "
              f"{process_mib:.0f} MiB resident (the same libraries at every N)."]
    publish(results_dir, "drop_memory", {"rows": rows, "process_peak_rss_mib": process_mib}, lines,
            "pytest bench/test_drop_memory.py")
