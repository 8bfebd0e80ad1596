"""Input checks shared by every public entry point.

Each raises InputError (a ValueError) or InputTypeError (also a TypeError)
naming the parameter, the value and what is allowed: bad input the user can
fix, which the CLI turns into a one-line message and exit status 2.  Any
other exception is a defect (exit 1).
"""
from __future__ import annotations

import math
import numbers

import numpy as np


class InputError(ValueError):
    """Bad input or environment the user can fix (the CLI: one line, exit 2)."""


class InputTypeError(InputError, TypeError):
    """Input of the wrong type (still a TypeError for callers of the API)."""


def positions_array(positions, wall: bool, name: str = "positions") -> np.ndarray:
    """Return `positions` as a C-contiguous float64 (N, 3) array or raise."""
    try:
        arr = np.asarray(positions)
    except Exception as exc:  # ragged lists and the like
        raise InputTypeError(f"{name} must be an (N, 3) array of floats: {exc}") from None
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise InputTypeError(f"{name} must be an (N, 3) array of floats, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name} must have shape (N, 3), got {arr.shape}")
    if arr.shape[0] < 1:
        raise InputError(f"{name} must hold at least one particle, got shape {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise InputError(f"{name} must be finite: particle {bad} is {arr[bad].tolist()}")
    if wall:
        zmin = int(np.argmin(arr[:, 2]))
        if arr[zmin, 2] <= 0.0:
            raise InputError(
                f"{name}: particle {zmin} is at z = {float(arr[zmin, 2])!r}, at or below the wall "
                "(the fluid is z > 0)"
            )
    return arr


def positive_finite(value, name: str) -> float:
    """A positive finite real number (rtol, atol, dt, t_max, eta...)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputTypeError(f"{name} must be a positive finite number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise InputError(f"{name} must be a positive finite number, got {value!r}")
    return value


def positive_int(value, name: str) -> int:
    """A positive integer (N, seed counts, workers)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputTypeError(f"{name} must be a positive integer, got {value!r}")
    if value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def nonnegative_int(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputTypeError(f"{name} must be a non-negative integer, got {value!r}")
    if value < 0:
        raise InputError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def h_over_d(value, name: str = "h_over_d") -> float:
    """Distance of the drop centre from the wall in D: > 0.5 (drop clear of the wall) or inf."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputTypeError(f"{name} must be a number > 0.5 or inf, got {value!r}")
    value = float(value)
    if math.isnan(value) or value <= 0.5:
        raise InputError(
            f"{name} must be > 0.5 (the drop of diameter 1 must not touch the wall) or inf, "
            f"got {value!r}"
        )
    if math.isfinite(value) and value > MAX_FINITE_H:
        raise InputError(f"{name} = {value:g} is beyond {MAX_FINITE_H:g}, where the wall's images move the drop by "
                         f"less than 1e-6 of its speed and the heights lose their digits: use inf (no wall)")
    return value


MAX_FINITE_H = 1e6  # h/D beyond this is no wall in any statistic, and z = h loses float64 digits of the drop
