"""Benchmarks: `pytest bench`.  Each module writes what it measures to results/."""
from __future__ import annotations

from pathlib import Path

import pytest

RESULTS = Path(__file__).resolve().parent.parent / "results"


def pytest_addoption(parser):
    parser.addoption(
        "--full", action="store_true", default=False,
        help="run the full sweeps (long); the default is the ~15-minute subset",
    )


def pytest_configure(config):
    import common

    common.PARTIAL = common.partial_selection(config)


@pytest.fixture(scope="session")
def full(request) -> bool:
    return bool(request.config.getoption("--full"))


@pytest.fixture(scope="session")
def results_dir() -> Path:
    RESULTS.mkdir(exist_ok=True)
    return RESULTS
