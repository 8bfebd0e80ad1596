"""The plugin, installed, is found by its entry point; the conformance suite runs on it (its required checks are
asserted; a check it failed would be printed in the table)."""
from solvers.integrators import METHODS, get_method
from solvers.testing import check_method, conforms, table


def test_the_method_is_registered_with_its_provider():
    assert "rk23" in list(METHODS)
    m = get_method("rk23")
    assert str(m.provider) == "sd-rk23==0.1.0" and m.norm == "rms" and m.adaptive


def test_the_method_conforms():
    outcomes = check_method("rk23")
    assert conforms(outcomes), table("rk23", outcomes)
