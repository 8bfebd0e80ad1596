"""The workers' OpenBLAS thread count: set where the pool spawns them, and free of any effect on the bits.

WORKER_BLAS_THREADS (solvers/ensemble/executors.py) changes how many threads OpenBLAS uses in a worker,
which is only safe because a drop's BLAS products come out the same on any thread count: checked here on
the shapes a drop makes (the detector's seven-column least squares, ode113's history products over at most
13 rows) in two fresh interpreters, one per thread count.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from solvers.ensemble.executors import WORKER_BLAS_THREADS, _worker_environment

PRODUCTS = """
import sys, numpy as np
rng = np.random.default_rng(20261218)
out = []
for n in (300, 2800, 8400, 21300):
    a = rng.standard_normal((n, 7))
    out.append(np.linalg.lstsq(a, rng.standard_normal(n), rcond=None)[0])
    for k in (4, 13):
        phi = rng.standard_normal((k, n))
        out.append(rng.standard_normal(k) @ phi)
sys.stdout.write(np.concatenate(out).tobytes().hex())
"""


def _products(threads: int) -> str:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": str(threads)}
    done = subprocess.run([sys.executable, "-c", PRODUCTS], env=env, capture_output=True, text=True, timeout=120,
                          check=True)
    return done.stdout


def test_a_drops_blas_products_do_not_depend_on_the_thread_count():
    one, two = _products(WORKER_BLAS_THREADS), _products(2)
    assert one and one == two


def test_workers_inherit_the_blas_thread_count_and_the_parent_gets_its_own_back(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "7")
    with _worker_environment(None):
        assert os.environ["OPENBLAS_NUM_THREADS"] == str(WORKER_BLAS_THREADS)
    assert os.environ["OPENBLAS_NUM_THREADS"] == "7"
    monkeypatch.delenv("OPENBLAS_NUM_THREADS")
    with _worker_environment("zen1-avx2"):
        assert os.environ["OPENBLAS_NUM_THREADS"] == str(WORKER_BLAS_THREADS)
    assert "OPENBLAS_NUM_THREADS" not in os.environ
    assert np.isfinite(WORKER_BLAS_THREADS) and WORKER_BLAS_THREADS >= 1
