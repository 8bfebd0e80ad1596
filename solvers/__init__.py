"""Suspension drops settling beside a vertical wall: kernels, integrators, break-up statistics."""
from . import kernels

__all__ = ["kernels"]
