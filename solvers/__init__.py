"""Suspension drops settling beside a vertical wall: kernels, integrators, break-up statistics."""
from . import _jit  # noqa: F401  (first: fixes the JIT target before any kernel is compiled)
from . import kernels
from .integrators import ODE113, SOLVERS, Result, integrate
from .rhs import DropRHS
from .scene import Scene

__all__ = ["kernels", "SOLVERS", "integrate", "Result", "ODE113", "DropRHS", "Scene"]
