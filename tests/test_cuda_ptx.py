"""The CUDA kernels through Numba's real compile path, for the H100, without a GPU (solvers.mobility.cuda_ptx):
the simulator runs their Python source and never compiles them, so a kernel NVVM refuses shows only here."""
from __future__ import annotations

import pytest

from solvers.mobility import cuda_ptx

pytestmark = [pytest.mark.slow, pytest.mark.skipif(cuda_ptx.unavailable() is not None,
                                                   reason=f"no CUDA compiler here: {cuda_ptx.unavailable()}")]


@pytest.fixture(scope="module")
def rows():
    return cuda_ptx.table()


def test_every_cuda_kernel_compiles_for_the_h100_in_both_precisions(rows):
    assert {(r["sum"], r["precision"]) for r in rows} == {(k, p) for k in cuda_ptx.KERNELS for p in ("float64", "mixed")}
    assert all(r["atomic"] == 0 for r in rows)  # fixed-order sums: the same bits on every run
    if "registers" in rows[0]:  # ptxas at hand: nothing spills to local memory
        assert all(r["spill_stores"] == 0 and r["spill_loads"] == 0 for r in rows)


def test_the_reciprocal_wall_sum_does_the_ordered_pairs_special_work_once_per_unordered_pair(rows):
    """Its pair loop (one pair a step, a barrier after each) holds the two square roots and one division the
    ordered loop spends per ordered pair: half of them per particle pair."""
    by = {(r["sum"], r["precision"], r["kernel"]): r for r in rows}
    for precision in ("float64", "mixed"):
        pair, ordered = by[("wall reciprocal", precision, "tile_pair")], by[("wall", precision, "velocity_sum")]
        assert (pair["sqrt"], pair["div"]) == (ordered["sqrt"], ordered["div"]) == (2, 1)
        assert pair["barrier"] == 2  # the tile's load, then one in the step loop
