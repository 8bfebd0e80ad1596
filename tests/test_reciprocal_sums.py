"""The reciprocal wall sum (issue 42): each unordered pair once, both terms from one pass of the full Blake
tensor.  Checked as every sum is, before any drop uses it: against the dense reference at its precision's
bound, the image system's symmetries, thread-count independence; then as a drop setting of its own."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from solvers.testing.strategies import conditioning_tolerance, configurations

from reference import tensors
from solvers import Scene
from solvers.ensemble import DropSpec, Store, make_specs, run_drop
from solvers.ensemble.store_settings import refuse_new_settings
from solvers.mobility import WALL, FiniteSize, PointForces, make_kernel
from solvers.validation import InputError


def velocities(p, precision="float64", sums="reciprocal"):
    return make_kernel(len(p), WALL, PointForces(), precision, sums=sums)(p, np.empty_like(p))


@given(configurations())
def test_reciprocal_wall_sum_equals_the_dense_reference(p):
    fast = velocities(p)
    dense = tensors.drop_velocities(p, True)
    assert np.all(np.abs(fast - dense) <= conditioning_tolerance(p, True)[:, None])


@given(configurations(min_n=2, max_n=40))
def test_reciprocal_mixed_is_within_the_mixed_bound_of_float64(p):
    """The mixed sums' bound as the ordered ones meet it (test_kernel_properties): float32 pairs, float64 sums."""
    exact = tensors.drop_velocities(p, True)
    mixed = velocities(p, "mixed")
    scale = np.abs(exact).max()
    assert np.abs(mixed - exact).max() <= 1e-5 * scale


@given(configurations(), st.randoms(use_true_random=False))
def test_reciprocal_sum_is_permutation_equivariant(p, rnd):
    order = list(range(len(p)))
    rnd.shuffle(order)
    u = velocities(p)
    up = velocities(np.ascontiguousarray(p[order]))
    assert np.allclose(up, u[order], rtol=1e-12, atol=1e-14)


@given(configurations(), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_reciprocal_sum_is_invariant_along_the_wall(p, sx, sy):
    moved = p + np.array([sx, sy, 0.0])
    assert np.allclose(velocities(moved), velocities(p), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("precision", ["float64", "mixed"])
def test_reciprocal_sum_on_drop_scenes_matches_the_ordered_one(precision):
    """Another order of the same terms: at N = 700 on the drop's own clouds near and far from the wall the two
    agree to the precision's level (float64: a few eps of the largest velocity; mixed: float32's)."""
    bound = 1e-14 if precision == "float64" else 1e-6
    for h in (0.6, 1.0, 5.0):
        p = Scene(700, h, 3).initial_positions()
        ordered = velocities(p, precision, "ordered")
        assert np.abs(velocities(p, precision) - ordered).max() <= bound * np.abs(ordered).max()


@pytest.mark.parametrize("precision", ["float64", "mixed"])
@pytest.mark.parametrize("n", [1, 2, 31, 700])
def test_reciprocal_sum_is_bit_identical_on_any_thread_count(n, precision):
    import numba

    p = np.random.default_rng(n).random((n, 3)) + np.array([0.0, 0.0, 1.0])
    threads = numba.get_num_threads()
    runs = []
    try:
        for t in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(t)
            runs.append(velocities(p, precision).copy())
    finally:
        numba.set_num_threads(threads)
    assert all(np.array_equal(runs[0], r) for r in runs[1:]) and np.all(np.isfinite(runs[0]))


@pytest.mark.parametrize("precision", ["float64", "mixed"])
def test_one_particle_has_the_wall_correction_and_coincident_ones_are_not_finite(precision):
    h = 1.7
    u = velocities(np.array([[0.3, -0.2, h]]), precision)
    # 3F/(32 pi eta h) slower than V0 along the force: in drop units scale * (-3/(4h)), scale = -5/32
    # (mixed: the height is held in float32)
    tol = 1e-15 if precision == "float64" else 1e-7
    assert math.isclose(u[0, 0], (-5.0 / 32.0) * (-0.75 / h), rel_tol=tol) and u[0, 1] == 0.0 == u[0, 2]
    # the mixed tiles' rsqrt turns a zero distance into NaN, not inf: non-finite all the same
    coincident = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 2.0]])
    assert not np.all(np.isfinite(velocities(coincident, precision)))


@pytest.mark.parametrize("n", [1, 2, 255, 256, 257, 700, 7100])
def test_the_tile_plan_covers_every_unordered_pair_once_and_balances_the_chunks(n):
    from solvers.mobility.cpu_tiles import TILE_CHUNKS, tile_plan

    plan = tile_plan(n)
    # each tile (a0, a1, b0, b1) holds the pairs a in [a0, a1), b in [max(a + 1, b0), b1): they tile the upper
    # triangle exactly when every block pair (I <= J) appears once and the pairs add up to n(n - 1)/2
    tiles = [tuple(t) for chunk in plan for t in chunk if t[1] > t[0]]
    edges = sorted({t[0] for t in tiles} | {n})
    blocks = [(edges[i], edges[i + 1]) for i in range(len(edges) - 1)]
    assert sorted(tiles) == sorted((a0, a1, b0, b1) for i, (a0, a1) in enumerate(blocks) for b0, b1 in blocks[i:])
    work = [sum(max(0, b1 - max(a + 1, b0)) for a0, a1, b0, b1 in chunk for a in range(a0, a1)) for chunk in plan]
    assert plan.shape[0] == TILE_CHUNKS and sum(work) == n * (n - 1) // 2
    if n >= 7100:  # many tiles: the chunks carry near-equal work, so two threads share it evenly
        assert max(work) <= 1.05 * min(work)


def test_sums_are_a_drop_setting_beside_the_wall_only():
    ordered, reciprocal = (make_specs(700, [math.inf, 1.0], 1, sums=s) for s in ("ordered", "reciprocal"))
    assert reciprocal[0].key == ordered[0].key and "sums" not in reciprocal[0].settings()  # free space: one sum
    assert reciprocal[1].settings()["sums"] == "reciprocal" and "sums" not in ordered[1].settings()
    assert reciprocal[1].key != ordered[1].key
    with pytest.raises(InputError, match="sums must be one of"):
        make_specs(700, [1.0], 1, sums="triangular")
    # the free-space rungs sum free-space pairs, which have one order: the drop is the ordered one, one key
    drift = make_specs(700, [1.0], 1, sums="reciprocal", model="drift")[0]
    assert "sums" not in drift.settings() and drift.key == make_specs(700, [1.0], 1, model="drift")[0].key
    with pytest.raises(InputError, match="point forces with every image"):
        DropSpec(Scene(700, 1.0, 0), model=FiniteSize.of_rule("I", 700), sums="reciprocal")


def test_a_reciprocal_drop_rebuilds_its_spec_and_a_store_holds_one_order(tmp_path):
    spec = make_specs(40, [1.0], 1, t_max=20.0, sums="reciprocal", snapshot_seeds=0)[0]
    rec = run_drop(spec)
    assert rec.status >= 0 and rec.setting("sums") == "reciprocal" and DropSpec.from_record(rec).key == spec.key
    store = Store(tmp_path / "s")
    store.write(rec)
    from solvers.report.write import write_report

    write_report(store, tmp_path / "report", "test")  # the report's settings name the sum
    assert json.loads((tmp_path / "report" / "report.json").read_text())["settings"]["sums"] == "reciprocal"
    with pytest.raises(InputError, match="one arithmetic"):
        refuse_new_settings(store, make_specs(40, [1.0], 2, t_max=20.0, snapshot_seeds=0))
