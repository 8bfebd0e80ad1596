"""Property-based checks of the fast kernels against the dense reference and physics."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from solvers.testing.strategies import conditioning_tolerance, configurations

from reference import tensors
from solvers import kernels

walls = st.booleans()


@given(configurations(), walls)
def test_fast_kernel_equals_dense_reference(p, wall):
    fast = kernels.velocities(p, wall)
    dense = tensors.drop_velocities(p, wall)
    tol = conditioning_tolerance(p, wall)[:, None]
    assert np.all(np.abs(fast - dense) <= tol)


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


@given(configurations(), walls)
def test_mirror_symmetry_y(p, wall):
    mirrored = p * np.array([1.0, -1.0, 1.0])
    v = kernels.velocities(p, wall)
    vm = kernels.velocities(mirrored, wall)
    tol = conditioning_tolerance(p, wall)[:, None]
    assert np.all(np.abs(vm - v * np.array([1.0, -1.0, 1.0])) <= 2 * tol)


@given(configurations(), walls, st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_translation_parallel_to_wall(p, wall, sx, sy):
    shifted = p + np.array([sx, sy, 0.0])
    tol = conditioning_tolerance(p, wall)[:, None]
    # the shift itself is rounded: allow the shift's relative rounding on top
    tol = tol * (1.0 + 10 * (abs(sx) + abs(sy)))
    assert np.all(np.abs(kernels.velocities(shifted, wall) - kernels.velocities(p, wall)) <= 4 * tol)


@given(configurations(max_n=10))
def test_wall_recedes_to_free_space(p):
    free = kernels.velocities(p, False)
    errors = []
    for lift in (1e2, 1e3, 1e4):
        errors.append(np.abs(kernels.velocities(p + [0, 0, lift], True) - free).max())
    # image terms decay like 1/h: each factor 10 in h cuts the difference ~10x
    assert errors[1] < 0.2 * errors[0] and errors[2] < 0.2 * errors[1]
    assert errors[2] < 1e-3


@given(configurations(), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(0.1, 4.0))
def test_linear_in_force(p, fx, fy, c):
    f1 = np.array([fx, fy, 0.0])
    f2 = np.array([1.0, -0.5, 0.0])
    u1 = kernels.point_force_velocities(p, f1)
    u2 = kernels.point_force_velocities(p, f2)
    u12 = kernels.point_force_velocities(p, c * f1 + f2)
    scale = max(np.abs(u1).max() * c, np.abs(u2).max(), 1e-300)
    assert np.allclose(u12, c * u1 + u2, rtol=0, atol=1e-10 * scale)


@given(configurations(), walls, st.randoms(use_true_random=False))
def test_permutation_equivariance(p, wall, rnd):
    perm = list(range(len(p)))
    rnd.shuffle(perm)
    perm = np.array(perm)
    v = kernels.velocities(p, wall)
    vp = kernels.velocities(p[perm], wall)
    tol = conditioning_tolerance(p, wall)[perm][:, None]
    assert np.all(np.abs(vp - v[perm]) <= 2 * tol)


@given(configurations(min_n=2, max_n=40), walls)
def test_mixed_precision_close_to_float64(p, wall):
    """float32 pair arithmetic on float-float coordinates: error ~ float32 eps times the conditioning bound,
    whatever the extent of the cloud (no eps32 * extent / separation term, which plain float32 coordinates had)."""
    v64 = kernels.velocities(p, wall)
    v32 = kernels.velocities(p, wall, precision="mixed")
    tol = conditioning_tolerance(p, wall)[:, None] * (np.finfo(np.float32).eps / np.finfo(float).eps)
    assert np.all(np.abs(v32 - v64) <= 4.0 * tol)


def test_unknown_precision_is_refused():
    with pytest.raises(ValueError, match="precision must be one of float64, mixed"):
        kernels.velocities(np.ones((2, 3)), True, precision="float16")


@pytest.mark.parametrize("h", [math.inf, 5.0, 1.0, 0.55])
@pytest.mark.parametrize("scene", ["ball", "tail-1000D", "stretched-300D"])
def test_mixed_precision_on_drop_scenes_within_1e5(h, scene):
    """The bound asked of mixed precision: within 1e-5 of the largest float64 velocity, on N = 700 drops
    as the protocol starts them; with a tail of 100 particles strung 200-1000 D behind the body (as late
    in a run: the centroid then lies ~100 D from the body, where float32 coordinates would resolve
    only ~1e-5 D); and with the whole cloud stretched 300 D along gravity."""
    from solvers import Scene

    for seed in range(3):
        p = Scene(700, h, seed).y0().reshape(-1, 3).copy()
        rng = np.random.default_rng(seed)
        if scene == "tail-1000D":
            p[:100, 0] += rng.uniform(200.0, 1000.0, 100)
        elif scene == "stretched-300D":
            p[:, 0] *= 300.0
        v64 = kernels.velocities(p, math.isfinite(h))
        v32 = kernels.velocities(p, math.isfinite(h), precision="mixed")
        assert np.abs(v32 - v64).max() <= 1e-5 * np.abs(v64).max()
