"""The plugin, installed, is found by its entry point and passes the conformance suite at float64."""
from solvers.mobility import BACKENDS, backend_provider_of
from solvers.testing import check_backend, conforms, table


def test_the_backend_is_registered_with_its_provider():
    assert "numpy" in list(BACKENDS)
    assert str(backend_provider_of("numpy")) == "sd-numpy-sums==0.1.0"


def test_the_backend_conforms():
    outcomes = check_backend("numpy")
    assert conforms(outcomes), table("numpy", outcomes)
