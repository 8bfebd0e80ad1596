"""The particle-number study (issue 14): its statistics, power laws and experiment frame; the command."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from solvers.__main__ import main
from solvers.report import n_dependence as nd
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
    return pd.DataFrame(rows)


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

    from solvers.report.statistics import km_median

    # no censoring: S falls to 1/2 at the 5th of 9 ordered times
    assert km_median(stats.CensoredData(uncensored=np.arange(1.0, 10.0)))[0] == 5.0
    # 1, 2, 3 events, 3.5 censored, 4, 5 events: S = 5/6, 4/6, 3/6 at 3
    assert km_median(stats.CensoredData(uncensored=[1.0, 2.0, 3.0, 4.0, 5.0], right=[3.5]))[0] == 3.0
    # more than half censored: no median
    assert math.isnan(km_median(stats.CensoredData(uncensored=[1.0], right=[2.0, 2.0, 2.0]))[0])


def test_power_law_recovers_an_exact_exponent_and_needs_three_sizes_for_its_error():
    n = np.array([700.0, 1400.0, 2800.0, 7100.0])
    q = 3.0 * n ** 0.37
    fit = nd.power_law(n, q, 0.01 * q)
    assert fit["exponent"] == pytest.approx(0.37, abs=1e-12) and fit["prefactor"] == pytest.approx(3.0)
    assert fit["exponent_err"] == pytest.approx(0.0, abs=1e-9)
    two = nd.power_law(n[:2], q[:2], 0.01 * q[:2])
    assert two["exponent"] == pytest.approx(0.37) and math.isnan(two["exponent_err"])
    noisy = nd.power_law(n, q * np.array([1.02, 0.97, 1.03, 0.99]), 0.02 * q)
    assert 0.0 < noisy["exponent_err"] < 0.1


def test_experiments_and_the_laboratory_frame_come_from_table_two():
    t2 = paper.table("II").set_index("h_mm")
    exp = nd.experiments().set_index("h_mm")
    for mm in (2, 100):
        assert exp.loc[mm, "L_over_D"] == t2.loc[mm, "L_mm"] / t2.loc[mm, "D_mm"]
        assert exp.loc[mm, "T_over_tau"] == t2.loc[mm, "T_s"] * t2.loc[mm, "inv_tau_per_s"]
    rng = np.random.default_rng(SEED)
    t = nd.n_table({700: synthetic(700, rng)})
    lab = nd.lab_frame(t)
    for f in nd.V0T_OVER_T:
        assert np.allclose(lab[f"L_lab_{f:g}"], t["length"] + f * t["time"])
    assert lab["T_minus_experiment_sigma"].notna().all()


def test_the_command_runs_a_small_size_and_refuses_bad_input(tmp_path, capsys):
    root = tmp_path / "large_n"
    assert main(["large-n", "--n", "300", "--seeds", "1", "--t-max", "200", "--root", str(root), "--base", "none",
                 "--workers", "1", "--no-progress"]) == 0
    assert len(list((root / "N300" / "drops").glob("*.json"))) == 2  # one seed at each of the two distances
    for name in ("n_dependence.csv", "n_dependence.md", "power_laws.csv", "lab_frame.csv", "n_dependence.png"):
        assert (root / name).stat().st_size > 0
    capsys.readouterr()
    assert main(["large-n", "--n", "abc", "--root", str(root)]) == 2
    assert main(["large-n", "--n", "500", "--root", str(root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "comma list" in err[0] and "give --seeds" in err[1]
