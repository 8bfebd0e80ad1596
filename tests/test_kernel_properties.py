"""Property-based checks of the fast kernels beyond the conformance suite (solvers.testing, held to the built-ins
in test_conformance_builtins.py: the dense reference, the symmetries, the free-space limit, the precision bounds):
any force direction, the reference's own no-slip and reciprocity, linearity."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from solvers.testing.strategies import conditioning_tolerance, configurations

from reference import tensors
from solvers import kernels

walls = st.booleans()


@given(configurations(), st.floats(-np.pi, np.pi), st.floats(0.1, 10.0))
def test_any_parallel_force_equals_dense_reference(p, angle, eta):
    force = np.array([np.cos(angle), np.sin(angle), 0.0]) * 2.5
    fast = kernels.point_force_velocities(p, force, eta=eta, wall=True)
    dense = tensors.velocities(p, force, wall=True, eta=eta)
    n = len(p)
    # conditioning_tolerance is in drop units; convert to |F|/(8 pi eta) units
    tol = conditioning_tolerance(p, True)[:, None] * (32.0 * n / 5.0) * 2.5 / (8 * np.pi * eta)
    assert np.all(np.abs(fast - dense) <= 2 * tol)


@given(configurations(max_n=8), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(0.0, 2.0))
def test_reference_no_slip_on_wall(p, x, y, unused):
    field = np.array([x, y, 0.0])
    for source in p:
        assert np.abs(tensors.blake(field, source)).max() <= 1e-12 * np.abs(tensors.oseen(field - source)).max()


@given(configurations(min_n=2, max_n=2))
def test_reference_reciprocity(p):
    a, b = p
    assert np.allclose(tensors.blake(a, b), tensors.blake(b, a).T, rtol=1e-12, atol=1e-14)


@given(configurations(min_n=2, max_n=2), st.floats(-np.pi, np.pi))
def test_kernel_reciprocity(p, angle):
    """G_ij(a, b) = G_ji(b, a) seen through the kernel: u_a . e_j with force e_i on b."""
    e1 = np.array([np.cos(angle), np.sin(angle), 0.0])
    e2 = np.array([-np.sin(angle), np.cos(angle), 0.0])

    scales = []

    def mutual(force):
        # velocity induced by the other particle only: remove each one's wall self term
        u = kernels.point_force_velocities(p, force, wall=True)
        scales.append(np.abs(u).max())
        for k in range(2):
            u[k] -= kernels.point_force_velocities(p[k : k + 1], force, wall=True)[0]
        return u

    u1, u2 = mutual(e1), mutual(e2)
    # the subtraction of the self terms leaves their rounding behind
    scale = max(scales)
    # G_e2,e1(a, b) = G_e1,e2(b, a)
    assert abs(u1[0] @ e2 - u2[1] @ e1) <= 1e-11 * scale
    assert abs(u1[0] @ e1 - u1[1] @ e1) <= 1e-11 * scale


@given(configurations(), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(0.1, 4.0))
def test_linear_in_force(p, fx, fy, c):
    f1 = np.array([fx, fy, 0.0])
    f2 = np.array([1.0, -0.5, 0.0])
    u1 = kernels.point_force_velocities(p, f1)
    u2 = kernels.point_force_velocities(p, f2)
    u12 = kernels.point_force_velocities(p, c * f1 + f2)
    scale = max(np.abs(u1).max() * c, np.abs(u2).max(), 1e-300)
    assert np.allclose(u12, c * u1 + u2, rtol=0, atol=1e-10 * scale)


def test_unknown_precision_is_refused():
    with pytest.raises(ValueError, match="precision must be one of float64, mixed"):
        kernels.velocities(np.ones((2, 3)), True, precision="float16")


