"""One place for the JIT policy of every compiled kernel.

`reassoc` and `contract` let LLVM vectorize the per-row reductions and fuse
multiply-adds; `nnan`/`ninf` are deliberately *not* enabled, because the
integrators rely on a NaN or inf reaching them when a configuration turns
singular (two particles meeting), and fast-math would be free to drop it.
"""
from numba import njit

FASTMATH = {"reassoc", "contract"}


def kernel(**extra):
    """Decorator for hot loops: cached, numpy error model, restricted fast-math."""
    opts = dict(cache=True, error_model="numpy", fastmath=FASTMATH, nogil=True)
    opts.update(extra)
    return njit(**opts)
