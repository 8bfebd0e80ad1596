"""The built-ins held to the conformance suite anyone's code is held to (solvers.testing): these replace the ad hoc
copies of the same checks that lived in test_kernel_properties.py, test_closed_forms.py and
test_ode113_scipy_interface.py.  And the suite catches what it is for: a sum 1e-6 off, an interpolant 1e-6 off."""
from __future__ import annotations

import pytest

from solvers.integrators import BUILTIN_METHODS
from solvers.testing import check_backend, check_method, conforms, table


@pytest.mark.parametrize("name", list(BUILTIN_METHODS))
def test_every_builtin_method_conforms(name):
    outcomes = check_method(name)
    assert conforms(outcomes), table(name, outcomes)
    assert {o.check.name for o in outcomes if o.word == "passed"} >= {"known_solution", "events", "backwards", "order"}


# both slow: the whole suite on the CPU backend is an end-to-end run (10 s in float64); the not-slow loop checks
# the kernels against the dense reference and the closed forms directly (test_kernel_properties.py)
@pytest.mark.parametrize("precision", [pytest.param("float64", marks=pytest.mark.slow),
                                       pytest.param("mixed", marks=pytest.mark.slow)])
def test_the_cpu_backend_conforms(precision):
    outcomes = check_backend("cpu", [precision])
    assert conforms(outcomes), table(f"cpu {precision}", outcomes)
    assert sum(o.word == "passed" for o in outcomes) >= 9  # all but the two that do not apply to point forces...
    assert {o.check.name for o in outcomes if o.word == "n/a"} == {"wall_self_normal"}  # ...the CPU has spheres


@pytest.mark.slow  # an end-to-end run: the full suite holds it, the not-slow loop stays under 2 min
def test_the_suite_fails_a_backend_one_part_in_a_million_off():
    outcomes = check_backend("plugin_fixtures.fake_plugins:OffByOneInAMillion", ["float64"],
                             only={"wall_self_parallel", "dense_blake", "drop_mean_velocity"})
    failed = {o.check.name for o in outcomes if o.word == "FAILED"}
    assert not conforms(outcomes) and failed == {"wall_self_parallel", "dense_blake"}
    # the ensemble mean's 4-SEM test cannot see 1e-6: a check is only as sharp as its statistic


def test_the_suite_fails_a_method_whose_interpolant_is_off():
    outcomes = check_method("plugin_fixtures.fake_plugins:ShiftedInterpolant", only={"dense_output_ends", "events"})
    assert not conforms(outcomes) and {o.check.name for o in outcomes if o.word == "FAILED"} == {"dense_output_ends"}
