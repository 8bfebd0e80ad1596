"""Finite-size spheres (RPY, beside the wall Swan & Brady 2007): the kernels against the independent dense
reference (reference/rpy.py), the reference against the closed forms and against the operator it comes
from, and the mobility's symmetry, definiteness and a -> 0 limit (issue 30)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from solvers.testing.strategies import sphere_configurations, sphere_tolerance

from reference import rpy, tensors
from solvers.mobility import FREE_SPACE, WALL, FiniteSize, PointForces, drop_scale, make_kernel, radius_for
from solvers.validation import InputError

EPS_RATIO = np.finfo(np.float32).eps / np.finfo(float).eps


def kernel_velocities(p, a, wall, precision="float64"):
    k = make_kernel(len(p), WALL if wall else FREE_SPACE, FiniteSize(a), precision)
    return k(p, np.empty_like(p))


@settings(max_examples=60, deadline=None)
@given(sphere_configurations(), st.booleans())
def test_kernel_equals_the_dense_reference_overlaps_and_near_wall_included(case, wall):
    p, a = case
    fast = kernel_velocities(p, a, wall)
    dense = rpy.drop_velocities(p, a, wall)
    assert np.all(np.abs(fast - dense) <= sphere_tolerance(p, a, wall)[:, None])


@settings(max_examples=40, deadline=None)
@given(sphere_configurations(min_n=2), st.booleans())
def test_mixed_precision_within_float32_eps_of_the_conditioning_bound(case, wall):
    p, a = case
    v64 = kernel_velocities(p, a, wall)
    v32 = kernel_velocities(p, a, wall, "mixed")
    assert np.all(np.abs(v32 - v64) <= 4.0 * EPS_RATIO * sphere_tolerance(p, a, wall)[:, None])


@settings(max_examples=40, deadline=None)
@given(sphere_configurations(min_n=2, max_n=12), st.booleans())
def test_mobility_is_symmetric_positive_definite(case, wall):
    p, a = case
    m = rpy.dense_matrix(p, a, wall)
    scale = np.abs(m).max()
    assert np.abs(m - m.T).max() <= 1e-12 * scale
    assert np.linalg.eigvalsh(0.5 * (m + m.T)).min() > 0.0


@pytest.mark.parametrize("x", [0.02, 0.1, 0.3, 0.6, 0.9, 1.0])
def test_single_sphere_self_mobility_is_swan_and_bradys(x):
    """Parallel 1 - 9x/16 + x^3/8 - x^5/16 from the kernel (the force column along x, in the V0 frame); and
    the reference's pair formula at coincidence, parallel and normal 1 - 9x/8 + x^3/2 - x^5/8, with x = a/h."""
    a = 0.05
    h = a / x
    u = kernel_velocities(np.array([[0.3, -0.2, h]]), a, True)[0]
    par = 1.0 - 9.0 * x / 16.0 + x**3 / 8.0 - x**5 / 16.0
    nor = 1.0 - 9.0 * x / 8.0 + x**3 / 2.0 - x**5 / 8.0
    assert u[0] == pytest.approx(drop_scale(1) * 4.0 / (3.0 * a) * (par - 1.0), rel=1e-13)
    assert u[1] == 0.0 and u[2] == 0.0
    r = np.array([0.3, -0.2, h])
    at_coincidence = rpy.wall_pair_correction(r, r, a) + 4.0 / (3.0 * a) * np.eye(3)
    np.testing.assert_allclose(np.diag(at_coincidence), 4.0 / (3.0 * a) * np.array([par, par, nor]), rtol=1e-13)
    assert np.abs(at_coincidence - np.diag(np.diag(at_coincidence))).max() < 1e-12 / a


def test_a_sphere_reaching_the_wall_stops_there():
    """Within a of the wall a sphere is lifted to a and damped by h/a: its velocity goes to zero with h
    in the lab frame: V0-frame velocity plus V0 (along -x, drop_scale < 0)."""
    a = 0.05
    v0 = drop_scale(1) * 4.0 / (3.0 * a)
    lab = [kernel_velocities(np.array([[0.0, 0.0, h]]), a, True)[0, 0] + v0 for h in (a, a / 2, a / 10, 0.0)]
    par_at_a = 1.0 - 9.0 / 16.0 + 1.0 / 8.0 - 1.0 / 16.0
    np.testing.assert_allclose(lab, [v0 * par_at_a * w * w for w in (1.0, 0.5, 0.1, 0.0)], rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("r_over_a", [2.5, 4.0, 10.0, 40.0])
def test_two_spheres_side_by_side_and_one_above_the_other(r_over_a):
    """Free space, far form (r >= 2a): (U - V0)/V0 = 3a/(2r) - a^3/r^3 along the line of centres and
    3a/(4r) + a^3/(2r^3) across it (the RPY approximation of the two-sphere problem, Kim & Karrila 1991)."""
    a = 0.05
    r = r_over_a * a
    for axis, closed in ((0, 1.5 / r_over_a - r_over_a**-3), (1, 0.75 / r_over_a + 0.5 * r_over_a**-3)):
        p = np.zeros((2, 3))
        p[1, axis] = r
        u = kernel_velocities(p, a, False)
        v0 = drop_scale(2) * 4.0 / (3.0 * a)
        np.testing.assert_allclose(u[:, 0] / v0, closed, rtol=1e-13)
        assert np.abs(u[:, 1:]).max() < 1e-15


def test_overlap_form_is_continuous_at_contact_and_tends_to_one_sphere():
    a = 0.05
    v0 = drop_scale(2) * 4.0 / (3.0 * a)
    for axis in (0, 1):
        at = []
        for r in (2 * a * (1 - 1e-9), 2 * a * (1 + 1e-9)):
            p = np.zeros((2, 3))
            p[1, axis] = r
            at.append(kernel_velocities(p, a, False)[0, 0])
        assert at[0] == pytest.approx(at[1], rel=1e-7)
    p = np.array([[0.0, 0.0, 0.0], [1e-9 * a, 0.0, 0.0]])
    assert kernel_velocities(p, a, False)[0, 0] == pytest.approx(v0, rel=1e-7)  # pair term -> self term


def _laplacian(f, x, step):
    """Fourth-order central-difference Laplacian of a tensor field f at x."""
    w = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / (12.0 * step * step)
    total = 0.0
    for k in range(3):
        for c, s in zip(w, (-2, -1, 0, 1, 2)):
            e = np.zeros(3)
            e[k] = s * step
            total = total + c * f(x + e)
    return total


@pytest.mark.parametrize("case", range(4))
def test_swan_brady_is_the_rpy_operator_on_blakes_tensor(case):
    """The pair mobility beside the wall is (1 + a^2/6 lap_x)(1 + a^2/6 lap_y) of Blake's tensor G(x, y)
    (Swan & Brady 2007, eq. 4), checked order by order in a^2 against finite differences of the separate
    Blake reference (reference/tensors.py): the a^2 coefficient is (lap_x + lap_y) G / 6, the a^4 one
    lap_x lap_y G / 36."""
    rng = np.random.default_rng(20261217 + case)
    x = np.array([0.0, 0.0, rng.uniform(0.8, 2.0)])
    y = rng.uniform(-1.0, 1.0, 3) * [1.5, 1.5, 0.0] + [0.0, 0.0, rng.uniform(0.5, 2.0)]
    pair = lambda a: rpy.rpy_free(x - y, a) + rpy.wall_pair_correction(x, y, a)  # noqa: E731
    a1, a2 = 0.02, 0.04  # far form (r > 2a), both heights > a: the formula is a polynomial in a^2
    g = tensors.blake(x, y)
    # M(a) = G + a^2 C2 + a^4 C4: two radii give C2 and C4
    d1, d2 = (pair(a1) - g) / a1**2, (pair(a2) - g) / a2**2
    c4 = (d2 - d1) / (a2**2 - a1**2)
    c2 = d1 - a1**2 * c4
    step = 0.02 * min(np.linalg.norm(x - y), x[2], y[2])
    lap_x = _laplacian(lambda u: tensors.blake(u, y), x, step)
    lap_y = _laplacian(lambda v: tensors.blake(x, v), y, step)
    lap_xy = _laplacian(lambda v: _laplacian(lambda u: tensors.blake(u, v), x, step), y, step)
    np.testing.assert_allclose(c2, (lap_x + lap_y) / 6.0, atol=1e-6 * np.abs(lap_x).max())
    np.testing.assert_allclose(c4, lap_xy / 36.0, atol=1e-4 * np.abs(lap_xy).max())


@pytest.mark.parametrize("wall", [False, True])
def test_spheres_tend_to_point_forces_as_a_squared(wall):
    """Without overlaps or spheres within a of the wall, RPY minus the point kernel is O(a^2): halving a
    divides the difference by 4."""
    from solvers import Scene

    p = Scene(60, 1.5 if wall else math.inf, seed=3).initial_positions()
    point = make_kernel(60, WALL if wall else FREE_SPACE, PointForces())(p, np.empty_like(p))
    diff = [np.abs(kernel_velocities(p, a, wall) - point).max() for a in (4e-3, 2e-3, 1e-3)]
    assert diff[0] / diff[1] == pytest.approx(4.0, rel=0.02)
    assert diff[1] / diff[2] == pytest.approx(4.0, rel=0.01)


def test_the_paper_radius_rules():
    assert radius_for("point", 700) is None
    assert 2 * radius_for("I", 700) == pytest.approx((0.1 / 700) ** (1 / 3))
    assert 700 * (2 * radius_for("I", 700)) ** 3 == pytest.approx(0.1)
    assert 2 * radius_for("II", 700) == pytest.approx(0.025 / 1.13) == 2 * radius_for("II", 2800)
    # the paper's V0/upsilon = 5/(6 N d/D): 0.02 (model I) and 0.05 (model II) at N = 700, to its rounding
    assert round(5 / (6 * 700 * 2 * radius_for("I", 700)), 2) == 0.02
    assert round(5 / (6 * 700 * 2 * radius_for("II", 700)), 2) == 0.05


def test_spheres_refuse_a_cheaper_wall_rung_and_bad_radii():
    from solvers import Scene
    from solvers.ensemble import DropSpec, make_specs

    with pytest.raises(InputError, match="every image"):
        make_specs(50, [5.0], 1, model="drift", size="I")
    with pytest.raises(InputError, match="size must be one of"):
        make_specs(50, [5.0], 1, size="III")
    with pytest.raises(InputError, match="size rule must be one of"):
        FiniteSize.of_rule("III", 50)
    with pytest.raises(InputError, match="sized by one of the paper's rules"):
        DropSpec(Scene(50, 5.0, 0), model=FiniteSize(0.01))  # a drop's key names a rule: a bare radius has none
    with pytest.raises(InputError, match="sized by one of the paper's rules"):
        DropSpec(Scene(50, 5.0, 0), model=FiniteSize(0.01, rule="I"))  # not rule I's radius at N = 50
    with pytest.raises(InputError, match="model must be a wall rung"):
        DropSpec(Scene(50, 5.0, 0), model=3)
    for bad in (0.0, -1.0, 0.3, float("nan")):
        with pytest.raises(InputError, match="radius"):
            FiniteSize(bad)


def test_size_is_in_the_key_only_for_spheres_and_rebuilds_from_the_record():
    from solvers import Scene
    from solvers.ensemble import DropSpec, run_drop

    point = DropSpec(Scene(30, 1.5, 0, t_max=2.0))
    sphere = DropSpec(Scene(30, 1.5, 0, t_max=2.0), model=FiniteSize.of_rule("I", 30))
    assert "size" not in point.settings() and sphere.settings()["size"] == "I"
    assert point.key != sphere.key
    rec = run_drop(sphere)
    assert rec.status == 0 and rec.setting("size") == "I"
    assert DropSpec.from_record(rec).key == sphere.key
    assert DropSpec.from_record(rec).model == FiniteSize(radius_for("I", 30), rule="I") and sphere.size == "I"


@pytest.mark.parametrize("h", [math.inf, 1.77])
@pytest.mark.parametrize("scene", ["ball", "tail-1000D"])
def test_mixed_precision_on_sphere_drop_scenes_within_1e5(h, scene):
    """The bound asked of mixed precision for point forces holds for spheres of model I at N = 700: within
    1e-5 of the largest float64 velocity, on the initial ball and with a tail strung 200-1000 D behind."""
    from solvers import Scene

    a = radius_for("I", 700)
    for seed in range(2):
        p = Scene(700, h, seed).y0().reshape(-1, 3).copy()
        if scene == "tail-1000D":
            p[:100, 0] += np.random.default_rng(seed).uniform(200.0, 1000.0, 100)
        v64 = kernel_velocities(p, a, math.isfinite(h))
        v32 = kernel_velocities(p, a, math.isfinite(h), "mixed")
        assert np.abs(v32 - v64).max() <= 1e-5 * np.abs(v64).max()
