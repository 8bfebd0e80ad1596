"""The orientation-against-N statistics (solvers/report/orientation.py) on counts whose answer is known."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from solvers.report import orientation


def counts(ks, ns, sizes=(700, 1400, 2800, 7100)):
    return pd.DataFrame({"n_particles": sizes, "h_over_d": "1.77", "along_wall_count": ks, "along_wall_of": ns})


def test_the_trend_is_signed_zero_for_flat_counts_and_its_p_is_two_sided():
    up = orientation.trend(counts([30, 40, 50, 60], [100] * 4), "1.77")
    down = orientation.trend(counts([60, 50, 40, 30], [100] * 4), "1.77")
    assert up["z"] > 2 and down["z"] == pytest.approx(-up["z"]) and up["p"] == pytest.approx(down["p"])
    assert orientation.trend(counts([40] * 4, [100] * 4), "1.77")["z"] == pytest.approx(0.0)
    assert math.isnan(orientation.trend(counts([1], [2], sizes=(700,)), "1.77")["z"])


def test_the_trend_statistic_is_the_score_test_of_a_linear_trend_in_proportions():
    """Cochran-Armitage z squared equals the trend chi-square from a weighted regression of the proportions."""
    ks, ns = np.array([90, 47, 26, 7]), np.array([231, 98, 50, 10])
    x = np.log([700, 1400, 2800, 7100])
    p = ks.sum() / ns.sum()
    xbar = np.sum(ns * x) / ns.sum()
    slope = np.sum(ns * (x - xbar) * (ks / ns - p)) / np.sum(ns * (x - xbar) ** 2)
    chi2 = slope ** 2 * np.sum(ns * (x - xbar) ** 2) / (p * (1 - p))
    assert orientation.trend(counts(ks, ns), "1.77")["z"] ** 2 == pytest.approx(chi2)


def test_the_drops_for_power_are_the_fewest_that_reach_it():
    n = orientation.drops_for_power(0.5)
    assert n is not None and orientation.power(0.5, n) >= orientation.TARGET_POWER
    assert orientation.power(0.5, n - 1) < orientation.TARGET_POWER
    assert orientation.power(23 / 25, 50) < 0.2  # the experiments' own fraction is rarely told apart from itself
