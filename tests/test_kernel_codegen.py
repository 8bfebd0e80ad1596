"""The compiled pair loops are the vectorized loops we mean them to be.

A signed inner index once turned every load of the pair loop into a gather
(Numba's negative-index wraparound, which LLVM could not prove dead); the
result was right and 20-40 % slower, so only the assembly shows it.
Numba cannot show the assembly of cached code, so each kernel is compiled
afresh here, with the project's JIT policy, from the same Python source.
"""
import numpy as np
import pytest

from solvers import _jit, kernels
from solvers.mobility import cpu


@pytest.mark.slow
@pytest.mark.parametrize("precision", kernels.PRECISIONS)
@pytest.mark.parametrize("wall", [False, True], ids=["free", "wall"])
def test_pair_loop_is_packed_and_gather_free(wall, precision):
    dtype = np.float64 if precision == "float64" else np.float32
    n = 40
    p = np.random.default_rng(3).random((n, 3)) + np.array([0.0, 0.0, 1.0])
    k = kernels.VelocityKernel(n, wall, precision)
    captured = {}
    src = kernels.wall_sum if wall else kernels.free_space_sum
    fresh = _jit.kernel(parallel=True, cache=False)(src.py_func)
    # run the fresh copy with exactly the arguments VelocityKernel passes
    name = "wall_sum" if wall else "free_space_sum"
    original = getattr(cpu, name)  # the CPU backend's module, where the sum is called from
    setattr(cpu, name, lambda *args: (captured.setdefault("args", args), fresh(*args)))
    try:
        k(p, np.empty_like(p))
    finally:
        setattr(cpu, name, original)
    assert "args" in captured
    asm = fresh.inspect_asm(fresh.signatures[0]).lower()
    packed = "sqrtpd" if dtype is np.float64 else "sqrtps"
    assert packed in asm, f"{src.__name__}[{precision}]: no packed square root, the pair loop did not vectorize"
    assert "gather" not in asm, f"{src.__name__}[{precision}]: gathers in the pair loop (signed index?)"


@pytest.mark.parametrize("precision", kernels.PRECISIONS)
@pytest.mark.parametrize("wall", [False, True], ids=["free", "wall"])
@pytest.mark.parametrize("n", [1, 2, 31, 700])
def test_sums_are_bit_identical_on_any_thread_count(wall, precision, n):
    import numba

    p = np.random.default_rng(n).random((n, 3)) + np.array([0.0, 0.0, 1.0])
    k = kernels.VelocityKernel(n, wall, precision)
    threads = numba.get_num_threads()
    runs = []
    try:
        for t in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(t)
            runs.append(k(p, np.empty_like(p)).copy())
    finally:
        numba.set_num_threads(threads)
    assert all(np.array_equal(runs[0], r) for r in runs[1:])
    assert np.all(np.isfinite(runs[0]))
