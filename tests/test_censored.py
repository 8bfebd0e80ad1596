"""The censoring-robust decision rule (solvers/report/censored.py) on seeded synthetic cells whose answer is
known by construction."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from solvers.report import censored

T_K = 100.0


def cell(times, lengths, failed=0):
    """A frame as Store.frame gives it: times above T_K never broke (censored at T_K)."""
    t = np.asarray(times, float)
    broke = t <= T_K
    rows = {"status": np.r_[np.zeros(len(t), int), -np.ones(failed, int)],
            "broke": np.r_[broke, np.zeros(failed, bool)],
            "time": np.r_[np.where(broke, t, np.nan), np.full(failed, np.nan)],
            "t_final": np.r_[np.where(broke, t, T_K), np.full(failed, 5.0)],
            "length": np.r_[np.where(broke, lengths, np.nan), np.full(failed, np.nan)]}
    return pd.DataFrame(rows)


def synthetic(seed, n=300, t_scale=1.0, l_scale=1.0):
    rng = np.random.default_rng(seed)
    t = t_scale * rng.lognormal(math.log(60.0), 0.4, n)
    return cell(t, l_scale * rng.lognormal(math.log(10.0), 0.2, n))


def test_rmst_without_censoring_is_the_mean_of_the_truncated_times():
    t = np.random.default_rng(0).uniform(1, 90, 50)
    area, se = censored.rmst(cell(t, np.ones(50)), T_K)
    assert area == pytest.approx(t.mean()) and se == pytest.approx(t.std(ddof=0) / math.sqrt(50), rel=0.05)


def test_unbroken_are_ranked_longest_and_failed_drops_counted_apart():
    c = cell([10, 20, 200], [5.0, 7.0, 1.0], failed=2)
    assert list(censored.ranked_lengths(c)) == [5.0, 7.0, math.inf]
    assert censored.unbroken(c) == 1 and censored.failed(c) == 2
    assert math.isinf(censored.median_ranked(np.array([1.0, math.inf, math.inf])))


def test_the_probabilistic_index_is_the_pairwise_share_with_ties_halved():
    rng = np.random.default_rng(1)
    a = np.r_[rng.normal(1, 1, 40), [math.inf] * 5]
    b = np.r_[rng.normal(0, 1, 30), [math.inf] * 2]
    direct = np.mean([(x > y) + 0.5 * (x == y) for x in a for y in b])
    pi = censored.probabilistic_index(a, b)
    assert pi["index"] == pytest.approx(direct) and pi["lo"] < pi["index"] < pi["hi"]
    assert censored.probabilistic_index(b, a)["index"] == pytest.approx(1 - direct)


def test_the_direction_rule_needs_the_interval_to_exclude_no_effect():
    assert censored.direction(0.1, 0.3, 0.0) == "longer"
    assert censored.direction(-0.3, -0.1, 0.0) == "shorter"
    assert censored.direction(-0.1, 0.3, 0.0) == censored.NOT_DETECTABLY
    assert censored.direction(math.nan, 0.3, 0.0) == censored.NOT_DETECTABLY
    assert censored.direction(0.55, 0.6, 0.5, ("toward", "away")) == "toward"


def test_a_shift_known_by_construction_is_found_and_a_null_is_not():
    base = synthetic(2)
    shorter = synthetic(3, t_scale=0.7, l_scale=0.8)
    same = synthetic(4)
    c = censored.compare(shorter, base, T_K)
    assert c["T_direction"] == "shorter" and c["L_direction"] == "shorter" and c["L_median_shift"] < 0
    assert censored.compare(same, base, T_K)["T_direction"] == censored.NOT_DETECTABLY


def test_a_factorial_separates_a_main_effect_from_an_interaction():
    """The start shortens T by 30 % under both models, the model does nothing: a start effect, no
    interaction; then the start acts under one model only: an interaction."""
    additive = {("uniform", "point"): synthetic(15), ("uniform", "I"): synthetic(16),
                ("hard", "point"): synthetic(17, t_scale=0.7), ("hard", "I"): synthetic(18, t_scale=0.7)}
    f = censored.factorial(additive, T_K).set_index(["quantity", "effect"])
    assert f.loc[("ln RMST T", "start hard vs uniform"), "direction"] == "negative"
    assert f.loc[("ln RMST T", "model I vs point"), "direction"] == censored.NOT_DETECTABLY
    assert f.loc[("ln RMST T", "interaction"), "direction"] == censored.NOT_DETECTABLY
    one_model = dict(additive) | {("hard", "point"): synthetic(19)}
    g = censored.factorial(one_model, T_K).set_index(["quantity", "effect"])
    assert g.loc[("ln RMST T", "interaction"), "direction"] == "negative"
    with pytest.raises(ValueError, match="2 x 2"):
        censored.factorial({("a", "b"): synthetic(1)}, T_K)


def test_the_length_interval_rejects_a_true_null_about_one_time_in_twenty():
    """Calibration: 400 pairs of cells from one distribution (about 10 % unbroken in each)."""
    rejected = 0
    for k in range(400):
        a, b = (censored.ranked_lengths(synthetic(5000 + 2 * k + j)) for j in (0, 1))
        pi = censored.probabilistic_index(a, b)
        rejected += not (pi["lo"] < 0.5 < pi["hi"])
    assert 0.02 <= rejected / 400 <= 0.09


def test_the_unbroken_fraction_against_the_experiments_is_fishers_test():
    c = cell(np.r_[np.full(20, 50.0), np.full(10, 200.0)], np.ones(30))
    r = censored.unbroken_vs_experiment(c, 0, 24)
    assert r["unbroken"] == 10 and r["fisher_p"] == pytest.approx(stats.fisher_exact([[10, 20], [0, 24]]).pvalue)


def test_the_balanced_design_compares_only_the_seeds_all_four_cells_hold():
    from solvers.studies.finite_size import balanced

    def seeded(seeds):
        c = synthetic(0, n=len(seeds))
        return c.assign(seed=list(seeds), h_over_d=1.77)

    cells = {("uniform", "point"): seeded(range(10)), ("uniform", "I"): seeded(range(10)),
             ("hard", "I"): seeded(range(10)), ("hard", "point"): seeded(range(4, 8))}
    at = balanced.balanced_at(cells, 1.77)
    assert all(sorted(g["seed"]) == [4, 5, 6, 7] for g in at.values())


def test_the_hard_start_is_smoother_than_the_uniform_one_at_the_same_seeds():
    from solvers.studies.finite_size import balanced

    d = balanced.describe_starts(700, seeds=4).set_index("start")
    small = "count_var_over_mean_r0.15"
    assert d.loc["hard", small] < d.loc["uniform", small] and d.loc["uniform", "exclusion_D"] == 0.0
    assert d.loc["hard", "exclusion_D"] > 0.0


def test_the_pairing_view_finds_the_same_clouds_correlated_and_independent_ones_not():
    from solvers.studies.finite_size import balanced

    base = synthetic(3, n=60).assign(seed=range(60), h_over_d=1.77, t_max=T_K)
    base["L_lab"] = base["length"]
    other = synthetic(4, n=60).assign(seed=range(60), h_over_d=1.77, t_max=T_K)
    other["L_lab"] = other["length"]
    same = {(s, m): base for s in (balanced.UNIFORM, balanced.HARD) for m in (balanced.POINT, balanced.SPHERES)}
    p = balanced.pairing_table(700, same)
    assert (p["rho_min_T_Tk"] > 0.99).all() and (p["rho_L_lab_ranked"] > 0.99).all()
    apart = dict(same) | {(balanced.UNIFORM, balanced.SPHERES): other}
    q = balanced.pairing_table(700, apart).set_index("start")
    assert abs(q.loc[balanced.UNIFORM, "rho_min_T_Tk"]) < 0.4
