"""The model ladder's verdict machinery (issue 29): TOST against declared margins, the failure bound, the
"enough from" rule and auto, on synthetic seeded ensembles."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from solvers import ladder
from solvers.studies import ladder as study
from solvers.report import equivalence
from solvers.studies.ladder import report

RNG = 20261217


def ensemble(n: int, seed: int, h: float, length_scale: float = 1.0, time_scale: float = 1.0, failed: int = 0):
    """n drops like the reference's (L ~ 180 D with CV 0.3, ln T sd 0.48 about ln 600), `failed` of them failed."""
    rng = np.random.default_rng(seed)
    L = length_scale * 180 * rng.lognormal(0.0, 0.3, n)
    T = time_scale * 600 * rng.lognormal(0.0, 0.48, n)
    status = np.where(np.arange(n) < failed, -1, 1)
    return pd.DataFrame({"seed": np.arange(n), "h_over_d": h, "status": status, "broke": status > 0,
                         "time": np.where(status > 0, T, np.nan), "length": np.where(status > 0, L, np.nan),
                         "n_fragments": np.where(status > 0, 2, 0), "t_final": np.where(status > 0, T + 40, T / 2),
                         "nfev": 4000.0, "t_max": 3920.0, "failure_time": np.where(status > 0, np.nan, T / 2),
                         "reason": np.where(status > 0, "observer", "wall_crossing")})


def row(cell, ref, seeds=300):
    return report.ladder_row("none", 10.0, cell, ref, seeds, study.ROOT, "unrecorded")


def test_the_same_distribution_is_shown_equivalent_within_the_declared_margins():
    r = row(ensemble(300, RNG, 10.0), ensemble(300, RNG + 1, 10.0))
    assert r["L_equivalent"] and r["T_equivalent"] and r["failures_within_margin"]
    assert r["verdict"].startswith(report.EQUIVALENT)


@pytest.mark.parametrize("scales, criterion", [((1.25, 1.0), "L"), ((1.0, 1.35), "T")])
def test_a_shift_beyond_the_margin_is_not_shown_equivalent_and_says_which(scales, criterion):
    r = row(ensemble(300, RNG, 10.0, *scales), ensemble(300, RNG + 1, 10.0))
    assert r["verdict"] == report.NOT_SHOWN and criterion in r["why"]


def test_a_rung_that_loses_drops_to_the_wall_is_not_enough_whatever_its_l_and_t():
    r = row(ensemble(300, RNG, 10.0, failed=20), ensemble(300, RNG + 1, 10.0))
    assert not r["failures_within_margin"] and "failures" in r["why"]
    assert equivalence.failed_difference_bound(0, 300, 0, 300) < equivalence.MARGIN_FAILED
    assert equivalence.failed_difference_bound(12, 300, 0, 300) > equivalence.MARGIN_FAILED


def test_a_cell_still_filling_has_no_verdict():
    r = row(ensemble(100, RNG, 10.0), ensemble(300, RNG + 1, 10.0))
    assert r["verdict"] == report.NOT_JUDGED


def test_enough_from_needs_every_larger_distance_equivalent():
    eq = report.EQUIVALENT + " within"
    t = pd.DataFrame({"rung": ["none"] * 3 + ["drift"] * 3, "h_over_d": [30.0, 10.0, 5.0] * 2,
                      "complete": True, "verdict": [eq, report.NOT_SHOWN, eq, eq, eq, report.NOT_SHOWN]})
    assert report.enough_from(t) == {"none": 30.0, "drift": 10.0}
    t.loc[0, "verdict"] = report.NOT_SHOWN
    assert report.enough_from(t)["none"] is None


def test_the_margins_are_declared_once_and_tighter_strict_ones_beside_them():
    assert 0 < equivalence.STRICT_MARGINS[0] < equivalence.MARGIN_LENGTH < 0.2
    assert 0 < equivalence.STRICT_MARGINS[1] < equivalence.MARGIN_TIME < 0.2
    assert study.CELLS == tuple(study.LadderCell(r, h) for r in study.RUNGS for h in study.LADDER_H)


def test_auto_picks_the_cheapest_rung_the_verdict_allows(monkeypatch):
    monkeypatch.setattr(ladder, "ENOUGH_FROM", {"none": 30.0, "drift": 10.0})
    assert ladder.auto_model(70.0) == "none"
    assert ladder.auto_model(10.0) == "drift"
    assert ladder.auto_model(5.0) == "blake"
    assert ladder.auto_model(math.inf) == "blake"


def test_the_plan_interleaves_rounds_of_seeds_over_every_cell():
    plan = study.STUDY.plan(None, 50)
    first = plan[: len(study.CELLS) * study.ROUND]
    assert {(s.model.images, s.scene.h_over_d) for _, s in first} == {(c.rung, c.h_over_d) for c in study.CELLS}
    assert max(s.scene.seed for _, s in first) == study.ROUND - 1
    assert all(s.model.images in study.RUNGS and s.method == "ode113" and s.precision == study.PRECISION for _, s in plan)


def test_auto_follows_the_committed_verdict_table():
    """ENOUGH_FROM is written from the ladder's verdict, never before it: it must say what cells.csv says."""
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / study.ROOT / "cells.csv"
    if not path.exists():
        assert ladder.ENOUGH_FROM == {}  # no verdict yet: auto is full images everywhere
        return
    table = pd.read_csv(path)
    enough = report.enough_from(table)
    assert {r: h for r, h in enough.items() if h is not None} == ladder.ENOUGH_FROM


def test_auto_runs_the_paper_protocol_drop_for_drop_as_full_images_while_no_rung_is_enough():
    """With the verdict as committed (no rung equivalent anywhere), auto's drops are blake's, key for key: a
    run under auto is the blake run, and its time is blake's (nothing to time apart)."""
    from solvers.__main__ import _h_list
    from solvers.ensemble import make_specs
    from solvers.protocol import EXPERIMENT_H, PAPER_H

    if ladder.ENOUGH_FROM:
        pytest.skip("a rung is enough somewhere: auto differs from full images there")
    h = _h_list(PAPER_H + "," + EXPERIMENT_H)
    auto = make_specs(700, h, 2, model="auto", sensitivity=True)
    blake = make_specs(700, h, 2, sensitivity=True)
    assert [s.key for s in auto] == [s.key for s in blake]


def test_lost_drops_say_whether_the_rung_lost_the_long_lived_drops():
    """Issue 41.6: the seeds a rung lost are compared in full images with the seeds it kept; where the lost
    seeds are exactly the long-lived ones the log-rank p is small and their median T the larger."""
    import numpy as np
    import pandas as pd

    from solvers.studies.ladder.report import lost_drops

    rng = np.random.default_rng(20261221)
    n = 60
    T = np.sort(rng.uniform(100, 1000, n))  # seed k breaks at T[k]: the last 15 seeds live longest
    ref = pd.DataFrame({"seed": np.arange(n), "h_over_d": 30.0, "status": 1, "broke": True, "time": T,
                        "t_final": T})
    cell = ref.assign(status=np.where(np.arange(n) >= n - 15, -1, 1))
    table = pd.DataFrame([{"rung": "none", "h_over_d": 30.0, "time_shift_pct": -7.0, "failure_bias_time_pct": -6.0}])
    row = lost_drops(table, {"none": cell}, ref).iloc[0]
    assert row["failed"] == 15 and row["T_shift_predicted_pct"] == -6.0
    assert row["km_median_T_full_images_lost_seeds"] > row["km_median_T_full_images_kept_seeds"]
    assert row["logrank_p_lost_vs_kept"] < 1e-3
    shuffled = cell.assign(status=rng.permutation(cell["status"].to_numpy()))  # lost at random
    assert lost_drops(table, {"none": shuffled}, ref).iloc[0]["logrank_p_lost_vs_kept"] > 1e-3
