"""Kernels and the dense reference against closed forms."""
from __future__ import annotations

import numpy as np
import pytest

from reference import closed_forms, tensors
from solvers import kernels
from solvers.scene import ball_points


@pytest.mark.parametrize("h", [0.3, 1.0, 7.5, 120.0])
def test_single_particle_parallel_wall_correction(h):
    v = kernels.velocities([[0.4, -1.2, h]], wall=True)
    expected = closed_forms.wall_self_parallel_dimensionless(1, h)
    assert v[0, 0] == pytest.approx(expected, rel=1e-14)
    assert v[0, 1] == 0.0 and v[0, 2] == 0.0
    # physical units: the wall slows the particle by 3F/(32 pi eta h)
    u = kernels.point_force_velocities([[0.0, 0.0, h]], [-2.0, 0.0, 0.0], eta=0.7)
    assert u[0, 0] == pytest.approx(closed_forms.wall_self_parallel(2.0, h, 0.7), rel=1e-14)


@pytest.mark.parametrize("h", [0.3, 2.0])
def test_reference_normal_wall_correction(h):
    u = tensors.velocities(np.array([[0.0, 0.0, h]]), np.array([0.0, 0.0, -1.5]), wall=True, eta=2.0)
    assert u[0, 2] == pytest.approx(closed_forms.wall_self_normal(1.5, h, 2.0), rel=1e-13)
    assert abs(u[0, 0]) < 1e-15 and abs(u[0, 1]) < 1e-15


def test_single_particle_far_from_walls_is_at_rest():
    assert np.all(kernels.velocities([[1.0, 2.0, 3.0]], wall=False) == 0.0)


def test_free_space_no_image_terms_at_all():
    # below the wall is legal without a wall: nothing of the wall is computed or checked
    v = kernels.velocities([[0.0, 0.0, -1.0], [0.0, 0.0, -2.0]], wall=False)
    assert np.all(np.isfinite(v))


def test_mean_drop_velocity_matches_exact_ensemble_mean():
    """Mean over drops of the mean particle velocity: -(N-1)/N * upsilon along x."""
    n, drops = 100, 400
    means = np.array([kernels.velocities(ball_points(n, 20261212 + k), False)[:, 0].mean() for k in range(drops)])
    expected = -closed_forms.mean_point_drop_velocity_dimensionless(n)
    sem = means.std(ddof=1) / np.sqrt(drops)
    assert abs(means.mean() - expected) < 4.0 * sem
    # and the error bar itself is small enough for the check to mean something
    assert sem < 0.01 * abs(expected)


def test_units_upsilon_is_half():
    assert closed_forms.drop_velocity(2.0, 3.0, 0.5) == pytest.approx(2 * 2.0 / (5 * np.pi * 0.5 * 3.0))
    assert closed_forms.drop_velocity_dimensionless() == 0.5
