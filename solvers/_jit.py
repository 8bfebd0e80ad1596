"""One place for the JIT policy of every compiled kernel.

`reassoc` and `contract` let LLVM vectorize the per-row reductions and fuse
multiply-adds; `nnan`/`ninf` are deliberately *not* enabled, because the
integrators rely on a NaN or inf reaching them when a configuration turns
singular (two particles meeting), and fast-math would be free to drop it.
`afn`/`arcp` (approximate rsqrt) are left out for the same reason: the
estimate turns 1/sqrt(0) into NaN through its Newton step, and on this
machine it bought nothing once the loop runs 512 bits wide.

Vector width.  On AVX-512 hosts LLVM's tuning for most Intel cores prefers
256-bit vectors (the "prefer-256-bit" tuning feature, a guard against the
clock drop of older Skylake-SP parts).  Our pair loops are throughput-bound
and, on this project's machine, the float32 pair loop is twice as fast at 512
bits (results/kernel_benchmark.md).  So before the first Numba function of the
process is compiled we lift that preference, unless

* the user set NUMBA_CPU_FEATURES or NUMBA_CPU_NAME (theirs wins), or
* SUSPENSION_DROPS_VECTOR_WIDTH=256 asks for LLVM's default.

Numba fixes its target machine when its CPU context is first built (the first
@njit anywhere in the process), so this must run before any other module
decorates a function; `solvers` imports this module first.  If another library
got there before us, the kernels are compiled with LLVM's default: slower,
never wrong.  `VECTOR_TUNING` records which case applies (it goes into every
provenance record).  The cache keys on the feature string, so the two builds
never mix.
"""
import os

from numba.core import config as _config
from numba.core.codegen import get_host_cpu_features as _host_features


def _tune_vector_width() -> str:
    if os.environ.get("NUMBA_CPU_FEATURES") or os.environ.get("NUMBA_CPU_NAME"):
        return "user NUMBA_CPU_FEATURES/NUMBA_CPU_NAME"
    if os.environ.get("SUSPENSION_DROPS_VECTOR_WIDTH", "").strip() == "256":
        return "LLVM default (SUSPENSION_DROPS_VECTOR_WIDTH=256)"
    features = _host_features()
    if "+avx512f" not in features.split(","):
        return "LLVM default (no AVX-512)"
    from numba.core.registry import cpu_target

    if "_toplevel_target_context" in vars(cpu_target):  # a cached_property, filled by the first @njit
        return "LLVM default (Numba's target was built before solvers was imported)"
    _config.CPU_FEATURES = features + ",-prefer-256-bit"
    return "512-bit vectors preferred"


VECTOR_TUNING = _tune_vector_width()

from numba import njit  # noqa: E402  (after the tuning, on purpose)

FASTMATH = {"reassoc", "contract"}


def kernel(**extra):
    """Decorator for hot loops: cached, numpy error model, restricted fast-math."""
    opts = dict(cache=True, error_model="numpy", fastmath=FASTMATH, nogil=True)
    opts.update(extra)
    return njit(**opts)
