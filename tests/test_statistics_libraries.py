"""Issue 40.5: the statistics a maintained library computes are taken from it; each is held here against the
hand-written version it replaced (reference/statistics_by_hand.py) on the stored 300-seed ensemble. The
log-rank trend test, which no library offers, is held against the Cox score test it equals but for ties."""
from __future__ import annotations

import math

import numpy as np
import pytest

from reference import statistics_by_hand as by_hand
from solvers import load_store
from solvers.paths import committed
from solvers.report import claims, claims_table
from solvers.report import statistics as st
from solvers.report.equivalence import TOST_Z, failed_difference_bound

REL = 1e-12  # the same sums in another order: equal to rounding


@pytest.fixture(scope="module")
def ensemble():
    df = load_store(committed("results/ensemble_300"))
    return df, st.survival_frame(df)


@pytest.mark.slow  # reads the 3600-drop ensemble
def test_k_group_logrank_is_survdiffs(ensemble):
    _, sf = ensemble
    ours, ref = st.logrank_omnibus(sf), by_hand.logrank_omnibus(sf)
    assert ours["dof"] == ref["dof"] == 11
    assert ours["chi2"] == pytest.approx(ref["chi2"], rel=REL) and ours["p"] == pytest.approx(ref["p"], rel=1e-9)


@pytest.mark.slow  # reads the 3600-drop ensemble
def test_aalen_johansen_is_cumincidencerights(ensemble):
    df, _ = ensemble
    for h, g in df.groupby("h_over_d"):
        broke_first = (g["broke"].astype(bool) & g["time"].notna()).to_numpy()
        end = np.where(broke_first, g["time"].to_numpy(float), g["t_final"].to_numpy(float))
        cause = np.where(broke_first, 1, np.where((g["status"] < 0).to_numpy(), 2, 0))
        for k in (1, 2):
            assert st.cumulative_incidence(end, cause, k, 3920.0) == pytest.approx(
                by_hand.cumulative_incidence(end, cause, k, 3920.0), rel=REL, abs=1e-15), (h, k)


@pytest.mark.parametrize("causes", [(0, 2), (0, 1), (1, 2), (0, 1, 2), (2,)])
def test_aalen_johansen_where_a_cause_is_missing_or_tied(causes):
    rng = np.random.default_rng(20261221)
    t, c = rng.uniform(0, 10, 30).round(0), rng.choice(causes, 30)  # rounded: many ties
    for k in (1, 2):
        for at in (0.0, 3.0, 10.0, 20.0):
            assert st.cumulative_incidence(t, c, k, at) == pytest.approx(by_hand.cumulative_incidence(t, c, k, at),
                                                                         rel=REL, abs=1e-15)


@pytest.mark.parametrize("failed, n, ref_failed, ref_n", [(3, 300, 1, 300), (0, 30, 0, 300), (7, 60, 2, 600)])
def test_agresti_caffo_bound_is_statsmodels(failed, n, ref_failed, ref_n):
    assert failed_difference_bound(failed, n, ref_failed, ref_n) == pytest.approx(
        by_hand.agresti_caffo_upper(failed, n, ref_failed, ref_n, TOST_Z), rel=REL)


def test_holm_is_multipletests_and_leaves_nan_out():
    rng = np.random.default_rng(20261221)
    p = rng.uniform(0, 0.2, 40)
    p[[3, 17]] = np.nan
    assert np.allclose(claims_table.holm(p), by_hand.holm(p), rtol=REL, equal_nan=True)
    assert np.isnan(claims_table.holm(p)[[3, 17]]).all()


@pytest.mark.slow  # reads the 3600-drop ensemble
def test_weighted_fit_is_polyfits(ensemble):
    df, _ = ensemble
    from solvers.report.tables import table4

    t4 = table4(df)
    ok = t4[t4["n_broke"] > 1]
    x = ok["h_over_d"].map(lambda s: 0.0 if s == "inf" else 1.0 / float(s)).to_numpy(float)
    for degree in (1, 2):
        ours, ref = claims._wls(x, ok["length"], ok["length_err"], degree), by_hand.wls(
            x, ok["length"], ok["length_err"], degree)
        assert np.allclose(ours[0], ref[0], rtol=1e-10) and np.allclose(ours[1], ref[1], rtol=1e-10)
        assert ours[2] == pytest.approx(ref[2], rel=1e-9) and ours[3] == ref[3]


@pytest.mark.slow  # reads the 3600-drop ensemble
def test_trend_test_is_the_cox_score_test_but_for_ties(ensemble):
    """With one covariate (D/h) the log-rank trend statistic is the Cox partial likelihood's score test at
    beta = 0: the same score, a variance that differs only in how tied times are counted (the hypergeometric
    d (n - d)/(n - 1) against Breslow's d)."""
    from statsmodels.duration.hazard_regression import PHReg

    _, sf = ensemble
    score = sf["h_over_d"].map(st.inv_h).to_numpy(float)[:, None]
    cox = PHReg(sf["t"].to_numpy(float), score, status=sf["event"].to_numpy(int), ties="breslow")
    u, info = cox.score(np.zeros(1))[0], -cox.hessian(np.zeros(1))[0, 0]
    ours = st.logrank_trend(sf)
    assert ours["z"] * math.sqrt(info) == pytest.approx(u, rel=0.01)  # the same score, to the ties' share
    assert ours["z"] == pytest.approx(u / math.sqrt(info), rel=0.01)
    assert abs(ours["z"]) > 2  # the ensemble's trend is there: the comparison is not of two zeros
