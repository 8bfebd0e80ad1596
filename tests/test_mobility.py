"""The mobility interface (issue 29): one make_kernel, geometry and model as values, backends as siblings,
the wall rungs of the model ladder against full images."""
from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from solvers import kernels
from solvers.ensemble import DropSpec, make_specs
from solvers.mobility import (FREE_SPACE, WALL, WALL_MODELS, PointForces, check_backend, make_kernel)
from solvers.scene import Scene, ball_points
from solvers.validation import InputError

SOLVERS = Path(__file__).resolve().parent.parent / "solvers"


def _imports(path: Path) -> set[str]:
    """The solvers modules a file imports (relative imports resolved against its package)."""
    package = path.relative_to(SOLVERS.parent).with_suffix("").parts[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = list(package[: len(package) - node.level + 1]) if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_no_module_of_the_interface_imports_the_public_kernels_module():
    """kernels.py is a thin front over mobility/: nothing in mobility/ imports it back (no circle)."""
    for path in (SOLVERS / "mobility").glob("*.py"):
        assert not any(m == "solvers.kernels" or m.startswith("solvers.kernels.") for m in _imports(path)), path


def test_backends_are_siblings_not_subclasses():
    from solvers.mobility import BUILTIN_BACKENDS

    assert set(BUILTIN_BACKENDS) == {"cpu", "cuda"}
    # the CUDA sum shares the host layout and the pair formulas with the CPU's, not a class
    for name, cls in (("cuda.py", "CudaSum"), ("cpu.py", "CpuSum")):
        tree = ast.parse((SOLVERS / "mobility" / name).read_text())
        (node,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == cls]
        assert node.bases == [], (cls, [ast.unparse(b) for b in node.bases])


@pytest.mark.parametrize("wall", [False, True])
@pytest.mark.parametrize("precision", ["float64", "mixed"])
def test_the_thin_front_is_the_interface(wall, precision):
    p = ball_points(50, 4) + [0.0, 0.0, 1.3]
    a = kernels.velocities(p, wall, precision)
    b = make_kernel(50, WALL if wall else FREE_SPACE, PointForces("blake"), precision)(p, np.empty_like(p))
    assert np.array_equal(a, b)


def test_the_none_rung_is_the_free_space_sum_and_free_space_ignores_the_rung():
    p = ball_points(40, 2) + [0.0, 0.0, 2.0]
    free = kernels.velocities(p, False)
    for rung in WALL_MODELS:
        assert np.array_equal(make_kernel(40, FREE_SPACE, PointForces(rung))(p, np.empty_like(p)), free)
    assert np.array_equal(make_kernel(40, WALL, PointForces("none"))(p, np.empty_like(p)), free)


def _rung_error(rung: str, h: float, n: int = 200, seed: int = 11) -> float:
    p = ball_points(n, seed) + [0.0, 0.0, h]
    ref = make_kernel(n, WALL, PointForces("blake"))(p, np.empty_like(p))
    v = make_kernel(n, WALL, PointForces(rung))(p, np.empty_like(p))
    return float(np.abs(v - ref).max() / abs(ref[:, 0].mean()))


def test_the_none_rung_errs_by_the_image_field_order_d_over_h():
    """Without images the error is the whole image field: about (15/64) D/h of the drop's mean speed."""
    e5, e50 = _rung_error("none", 5.0), _rung_error("none", 50.0)
    assert 0.5 * 15 / 64 / 5 < e5 < 2 * 15 / 64 / 5
    assert 7 < e5 / e50 < 13  # first order in D/h


def test_the_drift_rung_errs_at_third_order_in_d_over_h():
    """The linearised image field leaves its curvature: (D/h)^3 (results/model_ladder/velocity_error.md)."""
    e5, e20 = _rung_error("drift", 5.0), _rung_error("drift", 20.0)
    assert e5 < 1e-3
    assert 64 / 2 < e5 / e20 < 64 * 2


def test_drift_takes_the_body_centre_as_the_median_so_a_tail_does_not_drag_it():
    from solvers.mobility.drift import DriftSum

    p = ball_points(101, 3) + [0.0, 0.0, 10.0]
    p[:20, 0] += np.linspace(50, 400, 20)  # a tail of 20 shed particles far up the wall
    k = make_kernel(101, WALL, PointForces("drift"))
    assert isinstance(k, DriftSum)
    c = k.body_centre(p)
    assert np.allclose(c, np.median(p, axis=0))
    assert abs(c[0]) < 0.5


def test_the_wall_geometry_stops_a_particle_at_the_wall_under_any_rung():
    y = (ball_points(5, 1) + [0.0, 0.0, 2.0]).ravel()
    for rung in WALL_MODELS:
        rhs = Scene(5, 2.0, 1).rhs(model=PointForces(rung))
        assert rhs.check_state(y) is None
        bad = y.copy()
        bad[3 * 2 + 2] = -0.01
        k, msg = rhs.check_state(bad)
        assert k == 2 and "reached the wall" in msg
    assert Scene(5, math.inf, 1).rhs().check_state(y - 10.0) is None  # free space: nothing to cross


def test_bad_choices_are_refused_once_at_construction():
    with pytest.raises(InputError, match="model must be one of"):
        PointForces("mirror")
    with pytest.raises(InputError, match="precision must be one of"):
        make_kernel(3, WALL, precision="float16")
    with pytest.raises(InputError, match="backend must be one of"):
        check_backend("opencl")
    with pytest.raises(InputError, match="geometry must be"):
        make_kernel(3, "wall")


def test_a_rung_is_in_the_drop_key_except_full_images_and_free_space():
    """Stores never mix models, and every store made before the ladder keeps its keys."""
    blake = make_specs(50, [5.0, math.inf], 1)
    assert all("model" not in s.settings() for s in blake)
    none = make_specs(50, [5.0, math.inf], 1, model="none")
    assert none[0].settings()["model"] == "none" and none[0].key != blake[0].key
    assert "model" not in none[1].settings() and none[1].key == blake[1].key  # no wall: one sum, one key
    assert DropSpec(Scene(50, 5.0, 0), model="drift").model == PointForces("drift")
    with pytest.raises(InputError, match="model must be one of"):
        make_specs(50, [5.0], 1, model="mirror")


def test_auto_takes_full_images_until_a_verdict_allows_less():
    from solvers import ladder

    specs = make_specs(50, [5.0, 30.0, math.inf], 1, model="auto")
    for s in specs:
        assert s.model.images == ladder.auto_model(s.scene.h_over_d)
    assert ladder.auto_model(math.inf) == "blake"
