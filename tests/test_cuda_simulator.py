"""The CUDA backend, checked without a GPU: Numba's CUDA simulator runs the kernels on the CPU (issue 17)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from solvers import kernels

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def simulated():
    """The checks of cuda_sim_check.py, run once in a process with NUMBA_ENABLE_CUDASIM=1 (it must be set
    before Numba is imported, so not in this process)."""
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", PYTHONPATH=str(HERE.parent))
    out = subprocess.run([sys.executable, str(HERE / "cuda_sim_check.py")], env=env, capture_output=True,
                         text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_cuda_kernels_equal_the_dense_reference_to_the_cpu_tolerance(simulated):
    assert simulated["cases"] == 20
    assert simulated["worst_float64_vs_dense"] <= 1.0  # the CPU kernel's own test tolerance
    assert simulated["worst_float64_vs_cpu"] <= 1.0


@pytest.mark.slow
def test_cuda_sphere_kernels_equal_the_dense_rpy_reference(simulated):
    assert simulated["sphere_cases"] == 10
    assert simulated["worst_sphere_float64_vs_dense"] <= 1.0
    assert simulated["worst_sphere_mixed_vs_dense"] <= 1.0


@pytest.mark.slow
def test_cuda_mixed_precision_within_the_cpu_mixed_tolerance(simulated):
    assert simulated["worst_mixed_vs_float64"] <= 1.0


@pytest.mark.slow
def test_the_cuda_reciprocal_wall_sum_equals_the_dense_reference_and_repeats_its_bits(simulated):
    assert simulated["reciprocal_cases"] == 12
    assert simulated["worst_reciprocal_float64_vs_dense"] <= 1.0
    assert simulated["worst_reciprocal_float64_vs_cpu"] <= 1.0
    assert simulated["worst_reciprocal_mixed_vs_dense"] <= 1.0
    assert simulated["reciprocal_repeats_identical"]
    assert not simulated["reciprocal_coincident_finite"]  # coincident point forces: never a finite velocity


@pytest.mark.slow
def test_a_reciprocal_drop_on_the_cuda_backend_follows_the_cpu_one(simulated):
    assert simulated["reciprocal_drop_status"] == [0, 0]
    assert simulated["reciprocal_drop_nfev"][0] == simulated["reciprocal_drop_nfev"][1]
    assert simulated["reciprocal_drop_max_difference"] < 1e-10


@pytest.mark.slow
def test_a_drop_runs_end_to_end_on_the_cuda_backend(simulated):
    assert simulated["drop_status"] == [0, 0]
    assert simulated["drop_nfev"][0] == simulated["drop_nfev"][1]
    assert simulated["drop_max_difference"] < 1e-10


def test_without_a_gpu_the_cuda_backend_is_one_clear_input_error(capsys, tmp_path):
    from numba import cuda

    if cuda.is_available():
        pytest.skip("a GPU (or the simulator) is available in this process")
    from solvers.__main__ import main
    from solvers.validation import InputError

    with pytest.raises(InputError, match="no CUDA GPU"):
        kernels.VelocityKernel(10, True, backend="cuda")
    assert main(["tables", "--backend", "cuda", "--n-particles", "20", "--seeds", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no CUDA GPU" in err[0]


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="backend must be one of cpu, cuda"):
        kernels.VelocityKernel(10, True, backend="opencl")


def test_the_cpu_backend_is_unchanged_by_the_backend_argument():
    p = np.random.default_rng(1).normal(size=(30, 3)) + [0, 0, 3.0]
    a = kernels.VelocityKernel(30, True)(p, np.empty_like(p))
    b = kernels.VelocityKernel(30, True, backend="cpu")(p, np.empty_like(p))
    assert np.array_equal(a, b)


@pytest.mark.slow
def test_the_gpu_check_script_runs_under_the_simulator(tmp_path):
    """bench/device_check.sh at toy sizes: every section is written, with its provenance."""
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", OUT=str(tmp_path))
    out = subprocess.run(["bash", str(HERE.parent / "bench" / "device_check.sh"), "--check-sizes", "24",
                          "--sizes", "24", "--drop-n", "12", "--drop-tmax", "4"], env=env, capture_output=True,
                         text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    rep = json.loads((tmp_path / "device_check.json").read_text())
    assert len(rep["check"]) == 6 and all(r["max_diff_over_max_velocity"] < 1e-5 for r in rep["check"])
    assert len(rep["timing"]) == 6 and all(r["gpu_pairs_per_s"] > 0 for r in rep["timing"])
    assert [(r["n"], r["precision"]) for r in rep["reciprocal_speedup"]] == [(24, "float64"), (24, "mixed")]
    assert rep["drop"]["status"] in (0, 1) and rep["integrator_step_s_at_700"] > 0
    assert "git_commit" in rep["provenance"] and (tmp_path / "device_check.md").exists()


@pytest.mark.slow
def test_the_cuda_sum_is_a_sibling_of_the_cpu_sum_built_once_per_request():
    """make_kernel(backend='cuda') builds a CudaSum once; it is no subclass of the CPU's sum, nor the other way."""
    code = ("import numpy as np; from solvers.mobility import make_kernel, FREE_SPACE, cpu, cuda as ck; n = []\n"
            "i = ck.CudaSum.__init__\n"
            "def c(self, *a, **k):\n    n.append(1); i(self, *a, **k)\n"
            "ck.CudaSum.__init__ = c; k = make_kernel(8, FREE_SPACE, backend='cuda')\n"
            "print(type(k).__name__, len(n), issubclass(ck.CudaSum, cpu.CpuSum) or issubclass(cpu.CpuSum, ck.CudaSum))")
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1", PYTHONPATH=str(HERE.parent))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["CudaSum", "1", "False"]
