"""Suspension drops settling beside a vertical wall: kernels, integrators, break-up statistics."""
from . import _jit  # noqa: F401  (first: fixes the JIT target before any kernel is compiled)
from . import kernels
from .integrators import METHODS, ODE113, FixedStep, Result, Tolerance, integrate
from .rhs import DropRHS
from .scene import Scene
from .ensemble.frames import load_store

__all__ = ["kernels", "METHODS", "integrate", "Result", "ODE113", "Tolerance", "FixedStep", "DropRHS", "Scene", "load_store"]
