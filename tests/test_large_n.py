"""The particle-number study (issue 14): its statistics, power laws and experiment frame; the command."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from solvers.__main__ import main
from solvers.studies.large_n import n_dependence as nd
from solvers.studies.large_n import tolerance_shift
from solvers.report import paper

SEED = 20261213


def synthetic(n_particles: int, rng, drops: int = 40, scale: float = 1.0) -> pd.DataFrame:
    rows = []
    for h in (math.inf, 1.77):
        for k in range(drops):
            broke = k % 10 != 0  # every tenth drop censored
            rows.append({"h_over_d": h, "seed": k, "status": 1 if broke else 0, "broke": broke,
                         "time": scale * 500.0 * np.exp(0.1 * rng.standard_normal()) if broke else np.nan,
                         "length": scale * 200.0 + 10.0 * rng.standard_normal() if broke else np.nan,
                         "retained": int(0.55 * n_particles) if broke else np.nan,
                         "n_fragments": 3 if k % 4 == 0 else 2, "orientation_deg": 10.0 if k % 3 == 0 else 60.0,
                         "z_at_time": 2.4 if math.isfinite(h) else 0.0, "t_max": 3920.0,
                         "nfev": 4000 if broke else 20000, "t_final": 600.0 if broke else 3920.0})
    df = pd.DataFrame(rows)
    df["split_time"] = df["time"] + 24.0  # the split 24 tau after the bending onset
    return df


def test_table_counts_censoring_and_means():
    rng = np.random.default_rng(SEED)
    frames = {700: synthetic(700, rng), 1400: synthetic(1400, rng, scale=1.3)}
    t = nd.n_table(frames)
    assert list(t["n_particles"]) == [700, 700, 1400, 1400]
    assert (t["drops"] == 40).all() and (t["censored"] == 4).all() and (t["broke"] == 36).all()
    assert np.allclose(t["retained_fraction"], 0.55, atol=1e-3)
    wall = t[t["h_over_d"] == "1.77"]
    assert np.allclose(wall["h_at_T"], 2.4) and wall["along_wall"].between(0.2, 0.5).all()
    assert t[t["h_over_d"] == "inf"]["along_wall"].isna().all()  # no wall, no "along the wall"
    assert (t["time_err"] > 0).all() and (t["length_err"] > 0).all()
    assert np.allclose(t["nfev_per_tau_median"], 4000 / 600.0)
    assert np.allclose(t["split_after_T_median"], 24.0)
    # seeds 4, 8, 12, 16, 24, 28, 32, 36 break into three (0 and 20 are censored): the count beside the rate
    assert (t["three_or_more_count"] == 8).all() and (t["three_or_more_of"] == 36).all()
    assert np.allclose(t["three_or_more"], 8 / 36)


def test_censoring_free_statistics_median_and_logrank_against_the_smallest_n():
    rng = np.random.default_rng(SEED)
    t = nd.n_table({700: synthetic(700, rng), 1400: synthetic(1400, rng, scale=1.3)})
    small, large = t[t["n_particles"] == 700], t[t["n_particles"] == 1400]
    assert small["logrank_p_vs_smallest_n"].isna().all()  # no test of a size against itself
    assert (large["logrank_p_vs_smallest_n"] < 1e-3).all()  # times 30 % longer, spread 10 %: plainly different
    assert (t["km_median_time_lo"] <= t["km_median_time"]).all() and (t["km_median_time"] <= t["km_median_time_hi"]).all()
    ratio = large["km_median_time"].to_numpy() / small["km_median_time"].to_numpy()
    assert np.allclose(ratio, 1.3, rtol=0.1)


def test_kaplan_meier_median_by_hand():
    from scipy import stats

    from solvers.report.statistics import km_times

    # no censoring: S falls to 1/2 at the 5th of 9 ordered times, to 3/4 at the 3rd, to 1/4 at the 7th
    nine = km_times(stats.CensoredData(uncensored=np.arange(1.0, 10.0)))
    assert nine["median"] == 5.0 and nine["q25"] == 3.0 and nine["q75"] == 7.0
    assert nine["median_lo"] <= 5.0 <= nine["median_hi"]
    # 1, 2, 3 events, 3.5 censored, 4, 5 events: S = 5/6, 4/6, 3/6 at 3
    assert km_times(stats.CensoredData(uncensored=[1.0, 2.0, 3.0, 4.0, 5.0], right=[3.5]))["median"] == 3.0
    # more than half censored: no median, and no time by which three quarters broke
    few = km_times(stats.CensoredData(uncensored=[1.0], right=[2.0, 2.0, 2.0]))
    assert math.isnan(few["median"]) and math.isnan(few["q75"]) and few["q25"] == 1.0


def test_power_law_recovers_an_exact_exponent_with_its_error_from_the_sems():
    n = np.array([700.0, 1400.0, 2800.0, 7100.0])
    q = 3.0 * n ** 0.37
    fit = nd.power_law(n, q, 0.01 * q)
    assert fit["exponent"] == pytest.approx(0.37, abs=1e-12) and fit["prefactor"] == pytest.approx(3.0)
    assert fit["chi2"] == pytest.approx(0.0, abs=1e-12)
    x = np.log(n)  # equal relative errors: var(b) = 0.01^2 / sum (ln N - mean)^2, never shrunk by a small chi^2
    assert fit["exponent_err"] == pytest.approx(0.01 / math.sqrt(((x - x.mean()) ** 2).sum()))
    two = nd.power_law(n[:2], q[:2], 0.01 * q[:2])  # known errors: two sizes give the slope's error, no chi^2
    assert two["exponent"] == pytest.approx(0.37) and two["exponent_err"] == pytest.approx(0.01 * math.sqrt(2) / math.log(2))
    assert math.isnan(two["chi2"])
    single = nd.power_law(np.append(n, 14200.0), np.append(q, 1.0), np.append(0.01 * q, np.nan))
    assert single["points"] == 4 and single["exponent"] == pytest.approx(0.37)  # a size of one drop is left out
    wobble = np.array([1.05, 0.94, 1.06, 0.97])  # scatter five times the errors: the error grows with sqrt(chi^2/dof)
    noisy = nd.power_law(n, q * wobble, 0.01 * q)
    assert noisy["chi2"] > 10 * noisy["dof"]
    assert noisy["exponent_err"] == pytest.approx(fit["exponent_err"] * math.sqrt(noisy["chi2"] / noisy["dof"]), rel=0.05)


def test_where_the_power_law_meets_a_target_and_its_interval():
    n = np.array([700.0, 1400.0, 2800.0])
    q = 100.0 * (n / 700.0) ** 0.5
    law = nd.power_law(n, q, 0.02 * q)
    m = nd.meets_experiment(law, 400.0)  # 100 (N/700)^0.5 = 400 at N = 700 * 16
    assert m["n_star"] == pytest.approx(11200.0, rel=1e-9)
    assert m["n_star_lo"] < 11200.0 < m["n_star_hi"]
    near = nd.meets_experiment(law, 150.0)  # inside the sizes run: a narrower interval than far out
    assert near["n_star_hi"] / near["n_star_lo"] < m["n_star_hi"] / m["n_star_lo"]
    assert math.isnan(nd.meets_experiment({**law, "exponent": 0.0}, 400.0)["n_star"])


def test_experiments_and_the_laboratory_frame_come_from_table_two():
    t2 = paper.table("II").set_index("h_mm")
    exp = nd.experiments().set_index("h_mm")
    for mm in (2, 100):
        assert exp.loc[mm, "L_over_D"] == t2.loc[mm, "L_mm"] / t2.loc[mm, "D_mm"]
        assert exp.loc[mm, "T_over_tau"] == t2.loc[mm, "T_s"] * t2.loc[mm, "inv_tau_per_s"]
    rng = np.random.default_rng(SEED)
    t = nd.n_table({700: synthetic(700, rng)})
    lab = nd.lab_frame(t)
    for size in nd.LAB_SIZES:
        f = nd.v0_fraction(size, 700)
        assert np.allclose(lab[f"L_lab_{size}"], t["length"] + f * t["time"])
    # the paper's V0/upsilon = 5/(6 N d/D) at N = 700: 0.02 (model I) and 0.05 (model II); in D/tau half that,
    # and under model I it falls as N^(-2/3)
    assert round(2 * nd.v0_fraction("I", 700), 2) == 0.02 and round(2 * nd.v0_fraction("II", 700), 2) == 0.05
    assert nd.v0_fraction("I", 7100) / nd.v0_fraction("I", 700) == pytest.approx((7100 / 700) ** (-2 / 3))
    assert lab["T_minus_experiment_sigma"].notna().all()


@pytest.mark.slow
def test_the_command_runs_a_small_size_and_refuses_bad_input(tmp_path, capsys):
    root = tmp_path / "large_n"
    assert main(["large-n", "--n", "300", "--seeds", "1", "--t-max", "200", "--root", str(root), "--base", "none",
                 "--workers", "1", "--no-progress"]) == 0
    assert len(list((root / "N300" / "drops").glob("*.json"))) == 2  # one seed at each of the two distances
    for name in ("n_dependence.csv", "n_dependence.md", "power_laws.csv", "lab_frame.csv", "meets_experiments.csv",
                 "n_dependence.png", "survival_by_n.png"):
        assert (root / name).stat().st_size > 0
    capsys.readouterr()
    assert main(["large-n", "--n", "abc", "--root", str(root)]) == 2
    assert main(["large-n", "--n", "500", "--root", str(root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "comma list" in err[0] and "give --seeds" in err[1]


def test_the_model_meets_or_leaves_each_experiment():
    rng = np.random.default_rng(SEED)
    t = nd.n_table({700: synthetic(700, rng), 1400: synthetic(1400, rng, scale=1.3)})
    meet = nd.where_model_meets_experiments(t, nd.lab_frame(t)).set_index(["h_mm", "quantity"])
    assert len(meet) == 2 * (1 + len(nd.LAB_SIZES))
    # T about 500 at N = 700 and 650 at 1400 brackets the 2 mm experiment's 553: met between the two sizes
    assert meet.loc[(2, "mean T/tau"), "reading"] == "the power law crosses it within the sizes run"
    assert 700 < meet.loc[(2, "mean T/tau"), "n_star"] < 1400
    # L about 205 already above the 2 mm experiment's 163 and growing: it moves away
    assert meet.loc[(2, "lab-frame L/D, V0 of model I"), "reading"].startswith("moves away from it as N grows")
    # T below the 100 mm experiment's 776 and growing: reached only beyond N = 1400
    assert meet.loc[(100, "mean T/tau"), "reading"].startswith("approaches it")
    assert meet.loc[(2, "mean T/tau"), "passes_between_sizes"] == "700–1400"
    assert meet.loc[(100, "mean T/tau"), "passes_between_sizes"] == "none"


def test_sizes_off_a_power_law_are_not_extrapolated():
    rng = np.random.default_rng(SEED)
    frames = {700: synthetic(700, rng), 1400: synthetic(1400, rng, scale=0.8), 2800: synthetic(2800, rng, scale=1.3)}
    t = nd.n_table(frames)  # T falls, then rises: no power law through the three sizes
    meet = nd.where_model_meets_experiments(t, nd.lab_frame(t)).set_index(["h_mm", "quantity"])
    row = meet.loc[(2, "mean T/tau")]
    assert row["power_law_p"] < nd.POWER_LAW_P and row["reading"].startswith("not a power law")
    assert math.isnan(row["n_star"]) and row["passes_between_sizes"] == "1400–2800"


def test_the_dip_table_finds_a_slow_tail_that_the_larger_size_lacks():
    rng = np.random.default_rng(SEED)
    small = synthetic(700, rng, drops=200)
    slow = small["seed"] % 2 == 1  # half the small drops are slow and have shed more of themselves
    small.loc[slow & small["broke"], "time"] *= 3.0
    small.loc[slow & small["broke"], "retained"] = int(0.35 * 700)
    small["split_time"] = small["time"] + 24.0
    large = synthetic(1400, rng, drops=200, scale=1.2)  # every drop a little later than the small fast half
    dip = nd.dip_table({700: small, 1400: large})
    assert set(dip["clock"]) == {"T", "split"} and len(dip) == 8
    t = dip[dip["clock"] == "T"].set_index(["n_particles", "h_over_d"])
    for h in ("inf", "1.77"):
        assert t.loc[(1400, h), "t10_lo"] > t.loc[(700, h), "t10_hi"]  # the early breakers come later ...
        assert t.loc[(1400, h), "t75_hi"] < t.loc[(700, h), "t75_lo"]  # ... the slow tail is gone
        assert t.loc[(700, h), "rho_T_retained"] < -0.5
        assert t.loc[(700, h), "t10_lo"] <= t.loc[(700, h), "t10"] <= t.loc[(700, h), "t10_hi"]
    words = nd.dip_sentence(dip, 700, 1400)
    assert "h/D = inf, T: 10 % by" in words and "(later)" in words and "(earlier)" in words
    assert words.count("h/D = ") == 4  # both distances, both clocks


def test_a_kaplan_meier_quantile_by_hand():
    from scipy import stats

    from solvers.report.statistics import km_quantile

    data = stats.CensoredData(uncensored=[1.0, 2.0, 3.0, 4.0], right=[10.0])
    assert km_quantile(data, 0.2)["time"] == 1.0  # S = 0.8 after t = 1
    assert km_quantile(data, 0.5)["time"] == 3.0  # S = 0.6, then 0.4 at t = 3
    assert math.isnan(km_quantile(data, 0.9)["time"])  # S stops at 0.2, held up by the censored drop


def test_the_laboratory_frame_reads_the_experiments_T_both_ways():
    rng = np.random.default_rng(SEED)
    t = nd.n_table({700: synthetic(700, rng)})
    lab = nd.lab_frame(t)
    assert np.allclose(lab["time_geometric"], np.exp(t["ln_time"]))
    assert np.allclose(lab["time_geometric_err"], lab["time_geometric"] * t["ln_time_err"])
    wall = lab[lab["h_over_d"] == "1.77"].iloc[0]
    exp = nd.experiments().set_index("h_over_d").loc["1.77"]
    assert math.isclose(wall["T_geometric_minus_experiment_sigma"],
                        (wall["time_geometric"] - exp["T_over_tau"]) / math.hypot(wall["time_geometric_err"],
                                                                                exp["T_over_tau_err"]))
    assert wall["time_geometric"] < wall["time"]  # a geometric mean never exceeds the arithmetic one
    assert nd.EXPERIMENT_T_READING in ("geometric", "arithmetic")


def test_variant_trends_report_each_variants_step_between_sizes():
    rng = np.random.default_rng(SEED)
    frames = {700: synthetic(700, rng), 1400: synthetic(1400, rng, scale=0.8)}
    for n, df in frames.items():  # one variant that sees every break-up 10 % later
        for f in ("broke", "time", "length", "n_fragments", "retained", "orientation_deg", "split_time",
                  "z_at_time"):
            df[f"variants/bend_0.7/{f}"] = df[f] * 1.1 if f in ("time", "split_time") else df[f]
    tr = nd.variant_trends(frames)
    assert set(tr["variant"]) == {nd.MAIN_DETECTOR, "bend_0.7"} and len(tr) == 4
    for _, r in tr.iterrows():
        assert r["from_n"] == 700 and r["to_n"] == 1400
        assert r["ln_time_change"] < 0 and r["ln_time_change_z"] < -5  # T falls by a fifth at both
        assert math.isclose(r["ln_time_change_z"], r["ln_time_change"] / r["ln_time_change_err"])
    main = tr[tr["variant"] == nd.MAIN_DETECTOR].set_index("h_over_d")["ln_time_change"]
    late = tr[tr["variant"] == "bend_0.7"].set_index("h_over_d")["ln_time_change"]
    assert np.allclose(main, late)  # a constant factor on T at both sizes leaves the step in ln T unchanged
    assert nd.variant_trends({700: frames[700]}).empty  # one size: no step


def test_the_sizes_can_run_with_the_detector_variants():
    from solvers.studies import large_n

    specs = large_n.BY_N[1400].specs(seeds=1, sensitivity=True)
    assert len(specs) == 2 and all(s.sensitivity for s in specs)
    assert not any(s.sensitivity for s in large_n.BY_N[1400].specs(seeds=1))


def test_the_tolerance_shift_is_judged_on_the_seeds_both_hold():
    rng = np.random.default_rng(SEED)
    ref = synthetic(2800, rng, drops=60)
    cell = ref[ref["seed"] < 50].copy()  # the same drops on 50 of the reference's 60 seeds ...
    cell["time"] *= 1.02  # ... 2 % later
    t = tolerance_shift.tolerance_shift({2800: cell}, {2800: ref})
    assert list(t["seeds"]) == [50, 50] and len(t) == 2
    assert np.allclose(t["T_shift"], 0.02, atol=1e-12)  # exactly: the reference is cut to the cell's seeds
    assert np.allclose(t["L_shift"], 0.0, atol=1e-12)
    assert t["L_equivalent"].all() and t["T_equivalent"].all()  # within +-8 % and +-12 %
    assert not t["failures_within_margin"].any()  # 50 a side cannot show a 2-point failure margin
    assert (t["rho_lnT"] > 0.99).all()  # the same clouds, the same times
    assert tolerance_shift.tolerance_shift({1400: cell}, {2800: ref}).empty  # no reference at that N: nothing compared


def test_a_rerun_is_checked_against_the_stored_outcomes():
    rng = np.random.default_rng(SEED)
    stored = synthetic(1400, rng)
    rerun = stored[stored["seed"] < 10].copy()
    assert tolerance_shift.rerun_matches({1400: rerun}, {1400: stored}).iloc[0][["shared_drops", "identical"]].tolist() == [20, 20]
    rerun.loc[rerun.index[3], "time"] += 2.0  # one outcome moved: named
    r = tolerance_shift.rerun_matches({1400: rerun}, {1400: stored}).iloc[0]
    assert r["identical"] == 19 and r["differing"] == f"h/D inf seed {int(rerun.iloc[3]['seed'])}"
