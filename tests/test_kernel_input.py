"""Bad input to the kernels: a clear ValueError/TypeError naming the parameter."""
from __future__ import annotations

import numpy as np
import pytest

from solvers import kernels


@pytest.mark.parametrize(
    "positions, match",
    [
        (np.zeros((3, 2)), r"positions must have shape \(N, 3\)"),
        (np.zeros(3), r"positions must have shape \(N, 3\)"),
        (np.zeros((0, 3)), "at least one particle"),
        (np.array([[0.0, 0.0, np.nan]]), "positions must be finite: particle 0"),
        (np.array([[0.0, 0.0, 1.0], [np.inf, 0.0, 1.0]]), "positions must be finite: particle 1"),
        (np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]), "particle 1 is at z = 0.0, at or below the wall"),
        (np.array([[0.0, 0.0, -0.5]]), "at or below the wall"),
    ],
)
def test_bad_positions_raise_value_error(positions, match):
    with pytest.raises(ValueError, match=match):
        kernels.velocities(positions, wall=True)


@pytest.mark.parametrize("positions", [[["a", "b", "c"]], np.array([[1 + 1j, 0, 1]])])
def test_non_numeric_positions_raise_type_error(positions):
    with pytest.raises(TypeError, match="positions must be an"):
        kernels.velocities(positions, wall=True)


def test_force_normal_to_wall_is_refused():
    with pytest.raises(ValueError, match="force must be parallel to the wall"):
        kernels.point_force_velocities([[0.0, 0.0, 1.0]], [0.0, 0.0, -1.0], wall=True)


def test_force_any_direction_without_wall():
    u = kernels.point_force_velocities([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], [0.0, 0.0, -1.0], wall=False)
    assert np.all(np.isfinite(u))


@pytest.mark.parametrize("eta", [0.0, -1.0, np.inf, np.nan])
def test_bad_viscosity(eta):
    with pytest.raises(ValueError, match="eta must be a positive finite number"):
        kernels.point_force_velocities([[0.0, 0.0, 1.0]], [-1.0, 0.0, 0.0], eta=eta)


def test_input_is_not_modified_or_clipped():
    p = np.array([[0.0, 0.0, 1e-50]])
    before = p.copy()
    v = kernels.velocities(p, wall=True)
    assert np.array_equal(p, before)
    assert v[0, 0] > 1e48  # huge, honest, not clipped
