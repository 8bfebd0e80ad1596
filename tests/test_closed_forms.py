"""Kernels and the dense reference against closed forms."""
from __future__ import annotations

import numpy as np
import pytest

from reference import closed_forms, tensors
from solvers import kernels


@pytest.mark.parametrize("h", [0.3, 1.0, 7.5, 120.0])
def test_single_particle_parallel_wall_correction(h):
    """In physical units (the drop's units are the conformance suite's wall_self_parallel): 3F/(32 pi eta h)."""
    u = kernels.point_force_velocities([[0.0, 0.0, h]], [-2.0, 0.0, 0.0], eta=0.7)
    assert u[0, 0] == pytest.approx(closed_forms.wall_self_parallel(2.0, h, 0.7), rel=1e-14)


@pytest.mark.parametrize("h", [0.3, 2.0])
def test_reference_normal_wall_correction(h):
    u = tensors.velocities(np.array([[0.0, 0.0, h]]), np.array([0.0, 0.0, -1.5]), wall=True, eta=2.0)
    assert u[0, 2] == pytest.approx(closed_forms.wall_self_normal(1.5, h, 2.0), rel=1e-13)
    assert abs(u[0, 0]) < 1e-15 and abs(u[0, 1]) < 1e-15


def test_free_space_no_image_terms_at_all():
    # below the wall is legal without a wall: nothing of the wall is computed or checked
    v = kernels.velocities([[0.0, 0.0, -1.0], [0.0, 0.0, -2.0]], wall=False)
    assert np.all(np.isfinite(v))


def test_units_upsilon_is_half():
    assert closed_forms.drop_velocity(2.0, 3.0, 0.5) == pytest.approx(2 * 2.0 / (5 * np.pi * 0.5 * 3.0))
    assert closed_forms.drop_velocity_dimensionless() == 0.5
