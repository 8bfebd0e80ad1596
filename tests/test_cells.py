"""Cells of the statistical work-precision study against a reference, on constructed ensembles (issue 12)."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from solvers.report.cells import UNRECORDED_CPU, compare_cells, cost_cpu, deciding_test, indistinguishable

RNG_SEED = 20261213


def ensemble(rng, n, h=math.inf, t_scale=1.0, l_shift=0.0):
    lnt = rng.normal(6.3, 0.4, n) + math.log(t_scale)
    length = 190.0 + 60.0 * (lnt - lnt.mean()) / 0.4 + l_shift + rng.normal(0, 5, n)
    broke = lnt < 7.5  # the slow ones do not break by T_k
    return pd.DataFrame({"h_over_d": h, "seed": np.arange(n), "status": 0, "broke": broke,
                         "time": np.where(broke, np.exp(lnt), np.nan), "t_max": 3920.0,
                         "t_final": np.where(broke, np.exp(lnt) + 20, 3920.0),
                         "length": np.where(broke, length, np.nan), "n_fragments": np.where(broke, 2, 1),
                         "nfev": rng.integers(3000, 6000, n), "wall_seconds": rng.uniform(10, 20, n)})


def test_a_cell_against_itself_shifts_nothing_and_sees_its_own_power():
    rng = np.random.default_rng(RNG_SEED)
    ref = ensemble(rng, 300)
    out = compare_cells({"ref": ref}, "ref").iloc[0]
    assert out["length_shift_pct"] == pytest.approx(0.0) and out["time_shift_pct"] == pytest.approx(0.0)
    assert indistinguishable(out)
    # 300 drops each: about 6.5 % in L and 11 % in T with these spreads (the figures)
    assert 3.0 < out["min_detectable_length_pct"] < 10.0 and 5.0 < out["min_detectable_time_pct"] < 15.0


def test_a_real_twenty_percent_shift_in_t_is_seen_and_a_replica_is_not():
    rng = np.random.default_rng(RNG_SEED)
    cells = {"ref": ensemble(rng, 300), "replica": ensemble(rng, 300), "slow": ensemble(rng, 300, t_scale=1.2)}
    out = compare_cells(cells, "ref").set_index("cell")
    assert indistinguishable(out.loc["replica"])
    slow = out.loc["slow"]
    assert slow["time_shift_ci_low_pct"] > 5.0 and not indistinguishable(slow)
    assert slow["logrank_p"] < 0.01
    assert out.loc["replica", "nfev_p90"] >= out.loc["replica", "nfev_median"]


def test_cpu_seconds_come_only_from_records_that_measured_them():
    rng = np.random.default_rng(RNG_SEED)
    cell = ensemble(rng, 40)
    cell["cpu_seconds"] = np.where(cell["seed"] < 10, np.nan, 3.0)  # ten older drops measured wall time only
    cell["threads"] = np.where(cell["seed"] < 10, np.nan, 1)
    cell.loc[cell["seed"] >= 35, ["cpu_seconds", "threads"]] = (7.0, 2)  # five on two threads: not pooled
    out = compare_cells({"ref": cell}, "ref").iloc[0]
    assert out["cpu_seconds_median"] == 3.0 and out["cpu_seconds_drops"] == 25
    assert 10.0 <= out["wall_seconds_median"] <= 20.0
    old = compare_cells({"ref": ensemble(rng, 40)}, "ref").iloc[0]  # no record has it: none is made up
    assert math.isnan(old["cpu_seconds_median"]) and old["cpu_seconds_drops"] == 0


def test_every_cell_is_costed_on_the_one_cpu_that_ran_most_of_the_drops():
    rng = np.random.default_rng(RNG_SEED)
    ref, cell = ensemble(rng, 40), ensemble(rng, 40)
    for df in (ref, cell):
        df["threads"], df["cpu_seconds"] = 1, 3.0
    ref["cpu"] = np.where(ref["seed"] < 30, None, "fast")  # 30 older records name no CPU
    cell["cpu"] = np.where(cell["seed"] < 20, None, "fast")
    cell.loc[cell["cpu"] == "fast", ["cpu_seconds", "wall_seconds"]] = 1.0  # the other model's must not enter
    assert cost_cpu({"ref": ref, "cell": cell}) == UNRECORDED_CPU  # 50 unrecorded against 30
    out = compare_cells({"ref": ref, "cell": cell}, "ref").set_index("cell")
    assert (out["cpu_seconds_median"] == 3.0).all() and list(out["cpu_seconds_drops"]) == [30, 20]
    assert (out["wall_seconds_median"] >= 10.0).all()  # wall seconds likewise: only the cost CPU's
    assert (out["cost_cpu"] == UNRECORDED_CPU).all()
    cell["cpu"] = "fast"  # now the named model ran most: only its drops are costed
    assert cost_cpu({"ref": ref, "cell": cell}) == "fast"
    assert cost_cpu({"b": cell.assign(cpu="b"), "a": cell.assign(cpu="a")}) == "a"  # a tie: by name, not order
    assert cost_cpu({"ref": ensemble(rng, 5)}) == UNRECORDED_CPU  # nothing costed at all


def test_the_shift_p_values_agree_with_the_95_percent_intervals():
    rng = np.random.default_rng(RNG_SEED)
    cells = {"ref": ensemble(rng, 300), "slow": ensemble(rng, 300, t_scale=1.2), "long": ensemble(rng, 300, l_shift=15)}
    for _, r in compare_cells(cells, "ref").iterrows():
        excludes_0 = not (r["time_shift_ci_low_pct"] <= 0.0 <= r["time_shift_ci_high_pct"])
        assert (r["time_shift_p"] < 0.05) == excludes_0
        assert (r["length_shift_p"] < 0.05) == (abs(r["length_shift_pct"]) > r["length_shift_ci_pct"])


def test_the_verdict_holds_the_whole_family_of_tests_to_one_error_rate():
    """Ten p values per cell (five tests at two h/D): one p of 0.02 is what chance gives a replica
    about one time in six, so it does not make the cell distinguishable; 0.001 does (below 0.05/10)."""
    calm = {"length_shift_p": 0.6, "time_shift_p": 0.4, "logrank_p": 0.5, "anderson_darling_L_p": 0.3,
            "failed_p": 1.0}
    rows = pd.DataFrame([calm, calm])
    assert indistinguishable(rows)
    assert indistinguishable(rows.assign(logrank_p=[0.02, 0.5]))
    assert not indistinguishable(rows.assign(logrank_p=[0.001, 0.5]))
    # one h/D alone is a family of five: 0.02 is above 0.05/5, 0.005 below
    assert indistinguishable(rows.iloc[0].copy().replace(0.5, 0.02))
    assert not indistinguishable(rows.iloc[0].copy().replace(0.5, 0.005))
    # a test not measured (too few drops) is left out of the family, not counted as passed:
    # 0.0055 passes among ten (0.005) but not among the eight left (0.00625)
    assert indistinguishable(rows.assign(logrank_p=[0.0055, 0.5]))
    assert not indistinguishable(rows.assign(anderson_darling_L_p=np.nan, logrank_p=[0.0055, 0.5]))
    # the verdict names the test that decides it, at its h/D, with the family-adjusted p
    named = rows.assign(h_over_d=["inf", "1"], failed_p=[1.0, 0.003])
    assert deciding_test(named) == {"test": "failed_p", "h_over_d": "1", "p": 0.003, "adjusted_p": 0.03}
    assert deciding_test(named.assign(failed_p=np.nan))["adjusted_p"] == 1.0  # 0.3 x 8, capped
    assert deciding_test(named[[]].assign(h_over_d=["inf", "1"]))["test"] == ""  # nothing measured: no test, no reject


def test_a_setting_that_loses_drops_to_failures_is_not_indistinguishable():
    rng = np.random.default_rng(RNG_SEED)
    ref, cell = ensemble(rng, 100), ensemble(rng, 100)
    cell.loc[cell.index[:12], ["status", "broke"]] = (-1, False)  # 12 of 100 stopped by a wall crossing
    out = compare_cells({"ref": ref, "lossy": cell, "replica": ensemble(rng, 100)}, "ref").set_index("cell")
    assert out.loc["lossy", "failed_p"] < 0.001 and not indistinguishable(out.loc["lossy"])
    assert out.loc["replica", "failed_p"] == 1.0


def test_a_cell_that_remembers_its_seeds_shows_it_and_an_independent_one_does_not():
    rng = np.random.default_rng(RNG_SEED)
    ref = ensemble(rng, 200)
    echo = ref.copy()  # the same clouds break at nearly the same times: the start carried over
    echo["time"] = echo["time"] * rng.lognormal(0.0, 0.05, len(echo))
    out = compare_cells({"ref": ref, "echo": echo, "fresh": ensemble(rng, 200)}, "ref").set_index("cell")
    assert out.loc["echo", "seed_rho"] > 0.9 and out.loc["echo", "seed_rho_p"] < 1e-6
    assert abs(out.loc["fresh", "seed_rho"]) < 0.2


def test_the_verdict_sees_a_larger_shift_than_two_sigma_and_says_how_much_larger():
    """Ten tests held to one 5 % error: a shift test must pass |z| = 2.81, not 2, so the shift the verdict
    sees half the time is 2.81/2 of the issue's minimum detectable shift (in L; in ln T likewise)."""
    from solvers.report.cells import DETECTABLE_SIGMAS, Z95, family_z, with_family_detectable

    assert math.isclose(family_z(1), Z95) and math.isclose(family_z(10), 2.807033768343811)
    rng = np.random.default_rng(RNG_SEED)
    out = with_family_detectable(compare_cells({"ref": ensemble(rng, 300), "cell": ensemble(rng, 300)}, "ref"), 10)
    r = out.set_index("cell").loc["cell"]
    ratio = family_z(10) / DETECTABLE_SIGMAS
    assert math.isclose(r["family_detectable_length_pct"], ratio * r["min_detectable_length_pct"])
    assert math.isclose(math.log1p(r["family_detectable_time_pct"] / 100),
                        ratio * math.log1p(r["min_detectable_time_pct"] / 100))
    # a shift of that size, tested alone, sits exactly at the family's per-test threshold 0.05/10
    assert math.isclose(2 * stats.norm.sf(r["family_detectable_length_pct"] / r["length_shift_sd_pct"]), 0.005)


def test_failures_that_take_long_lived_drops_bias_mean_ln_t_low_and_the_report_says_by_how_much():
    """A drop fails only while unbroken: late failures remove the long-lived drops, early ones (before any
    break-up) remove drops at random and bias nothing.  No failures, no bias."""
    from solvers.report.cells import failure_censoring_shift

    rng = np.random.default_rng(RNG_SEED)
    ref = ensemble(rng, 300)
    late = ref.copy()
    t_late = float(np.quantile(ref.loc[ref["broke"].astype(bool), "time"], 0.7))
    late.loc[late.index[:30], ["status", "broke", "t_final"]] = (-1, False, t_late)
    early = late.assign(t_final=np.where(late["status"] < 0, 1e-3, late["t_final"]))
    assert failure_censoring_shift(ref, ref) == {"time_pct": 0.0, "length_pct": 0.0}
    biased, unbiased = failure_censoring_shift(late, ref), failure_censoring_shift(early, ref)
    assert biased["time_pct"] < -2.0 and biased["length_pct"] < -2.0  # long-lived drops travel further
    assert abs(unbiased["time_pct"]) < 1.0 and abs(unbiased["length_pct"]) < 1.0


def test_equivalence_bounds_a_replica_within_the_margins_and_not_a_shifted_cell():
    """Issue 31: 'not distinguished' is about power; TOST against the declared margins bounds the shift."""
    from solvers.report.cells import equivalent
    from solvers.report.equivalence import MARGIN_TIME

    rng = np.random.default_rng(RNG_SEED)
    cells = {"ref": ensemble(rng, 300), "replica": ensemble(rng, 300),
             "slow": ensemble(rng, 300, t_scale=1 + 1.5 * MARGIN_TIME)}
    out = compare_cells(cells, "ref").set_index("cell")
    rep, slow = out.loc["replica"], out.loc["slow"]
    assert rep["L_lo90"] < rep["L_shift"] < rep["L_hi90"] and rep["T_lo90"] < rep["T_shift"] < rep["T_hi90"]
    assert equivalent(rep) and rep["equivalent"]
    assert not slow["T_equivalent"] and not equivalent(slow)


def _row(L=(0.0, -0.05, 0.05), T=(0.0, -0.05, 0.05), failures_ok=True, cpu=10.0, h=1.0):
    return {"L_shift": L[0], "L_lo90": L[1], "L_hi90": L[2], "T_shift": T[0], "T_lo90": T[1], "T_hi90": T[2],
            "failures_within_margin": failures_ok, "cpu_seconds_mean_any_cpu": cpu, "h_over_d": h}


def test_what_would_decide_a_cell_scales_its_widest_interval_to_the_margin():
    from solvers.report.equivalence import MARGIN_TIME, seeds_to_decide, what_would_decide

    inside = _row()
    assert math.isnan(seeds_to_decide(inside, 300))  # already equivalent: nothing to decide
    # T's 90 % interval +-0.16 about no shift: it fits +-MARGIN_TIME at (0.16 / MARGIN_TIME)^2 times the seeds
    wide = _row(T=(0.0, -0.16, 0.16))
    assert seeds_to_decide(wide, 300) == math.ceil(300 * (0.16 / MARGIN_TIME) ** 2)
    # a measured shift at the margin: no number of drops shows it equivalent
    assert seeds_to_decide(_row(T=(MARGIN_TIME, 0.05, 0.2)), 300) is None
    words = what_would_decide([wide], 300, {1.0: 20.0})
    need = seeds_to_decide(wide, 300)
    assert words.startswith(f"{need} seeds per h/D ({need - 300} more")
    assert f"{(need - 300) * 30.0 / 3600:.2g} CPU-hours" in words  # its drops and the reference's, per h/D
    assert what_would_decide([_row(T=(MARGIN_TIME, 0.05, 0.2))], 300, {}).startswith("no number of drops")
    assert "only the failures" in what_would_decide([_row(failures_ok=False)], 300, {})
