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
import sys

# The store target.  The pair loops reassociate, so the vector width and LLVM's tuning for the CPU decide
# how a drop rounds, as do NumPy's and OpenBLAS's own run-time dispatch (abm4's history products); chaos
# then turns the last bit into a different drop after about 50 tau.  The study's stores were made on an
# AMD EPYC (Zen 1, AVX2, no AVX-512) host.  With SUSPENSION_DROPS_TARGET=zen1-avx2 in its environment a
# process computes that host's arithmetic on any x86-64 host with AVX2 and FMA: Numba compiles for
# znver1 with every AVX-512 feature off, NumPy dispatches no AVX-512 loop and OpenBLAS takes its Zen
# kernels.  Checked by rerunning stored drops bit for bit on an Intel AVX-512 host
# (bench/rerun_identical.py).  It must be in the environment before NumPy is first imported, which is
# why it is an environment variable: the study sets it for the worker processes it spawns.
TARGET_ENV = "SUSPENSION_DROPS_TARGET"
STORE_TARGET = "zen1-avx2"
NATIVE_TARGET = "native"
_STORE_NUMPY_OFF = "X86_V4 AVX512_ICL AVX512_SPR"  # NumPy's AVX-512 dispatch targets (off where absent too)
_STORE_CPU_NAME = "znver1"
_STORE_OFF_PREFIXES = ("+avx512", "+avx10", "+amx")


def _store_target_wanted() -> bool:
    return os.environ.get(TARGET_ENV, "").strip() == STORE_TARGET


def _pin_libraries() -> str | None:
    """NumPy's and OpenBLAS's part of the store target; None where they are pinned, else why not."""
    if "numpy" in sys.modules:
        return "NumPy was imported before solvers"
    os.environ["NPY_DISABLE_CPU_FEATURES"] = _STORE_NUMPY_OFF
    os.environ["OPENBLAS_CORETYPE"] = "Zen"
    return None


_LIBRARIES_UNPINNED = _pin_libraries() if _store_target_wanted() else None


def cache_dir_fallback(package_writable: bool, user_cache_writable: bool, env: dict, tmp: str) -> str | None:
    """Where Numba should cache when neither of its own places can be written (an installed, read-only
    package and no writable HOME): a directory under the system's temporary one, else None (Numba's own
    choice stands).  Without it Numba raises at import ("no locator available"), a traceback, not a line."""
    if env.get("NUMBA_CACHE_DIR") or package_writable or user_cache_writable:
        return None
    return os.path.join(tmp, f"suspension-drops-numba-{os.getuid() if hasattr(os, 'getuid') else 'user'}")


def _writable(path: str) -> bool:
    while path and not os.path.exists(path):
        path = os.path.dirname(path)
    return bool(path) and os.access(path, os.W_OK | os.X_OK)


def _set_cache_dir() -> None:
    import tempfile

    here = os.path.dirname(os.path.abspath(__file__))
    user = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "numba")
    fallback = cache_dir_fallback(_writable(os.path.join(here, "__pycache__")), _writable(user), os.environ,
                                  tempfile.gettempdir())
    if fallback:
        os.environ["NUMBA_CACHE_DIR"] = fallback  # read when numba.core.config is first imported, just below


_set_cache_dir()

from numba.core import config as _config  # noqa: E402  (after NumPy's dispatch is fixed, on purpose)
from numba.core.codegen import get_host_cpu_features as _host_features  # noqa: E402


def _numba_built() -> bool:
    from numba.core.registry import cpu_target

    return "_toplevel_target_context" in vars(cpu_target)  # a cached_property, filled by the first @njit


def _pin_store_target() -> str | None:
    """Point Numba at the store target; None where the whole target is applied, else why it is not."""
    if _LIBRARIES_UNPINNED:
        return _LIBRARIES_UNPINNED
    if _numba_built():
        return "Numba's target was built before solvers"
    from numpy._core._multiarray_umath import __cpu_features__ as numpy_features

    if numpy_features.get("X86_V4"):
        return "NumPy still dispatches AVX-512"
    features = _host_features().split(",")
    if not {"+avx2", "+fma"} <= set(features):
        return "this host lacks AVX2 or FMA"
    _config.CPU_NAME = _STORE_CPU_NAME
    _config.CPU_FEATURES = ",".join("-" + f[1:] if f.startswith(_STORE_OFF_PREFIXES) else f for f in features)
    return None


def _tune_vector_width() -> tuple[str, str]:
    """(the tuning in words, for provenance; the arithmetic this process computes in, as records name it)."""
    if _store_target_wanted():
        why_not = _pin_store_target()
        if why_not is None:
            return (f"store target {STORE_TARGET} (Numba for {_STORE_CPU_NAME} without AVX-512, NumPy and "
                    "OpenBLAS alike)"), STORE_TARGET
        refused = f"native: {TARGET_ENV}={STORE_TARGET} not applied ({why_not})"
        print(f"warning: {refused}", file=sys.stderr)  # asked for and refused: say so, once
        return refused, NATIVE_TARGET
    if os.environ.get("NUMBA_CPU_FEATURES") or os.environ.get("NUMBA_CPU_NAME"):
        return "user NUMBA_CPU_FEATURES/NUMBA_CPU_NAME", NATIVE_TARGET
    if os.environ.get("SUSPENSION_DROPS_VECTOR_WIDTH", "").strip() == "256":
        return "LLVM default (SUSPENSION_DROPS_VECTOR_WIDTH=256)", NATIVE_TARGET
    features = _host_features()
    if "+avx512f" not in features.split(","):
        return "LLVM default (no AVX-512)", NATIVE_TARGET
    if _numba_built():
        return "LLVM default (Numba's target was built before solvers was imported)", NATIVE_TARGET
    _config.CPU_FEATURES = features + ",-prefer-256-bit"
    return "512-bit vectors preferred", NATIVE_TARGET


VECTOR_TUNING, TARGET = _tune_vector_width()

from numba import njit  # noqa: E402  (after the tuning, on purpose)

FASTMATH = {"reassoc", "contract"}


def kernel(**extra):
    """Decorator for hot loops: cached, numpy error model, restricted fast-math."""
    opts = dict(cache=True, error_model="numpy", fastmath=FASTMATH, nogil=True)
    opts.update(extra)
    return njit(**opts)
