"""The comparison and claim statistics on constructed frames whose answers are known."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from solvers.report import paper
from solvers.report import claims, claims_table, comparison, statistics
from solvers.report import table4

RNG_SEED = 20261213


def frame_like_paper(rng, n=30, scale=1.0):
    """Drops whose rows sit exactly on the paper's Table IV means (ln T follows L), n per h/D."""
    ref = paper.table("IV")
    rows = []
    for _, r in ref.iterrows():
        h = float(r["h_over_d"])
        z = rng.standard_normal(n)
        z = (z - z.mean()) / z.std(ddof=1)  # exact mean and SD
        length = r["length"] + scale * 60.0 * z
        lnt = math.log(r["time"]) + scale * 0.4 * z
        lnt -= lnt.mean() - math.log(r["time"])
        for k in range(n):
            rows.append({"h_over_d": h, "seed": k, "status": 1, "broke": True, "n_particles": 700, "t_max": 3920.0,
                         "length": length[k], "time": math.exp(lnt[k]), "n_fragments": 2, "retained": 400,
                         "orientation_deg": float(rng.uniform(0, 90)), "z_at_time": h if math.isfinite(h) else np.nan})
    return pd.DataFrame(rows)


def test_rows_on_the_paper_agree_exactly_and_lean_nowhere():
    df = frame_like_paper(np.random.default_rng(RNG_SEED))
    t4 = table4(df)
    assert np.allclose(t4["length_diff_sigma"], 0, atol=1e-9) and np.allclose(t4["time_diff_sigma"], 0, atol=1e-9)
    lean = comparison.lean(t4)
    assert lean["time_ratio"] == pytest.approx(1.0) and lean["length_shift"] == pytest.approx(0.0, abs=1e-9)
    agree = comparison.agreement(df, t4)
    assert set(agree["convention"]) == {"as printed", "consistent with our spread"}
    assert (agree["within_1"] == agree["rows"]).all() and np.allclose(agree["chi2"], 0, atol=1e-12)


def test_the_consistent_convention_uses_our_spread_over_the_papers_count():
    df = frame_like_paper(np.random.default_rng(RNG_SEED))
    df["length"] += 10.0  # every row 10 D above the paper
    t4 = table4(df)
    agree = comparison.agreement(df, t4).set_index(["convention", "quantity"])
    ref = comparison._paper_rows().set_index("h_over_d")
    row = t4.set_index("h_over_d").loc["inf"]
    sd = 60.0  # by construction
    expected = 10.0 / math.hypot(row["length_err"], sd / math.sqrt(ref.loc["inf", "n_broke_paper"]))
    d_inf = expected  # the inf row's pull in the consistent convention
    assert agree.loc[("consistent with our spread", "length"), "chi2"] > agree.loc[("as printed", "length"), "chi2"]
    assert d_inf ** 2 < agree.loc[("consistent with our spread", "length"), "chi2"]
    assert agree.loc[("as printed", "length"), "above_paper"] == 11


def test_orientation_against_one_third_and_the_experiment_row():
    rng = np.random.default_rng(RNG_SEED)
    df = frame_like_paper(rng, n=300)
    out = comparison.orientation(df)
    sim = out[out["source"] == "simulation"]
    assert np.allclose(sim["fraction"], 1 / 3, atol=0.1)  # uniform angles: the null
    exp = out[out["source"] == "experiment"].iloc[0]
    assert (exp["along_wall"], exp["drops"], exp["h_over_d"]) == (23, 25, "1.77")
    assert exp["binomial_p_vs_one_third"] < 1e-6
    df["orientation_deg"] = 5.0
    assert (comparison.orientation(df).query("source == 'simulation'")["fraction"] == 1.0).all()


def test_linearity_of_an_exact_line_holds_and_of_a_parabola_fails():
    hs = ["inf", "10", "5", "2.5", "1.5", "1"]
    x = np.array([0.0 if h == "inf" else 1 / float(h) for h in hs])
    base = pd.DataFrame({"h_over_d": hs, "n_broke": 30, "length_err": 1.0, "time_err": 5.0, "ln_time_err": 0.01})
    line = base.assign(length=200 - 80 * x, time=600 - 100 * x, ln_time=6.4 - 0.2 * x)
    assert (claims.linearity(line)["verdict"] == "not rejected").all()  # issue 31: a test does not say "holds"
    bent = base.assign(length=200 - 400 * x ** 2, time=600 - 2000 * x ** 2, ln_time=6.4 - 3 * x ** 2)
    assert claims.linearity(bent)["verdict"].str.startswith("rejected: curved").all()


def test_kaplan_meier_and_logrank_trend():
    t, s = statistics.kaplan_meier([1, 2, 2, 3, 4], [True, True, False, True, False])
    assert np.allclose(t, [0, 1, 2, 3, 4])  # the censored time 4 is a flat step
    assert np.allclose(s, [1.0, 0.8, 0.6, 0.3, 0.3])  # 4/5, then 3/4 of that, then 1/2 (one censored at 2)
    assert np.allclose(statistics.kaplan_meier([1, 2], [False, False])[1], [1.0])  # nothing broke: S stays 1
    rng = np.random.default_rng(RNG_SEED)
    same = pd.DataFrame({"h_over_d": np.repeat([np.inf, 5.0, 1.0], 200), "t": rng.exponential(500, 600),
                         "event": True})
    assert statistics.logrank_trend(same)["p"] > 0.01
    faster = same.copy()
    faster.loc[faster["h_over_d"] == 1.0, "t"] /= 3.0  # near the wall, three times the hazard
    r = statistics.logrank_trend(faster)
    assert r["p"] < 1e-6 and r["z"] > 0


def test_the_kaplan_meier_band_is_greenwoods_about_the_same_curve():
    times, events = [1, 2, 2, 3, 4], [True, True, False, True, False]
    t, s, lo, hi = statistics.kaplan_meier_band(times, events)
    t0, s0 = statistics.kaplan_meier(times, events)
    assert np.array_equal(t, t0) and np.array_equal(s, s0)  # the curve the step plots draw
    se = 0.8 * math.sqrt(1 / (5 * 4))  # Greenwood at t = 1: one of five at risk broke
    assert math.isclose(lo[1], 0.8 - 1.959963984540054 * se, rel_tol=1e-9) and hi[1] == 1.0  # clipped to [0, 1]
    assert np.all(lo <= s) and np.all(s <= hi)
    assert statistics.kaplan_meier_band([1, 2], [False, False])[2].tolist() == [1.0]  # nothing broke: no band


def test_blocks_split_the_seeds_into_complete_blocks_of_thirty():
    df = frame_like_paper(np.random.default_rng(RNG_SEED), n=75)
    b = claims.blocks(df)
    assert sorted(b["block"].unique()) == [0, 1]  # seeds 60-74 are no complete block
    assert (b["n_broke"] == 30).all()


def test_a_fit_without_an_error_estimate_says_so():
    """Issue 15.12: three rows give no covariance; the summary must not print '+- nan'."""
    from solvers.report.markdown import _fit_line

    line = _fit_line(pd.Series({"fit": "simulation_length_vs_inverse_h", "convention": "unweighted (the paper's)",
                                "slope": -111.0, "slope_err": float("nan"), "intercept": 200.0,
                                "intercept_err": float("nan"), "slope_paper": -78.0, "slope_err_paper": 9.0,
                                "slope_diff_sigma": float("nan"), "intercept_paper": 190.0,
                                "intercept_err_paper": 5.0, "intercept_diff_sigma": float("nan")}))
    assert "nan" not in line and "no error estimate" in line


def test_every_comparison_table_survives_a_store_where_nothing_broke():
    from solvers.report import comparison_tables, table3

    df = pd.DataFrame({"h_over_d": [np.inf, 2.0], "seed": [0, 0], "status": [0, 0], "broke": [False, False],
                       "t_max": [20.0, 20.0], "time": [None, None], "length": [None, None], "n_particles": [40, 40],
                       "retained": [None, None], "n_fragments": [1, 1], "orientation_deg": [None, None],
                       "z_at_time": [None, None], "detector_min_fragment": [0.1, 0.1]})
    t4 = table4(df)
    out = comparison_tables(df, t4, table3(df))
    assert out["claims"].empty and out["blocks"].empty
    assert (out["breakup_probability"]["broke"] == 0).all()


def test_seed_coverage_says_when_a_store_is_still_filling():
    from solvers.report.markdown import seed_coverage

    full = pd.DataFrame({"h_over_d": [np.inf] * 3 + [1.0] * 3, "seed": [0, 1, 2] * 2})
    assert seed_coverage(full) == "Seeds: 3 per h/D over 2 distances; seeds 0-2 at every h/D."  # issue 32: not "3 to 3"
    filling = full.iloc[:5]
    text = seed_coverage(filling)
    assert "seeds 0-1 at every h/D" in text and "still filling" in text


def _wall_frame(rng, n=300):
    """Wall drops at the paper's distances plus the experiments' h/D = 1.77 (a copy of the 1.5 row)."""
    df = frame_like_paper(rng, n=n)
    df = df[np.isfinite(df["h_over_d"])]
    return pd.concat([df, df[df["h_over_d"] == 1.5].assign(h_over_d=1.77)], ignore_index=True)


def test_migration_claim_holds_when_the_drift_grows_toward_the_wall_and_not_without_drift():
    rng = np.random.default_rng(RNG_SEED)
    df = _wall_frame(rng)
    h = df["h_over_d"].to_numpy(float)
    df["z_at_time"] = h + 2.0 / h + 0.3 * rng.standard_normal(len(df))
    (claim,) = claims_table._migration_claims(comparison.migration(df))
    assert claim["verdict"] == "holds"
    df["z_at_time"] = h + 0.3 * rng.standard_normal(len(df))
    (claim,) = claims_table._migration_claims(comparison.migration(df))
    assert claim["verdict"] == "cannot tell"


def test_orientation_claims_see_a_trend_and_the_gap_to_the_experiments():
    rng = np.random.default_rng(RNG_SEED)
    df = _wall_frame(rng)
    h = df["h_over_d"].to_numpy(float)
    squeeze = np.minimum(1.0, h / 1.5)  # random from 1.5 D out, pressed toward the wall plane closer in
    df["orientation_deg"] = 90.0 * rng.uniform(size=len(df)) * squeeze
    out = {c["claim"]: c for c in claims_table._orientation_claims(comparison.orientation(df),
                                                             comparison.orientation_trends(df))}
    assert out["fragment orientation depends on h"]["verdict"] == "holds"
    (exp,) = [c for c in out if c.startswith("along the wall")]
    assert out[exp]["verdict"].startswith("fails")  # about 0.35 along the wall at 1.77, against 23/25
    df["orientation_deg"] = rng.uniform(0, 90, len(df))
    out = {c["claim"]: c for c in claims_table._orientation_claims(comparison.orientation(df),
                                                             comparison.orientation_trends(df))}
    assert out["fragment orientation depends on h"]["verdict"] == "cannot tell"


def test_raw_retention_claim_follows_the_sign_of_the_trend():
    rng = np.random.default_rng(RNG_SEED)
    df = frame_like_paper(rng, n=100)
    inv = df["h_over_d"].map(lambda v: 0.0 if not math.isfinite(v) else 1.0 / v)
    df["retained"] = (420 - 60 * inv + 20 * rng.standard_normal(len(df))).round()
    assert claims_table._retained_raw(df)["verdict"] == "holds"
    df["retained"] = (380 + 60 * inv + 20 * rng.standard_normal(len(df))).round()
    assert claims_table._retained_raw(df)["verdict"] == "fails"


@pytest.mark.slow
def test_the_reference_figures_are_drawn_from_the_claim_tables(tmp_path):
    """Issue 13's figures: both fits against D/h, ln T histograms per h on one page, retention and orientation."""
    from solvers.report import figures, table3
    from solvers.report import comparison_tables

    df = _wall_frame(np.random.default_rng(RNG_SEED), n=60)
    df = pd.concat([df, frame_like_paper(np.random.default_rng(RNG_SEED + 1), n=60).query("h_over_d == inf")],
                   ignore_index=True)
    df["detector_min_fragment"] = 0.1
    t4 = table4(df)
    extra = comparison_tables(df, t4, table3(df))
    figures.fits_figure(t4, extra["linearity"], paper.table("fits"), tmp_path, "test")
    figures.lntime_histograms_figure(df, extra["skewness"], tmp_path, "test")
    figures.retention_orientation_figure(extra["retained"], extra["orientation"], tmp_path, "test")
    figures.blocks_figure(extra["blocks"], t4, tmp_path, "test")
    for name in ("fits_vs_inverse_h.png", "lntime_histograms.png", "retention_orientation_vs_h.png", "blocks.png"):
        assert (tmp_path / name).stat().st_size > 10_000, name


def test_the_block_permutation_test_flags_a_shifted_block_and_not_exchangeable_drops():
    rng = np.random.default_rng(RNG_SEED)
    labels = np.repeat(np.arange(6), 25)
    x = rng.lognormal(4.7, 0.35, len(labels))  # skewed, like L
    assert claims._block_sd_permutation_p(x, labels) > 0.01
    shifted = x.copy()
    shifted[labels == 4] *= 2.0  # one block from a different ensemble
    assert claims._block_sd_permutation_p(shifted, labels) < 0.001


def test_row_independence_sees_a_start_that_carries_over_and_none_where_it_does_not():
    rng = np.random.default_rng(RNG_SEED)
    seeds = np.arange(200)
    start = rng.lognormal(6.3, 0.4, len(seeds))  # a property of each seed's cloud
    rows = []
    for h in (np.inf, 5.0, 1.0):
        for s, t0 in zip(seeds, start):
            rows.append({"h_over_d": h, "seed": s, "status": 1, "broke": True, "t_max": 3920.0,
                         "carried": t0 * rng.lognormal(0, 0.1), "fresh": rng.lognormal(6.3, 0.4)})
    df = pd.DataFrame(rows)
    carried = claims.row_independence(df.assign(time=df["carried"]))
    assert (carried["spearman_rho"] > 0.8).all() and len(carried) == 2
    fresh = claims.row_independence(df.assign(time=df["fresh"]))
    assert (fresh["spearman_rho"].abs() < 0.25).all()


def test_the_papers_rank_among_our_blocks_is_counted_and_tested():
    df = frame_like_paper(np.random.default_rng(RNG_SEED), n=90)  # three blocks whose rows sit on the paper's
    t4 = table4(df)
    among = claims.paper_among_blocks(claims.blocks(df), t4)
    rows = among.iloc[:-1]
    assert len(rows) == 11 and (rows["blocks"] == 3).all()
    assert among.iloc[-1]["h_over_d"].startswith("z")
    low = t4.assign(time_paper=t4["time_paper"] * 0.5, length_paper=t4["length_paper"] * 0.5)
    among = claims.paper_among_blocks(claims.blocks(df), low)
    assert (among.iloc[:-1]["blocks_below_paper_time"] == 0).all() and among.iloc[-1]["blocks_below_paper_time"] < -3


def test_a_pipe_inside_a_markdown_cell_is_escaped():
    from solvers.report.markdown import markdown_table

    row = markdown_table(pd.DataFrame({"test": ["|skew ln T| < |skew T|"], "n": [1]})).splitlines()[-1]
    assert row == "| \\|skew ln T\\| < \\|skew T\\| | 1 |"


def test_equal_slopes_is_undefined_not_failed_when_every_line_is_exact():
    """Exact lines have no slope error to weigh by: the chi2 claim says it cannot tell rather than 'fails'."""
    rows = pd.DataFrame({"h_over_d": ["inf", "1"], "slope": [0.01, 0.02], "slope_err": [0.0, 0.0]})
    eq = claims._equal_slopes(rows)
    assert np.isnan(eq["p"]) and np.isnan(eq["mean_slope"])
    noisy = claims._equal_slopes(rows.assign(slope_err=[0.001, 0.001]))
    assert noisy["p"] < 1e-6 and noisy["mean_slope"] == pytest.approx(0.015)


def test_the_omnibus_log_rank_is_scipys_for_two_groups_and_quiet_for_one_distribution():
    """Issue 31: the k-group log-rank beside the trend test."""
    from scipy import stats

    from solvers.report.statistics import logrank_omnibus

    rng = np.random.default_rng(20261217)
    a, b = rng.exponential(1.0, 80), rng.exponential(1.3, 90)
    ea, eb = rng.random(80) < 0.8, rng.random(90) < 0.7
    sf = pd.DataFrame({"h_over_d": [1.0] * 80 + [5.0] * 90, "t": np.r_[a, b], "event": np.r_[ea, eb]})
    ref = stats.logrank(stats.CensoredData(uncensored=a[ea], right=a[~ea]),
                        stats.CensoredData(uncensored=b[eb], right=b[~eb]))
    out = logrank_omnibus(sf)
    assert out["dof"] == 1 and out["chi2"] == pytest.approx(ref.statistic ** 2) and out["p"] == pytest.approx(ref.pvalue)
    same = pd.DataFrame({"h_over_d": np.repeat([1.0, 2.0, 5.0, np.inf], 200), "t": rng.exponential(1.0, 800),
                         "event": rng.random(800) < 0.8})
    quiet = logrank_omnibus(same)
    assert quiet["dof"] == 3 and quiet["p"] > 0.01


def test_all_particle_centroid_beside_the_body_from_stored_positions(tmp_path):
    import numpy as np
    import pandas as pd

    from solvers.ensemble import Store
    from solvers.report.comparison import migration_all_particles

    rng = np.random.default_rng(7)
    rows = []
    (tmp_path / "drops").mkdir()
    for seed in range(3):
        pos = rng.normal(size=(50, 3)) + [0.0, 0.0, 3.0]
        np.savez(tmp_path / "drops" / f"d{seed}.npz", onset=pos)
        rows.append({"key": f"d{seed}", "h_over_d": 2.0, "seed": seed, "status": 1, "broke": True,
                     "z_at_time": pos[:, 2].mean() + 0.5, "snapshots_file": f"d{seed}.npz"})
    rows.append({"key": "d9", "h_over_d": 2.0, "seed": 9, "status": 1, "broke": True, "z_at_time": 9.0,
                 "snapshots_file": None})
    out = migration_all_particles(pd.DataFrame(rows), Store(tmp_path)).iloc[0]
    assert out["drops"] == 3  # the drop without positions is not counted
    assert out["body_minus_all"] == pytest.approx(0.5)
    assert out["share_of_body_drift_from_selection"] == pytest.approx(0.5 / (out["body_h_at_T"] - 2.0))


def test_one_multiplicity_rule_over_the_claims_table():
    import numpy as np
    import pandas as pd

    from solvers.report.claims_table import family_wise, holm

    np.testing.assert_allclose(holm([0.01, 0.04, 0.03, np.nan, 0.005]), [0.03, 0.06, 0.06, np.nan, 0.02])
    t = family_wise(pd.DataFrame({"claim": ["a", "b", "c"], "verdict": ["fails", "holds", "cannot tell"],
                                  "p": [0.001, 0.03, 0.5]}))
    assert t["verdict"].tolist() == ["fails", "holds (not after Holm over the table)", "cannot tell"]


def test_censoring_aware_summaries_of_t():
    import numpy as np

    from solvers.report.statistics import cumulative_incidence, restricted_mean

    t = np.array([1.0, 2.0, 3.0, 4.0])
    assert restricted_mean(t, np.ones(4, bool), 10.0)[0] == pytest.approx(t.mean())  # nothing censored
    # censored at 2: S = 1 to 1, 3/4 to 3, then (3/4)(1/2) to 4, 0 after: area 1 + 1.5 + 0.375 = ... by hand
    area, _ = restricted_mean(np.array([1.0, 2.0, 3.0, 4.0]), np.array([True, False, True, True]), 10.0)
    assert area == pytest.approx(1.0 + 0.75 * 2.0 + 0.375 * 1.0)
    # a competing failure removes a drop that could otherwise have broken
    assert cumulative_incidence(t, np.array([1, 2, 1, 0]), 1, 10.0) == pytest.approx(0.5)
    assert cumulative_incidence(t, np.array([1, 2, 1, 0]), 2, 10.0) == pytest.approx(0.25)
