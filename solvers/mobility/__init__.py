"""One mobility interface in front of every velocity sum (libMobility's `Mobility` is the anchor).

    kernel = make_kernel(n, geometry, model, precision, backend)   # configured once, checked once
    kernel(positions, out)                                         # the hot call: arrays only, no allocation

Geometry (`FreeSpace`, `Wall`) and model (`PointForces(images=...)`, the wall rungs of the model ladder;
`FiniteSize(radius)`, RPY spheres) are values; backends are siblings in one registry (`BACKENDS`: the CPU's Numba sums, the CUDA sums), each
offering the two pair sums "free" and "wall" with one call.  The pair formulas live once, in pairs.py, and
both backends compile them.  A rung below "blake" is a free-space sum from the backend, plus (for "drift")
the O(N) linearised image field on the host.

Velocities are dimensionless, in D/tau with lengths in D, for forces along -x: v = scale * sum, with
scale = drop_scale(N) = -5 / (32 N) unless another is given.
"""
from __future__ import annotations

import importlib
import inspect
import math
from dataclasses import dataclass
from enum import StrEnum

from ..plugins import Provider, Registry
from ..validation import InputError, InputTypeError, positive_int
from .geometry import FREE_SPACE, NEAR, WALL, FreeSpace, Wall, geometry_for
from .models import (DEFAULT_WALL_MODEL, POINT_FORCES, POINT_SIZE, SIZE_RULES, SIZES, WALL_MODELS, FiniteSize, PointForces,
                     check_size, check_wall_model, radius_for, v0_in_d_per_tau)
from .precision import PRECISIONS, SUMS, Precision, Sums, check_precision, check_sums
from .drift import DriftSum

__all__ = ["make_kernel", "drop_scale", "FreeSpace", "Wall", "FREE_SPACE", "WALL", "geometry_for", "PointForces",
           "POINT_FORCES", "WALL_MODELS", "DEFAULT_WALL_MODEL", "FiniteSize", "SIZES", "SIZE_RULES", "POINT_SIZE", "check_size",
           "radius_for", "v0_in_d_per_tau", "model_for", "PRECISIONS", "Precision", "BACKENDS", "Backend", "check_backend",
           "check_precision", "check_wall_model", "NEAR", "Sums", "SUMS", "check_sums", "sums_for", "has_reciprocal_sum", "has_tile_sum",
           "BackendPlugin",
           "backend_provider_of"]

# name -> "module:class" of its pair sum, imported on first use (the CUDA target needs numba-cuda and a GPU)
BUILTIN_BACKENDS = {"cpu": "solvers.mobility.cpu:CpuSum", "cuda": "solvers.mobility.cuda:CudaSum"}


@dataclass(frozen=True)
class BackendPlugin:
    """A pair-sum class from outside the package, and who supplies it.

    Its contract is the built-ins' (cpu.CpuSum): cls(n, pairs, precision, scale, radius=None) for pairs "free"
    or "wall", radius None for point forces (else RPY spheres, which a backend may refuse with an InputError
    or NotImplementedError); the instance's __call__(positions, out) writes the N x 3 velocities into the
    float64 array out and returns it.  `precisions` (a class attribute, default ("float64",)) lists the
    arithmetics it offers.
    """

    cls: type
    provider: Provider

    @property
    def precisions(self) -> tuple:
        return tuple(getattr(self.cls, "precisions", (Precision.FLOAT64.value,)))


def backend_from_plugin(name: str, obj, provider: Provider) -> BackendPlugin:
    if not isinstance(obj, type) or not callable(getattr(obj, "__call__", None)):
        raise TypeError(f"{obj!r} is not a pair-sum class (a class whose instances are called as sum(positions, out))")
    try:
        inspect.signature(obj).bind(2, "free", "float64", 1.0, radius=None)
    except TypeError as exc:
        raise TypeError(f"{obj.__name__}(n, pairs, precision, scale, radius=None) cannot be called: {exc}") from None
    entry = BackendPlugin(obj, provider)
    bad = [p for p in entry.precisions if p not in PRECISIONS]
    if bad:
        raise ValueError(f"{obj.__name__}.precisions holds {bad}: the precisions are {', '.join(PRECISIONS)}")
    return entry


# the built-ins, then the pair sums installed under the entry-point group, then any package.module:Class asked for
BACKENDS = Registry("suspension_drops.backends", BUILTIN_BACKENDS, backend_from_plugin, "backend")


def drop_scale(n: int) -> float:
    """Factor from 8*pi*eta*u/F (lengths in D) to D/tau for a force along -x."""
    return -5.0 / (32.0 * n)


class Backend(StrEnum):
    """Where the velocity sums run.  A str, so a record and a key spell it as before ("cpu", "cuda")."""
    CPU = "cpu"
    CUDA = "cuda"


def check_backend(backend, here: bool = True) -> Backend | str:
    """The backend if it is registered or a loadable plugin (and, with `here`, usable on this machine), else
    an InputError saying why (no GPU, a plugin that failed, ...).  A built-in comes back a Backend, a plugin
    as its name."""
    if not isinstance(backend, str):
        raise InputError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    if backend not in BUILTIN_BACKENDS:
        BACKENDS.lookup(backend)
        return backend
    backend = Backend(backend)
    if backend == Backend.CUDA and here:
        from .cuda import cuda_module  # deferred: the CUDA target needs numba-cuda and a GPU

        cuda_module()
    return backend


def backend_provider_of(backend: str) -> Provider | None:
    """Who supplies a plugin backend (None for a built-in)."""
    return None if backend in BUILTIN_BACKENDS else BACKENDS.lookup(backend).provider


def _backend_sum(backend: str, precision: str):
    entry = BACKENDS.lookup(check_backend(backend))
    if isinstance(entry, BackendPlugin):
        if precision not in entry.precisions:
            raise InputError(f"backend {backend} offers precision {', '.join(entry.precisions)}, not {precision}")
        return entry.cls
    module, name = entry.split(":")
    return getattr(importlib.import_module(module), name)


def model_for(images: str, size: str, n: int):
    """The model value of a drop: point forces with a wall rung, or spheres of the size rule's radius at N."""
    if check_size(size) == POINT_SIZE:
        return PointForces(images)
    return FiniteSize(radius_for(size, n), images, rule=size)


def has_reciprocal_sum(model, backend: str = "cpu") -> bool:
    """Whether a reciprocal wall sum exists for this model on this backend: the CPU's and the CUDA backend's, for
    point forces.  The one rule: sums_for refuses a reciprocal sum outside it, and a preset that names one falls
    back to ordered."""
    return isinstance(model, PointForces) and backend in (Backend.CPU, Backend.CUDA)


def has_tile_sum(model, precision: str, backend: str = "cpu") -> bool:
    """Whether the "tiles" sums exist for this model, arithmetic and backend: the CPU's float32 tiles, for point
    forces in mixed precision.  The one rule: sums_for refuses them outside it."""
    return isinstance(model, PointForces) and check_precision(precision) == Precision.MIXED and backend == "cpu"


def sums_for(sums, has_wall: bool, model, backend: str = "cpu", precision: str = "float64") -> Sums:
    """The order a kernel of this model sums its pairs in (precision.Sums), decided here once for make_kernel and
    DropSpec: the ordered and reciprocal orders differ only in the full-image wall sum, so free space and the
    free-space rungs (none, drift) take the one they have; the reciprocal order only where has_reciprocal_sum
    says.  The tiles are a sum of their own in free space too (free_sum_tiles), for the full-image wall and free
    space only, where has_tile_sum says."""
    sums = check_sums(sums)
    if sums == Sums.TILES:
        if not has_tile_sum(model, precision, backend):
            raise InputError("sums 'tiles' is the CPU's mixed-precision sum of point forces; got "
                             f"{model!r} in {str(precision)} precision on backend {str(backend)!r}: use precision "
                             "'mixed', or sums 'ordered' or 'reciprocal'")
        if has_wall and model.images != DEFAULT_WALL_MODEL:
            raise InputError(f"sums 'tiles' sums free space or every image (model 'blake'); the rung "
                             f"{model.images!r} has no tile sum: use sums 'ordered'")
        return sums
    if not has_wall or (isinstance(model, PointForces) and model.images != DEFAULT_WALL_MODEL):
        return Sums.ORDERED
    if sums == Sums.RECIPROCAL and not has_reciprocal_sum(model, backend):
        raise InputError("sums 'reciprocal' is the cpu and cuda backends' wall sum of point forces with every image "
                         "(model 'blake'); "
                         f"got {model!r} on backend {str(backend)!r}: use sums 'ordered'")
    return sums


def _finite_nonzero(value, name: str) -> float:
    """The kernel's prefactor: any finite non-zero number (its sign is the force's direction)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a finite non-zero number, got {value!r}") from None
    if not (math.isfinite(v) and v != 0.0):
        raise InputError(f"{name} must be a finite non-zero number, got {value!r}")
    return v


def make_kernel(n: int, geometry=FREE_SPACE, model: PointForces | FiniteSize = POINT_FORCES,
                precision: str = "float64", backend: str = "cpu", scale: float | None = None,
                sums: str = Sums.ORDERED):
    """A velocity kernel for N point forces or spheres: kernel(positions (N, 3) or flat, out) writes into out,
    returns it.  sums: the order the wall sum visits the pairs (precision.Sums)."""
    n = positive_int(n, "n")  # 2.7 is not silently 2, and 0 is not a ZeroDivisionError
    precision = check_precision(precision)
    if not isinstance(model, (PointForces, FiniteSize)):
        raise InputError(f"model must be a PointForces or a FiniteSize, got {model!r}")
    if not isinstance(geometry, (FreeSpace, Wall)):
        raise InputError(f"geometry must be FreeSpace() or Wall(), got {geometry!r}")
    pair_sum = _backend_sum(backend, precision)
    scale = drop_scale(n) if scale is None else _finite_nonzero(scale, "scale")
    sums = sums_for(sums, geometry.has_wall, model, backend, precision)
    if isinstance(model, FiniteSize):
        return pair_sum(n, "wall" if geometry.has_wall else "free", precision, scale, radius=model.radius)
    images = model.images if geometry.has_wall else "none"
    if images == "blake":
        return pair_sum(n, "wall", precision, scale, **({"sums": sums} if sums != Sums.ORDERED else {}))
    free = pair_sum(n, "free", precision, scale, **({"sums": sums} if sums == Sums.TILES else {}))
    if images == "none":
        return free
    return DriftSum(free, scale)
