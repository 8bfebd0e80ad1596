"""The "tiles" sums (issue 42): mixed precision's float32 tiles in free space (cpu_tiles.free_sum_tiles) and
beside the wall (the reciprocal tiles), a drop setting of their own in both geometries."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from solvers.testing.strategies import configurations

from reference import tensors
from solvers import Scene
from solvers.ensemble import DropSpec, make_specs, run_drop
from solvers.mobility import FREE_SPACE, WALL, FiniteSize, PointForces, make_kernel
from solvers.validation import InputError


def free(p, precision="mixed", sums="tiles"):
    return make_kernel(len(p), FREE_SPACE, PointForces(), precision, sums=sums)(p, np.empty_like(p))


@given(configurations(min_n=2, max_n=40))
def test_free_tiles_are_within_the_mixed_bound_of_the_dense_reference(p):
    """The mixed sums' bound (test_kernel_properties): float32 pairs, float32 within a tile, float64 beyond."""
    exact = tensors.drop_velocities(p, False)
    assert np.abs(free(p) - exact).max() <= 1e-5 * np.abs(exact).max()


def test_free_tiles_on_drop_clouds_match_the_float64_sum_to_float32s_level():
    """Across tile edges (N = 700 is three tile rows, 7100 twenty-eight) and at a drop's own clouds."""
    for n in (700, 7100):
        p = Scene(n, math.inf, 3).initial_positions()
        exact = free(p, "float64", "ordered")
        assert np.abs(free(p) - exact).max() <= 1e-6 * np.abs(exact).max()


@pytest.mark.parametrize("n", [1, 2, 31, 257, 700])
def test_free_tiles_are_bit_identical_on_any_thread_count(n):
    import numba

    p = np.random.default_rng(n).random((n, 3))
    threads = numba.get_num_threads()
    runs = []
    try:
        for t in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(t)
            runs.append(free(p).copy())
    finally:
        numba.set_num_threads(threads)
    assert all(np.array_equal(runs[0], r) for r in runs[1:]) and np.all(np.isfinite(runs[0]))


def test_one_particle_is_still_and_coincident_ones_are_not_finite():
    assert np.array_equal(free(np.array([[0.3, -0.2, 1.7]])), np.zeros((1, 3)))
    coincident = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 2.0]])
    assert not np.all(np.isfinite(free(coincident)))


def test_the_tiles_beside_the_wall_are_the_mixed_reciprocal_sum_bit_for_bit():
    p = Scene(700, 1.0, 5).initial_positions()
    wall = {s: make_kernel(700, WALL, PointForces(), "mixed", sums=s)(p, np.empty_like(p)) for s in ("reciprocal", "tiles")}
    assert np.array_equal(wall["reciprocal"], wall["tiles"])


def test_tiles_are_a_drop_setting_in_both_geometries_and_only_where_they_exist():
    tiles = make_specs(700, [math.inf, 1.0], 1, sums="tiles", precision="mixed")
    ordered = make_specs(700, [math.inf, 1.0], 1, precision="mixed")
    reciprocal = make_specs(700, [math.inf, 1.0], 1, sums="reciprocal", precision="mixed")
    for i in range(2):
        assert tiles[i].settings()["sums"] == "tiles"
        assert tiles[i].key not in (ordered[i].key, reciprocal[i].key)
    with pytest.raises(InputError, match="mixed-precision"):
        make_specs(700, [math.inf], 1, sums="tiles")  # float64: no tile sum
    with pytest.raises(InputError, match="mixed-precision"):
        DropSpec(Scene(700, 1.0, 0), model=FiniteSize.of_rule("I", 700), sums="tiles", precision="mixed")
    with pytest.raises(InputError, match="no tile sum"):
        make_specs(700, [1.0], 1, sums="tiles", precision="mixed", model="drift")


def test_a_tiles_drop_runs_and_rebuilds_its_spec():
    spec = make_specs(40, [math.inf], 1, t_max=20.0, sums="tiles", precision="mixed", snapshot_seeds=0)[0]
    rec = run_drop(spec)
    assert rec.status >= 0 and rec.setting("sums") == "tiles" and DropSpec.from_record(rec).key == spec.key
