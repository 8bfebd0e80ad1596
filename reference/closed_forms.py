"""Closed-form results the kernels and integrators are checked against."""
from __future__ import annotations

import math


def wall_self_parallel(force: float, h: float, eta: float = 1.0) -> float:
    """Speed change of a point force parallel to a wall at height h: 3F/(32 pi eta h) (slower)."""
    return 3.0 * force / (32.0 * math.pi * eta * h)


def wall_self_normal(force: float, h: float, eta: float = 1.0) -> float:
    """Speed change of a point force normal to a wall at height h: 3F/(16 pi eta h) (slower)."""
    return 3.0 * force / (16.0 * math.pi * eta * h)


def wall_self_parallel_dimensionless(n: int, h_over_d: float) -> float:
    """The same in D/tau for one of N particles of a drop: 15 / (128 N h/D)."""
    return 15.0 / (128.0 * n * h_over_d)


def drop_velocity(total_force: float, diameter: float, eta: float = 1.0) -> float:
    """Settling velocity of a spherical suspension drop (Hadamard-Rybczynski, same fluid): 2F/(5 pi eta D)."""
    return 2.0 * total_force / (5.0 * math.pi * eta * diameter)


def drop_velocity_dimensionless() -> float:
    """upsilon in units D/tau (tau = D / (2 upsilon)): 1/2."""
    return 0.5


def mean_point_drop_velocity_dimensionless(n: int) -> float:
    """Exact ensemble mean of the mean particle velocity of N uniform points in a ball.

    In the moving frame the self term is absent, so each particle feels the
    other N-1: the ensemble mean is (N-1)/N * upsilon, here in D/tau.
    """
    return (n - 1) / n * drop_velocity_dimensionless()
