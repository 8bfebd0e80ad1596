"""The finite-size study's plan and report (solvers/studies/finite_size/)."""
from __future__ import annotations

import math

import pytest

from solvers.studies import finite_size as study
from solvers.__main__ import main
from solvers.studies.finite_size import report
from solvers.studies.base import Study


def test_model_i_fills_before_model_ii_and_n_700_before_2800():
    plan = study.STUDY.plan()
    names = [p.name for p, _ in plan]
    order = list(dict.fromkeys(names))
    assert order == ["I_N700", "II_N700", "I_N2800", "II_N2800", "I_N700_hard", "point_N700_hard-I", "I_N2800_hard",
                     "point_N2800_hard-I"]
    solo = [n for n in names if n not in ("I_N2800_hard", "point_N2800_hard-I")]
    assert solo == sorted(solo, key=order.index) and names[:len(solo)] == solo  # each phase whole before the next
    last = names[len(solo):]  # but the last stage's two cells fill round by round, together
    assert last[: 4 * study.ROUND] == ["I_N2800_hard"] * (2 * study.ROUND) + ["point_N2800_hard-I"] * (2 * study.ROUND)
    first = [s for _, s in plan[: 2 * study.ROUND]]
    assert {s.scene.seed for s in first} == set(range(study.ROUND))  # a round covers both distances
    assert {s.scene.h_over_d for s in first} == set(study.H_VALUES)
    assert all(s.size == "I" and s.precision == "mixed" and s.method == "ode113" for s in first)
    assert sum(1 for n in names if n == "I_N700") == 2 * study.SEEDS[700]
    assert sum(1 for n in names if n == "I_N2800") == 2 * study.SEEDS[2800]


def test_the_pairing_stores_hold_the_seeds_the_phases_ask():
    assert study.POINT_STORES[700].name == "ensemble_300" and study.SEEDS[700] == 300
    assert study.SEEDS[2800] == 50


def test_an_unknown_phase_is_one_line(capsys, tmp_path):
    assert main(["finite-size", "--phases", "III_N700", "--root", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown III_N700" in err[0]


@pytest.mark.slow  # the balanced report reads the committed point-force stores: about 10-20 s
def test_an_empty_root_reports_that_it_holds_nothing(tmp_path):
    report.report(tmp_path, "test")
    assert "No finite-size drops" in (tmp_path / "README.md").read_text()


def test_the_direction_rule():
    assert report.direction(1.0, 0.2, +1.0) == report.TOWARD
    assert report.direction(-1.0, 0.2, +1.0) == report.AWAY
    assert report.direction(0.3, 0.2, +1.0) == report.NOT_DETECTABLY  # 0.3 < 1.96 * 0.2
    assert report.direction(math.nan, 0.2, +1.0) == report.NOT_DETECTABLY


def test_a_study_without_rounds_runs_each_cell_whole():
    from solvers.studies.large_n import SIZES

    plan = Study("x", study.ROOT, SIZES, round=None).plan(seeds=2)
    names = [p.name for p, _ in plan]
    assert names == ["N1400"] * 4 + ["N2800"] * 4 + ["N7100"] * 4
    with pytest.raises(ValueError, match="unknown N5"):
        Study("x", study.ROOT, SIZES).named(["N5"])


def test_a_hard_start_keeps_every_pair_at_least_2a_apart_and_is_in_the_key():
    import numpy as np
    from scipy.spatial.distance import pdist

    from solvers import Scene
    from solvers.ensemble import DropSpec, make_specs
    from solvers.mobility import FiniteSize, radius_for
    from solvers.scene import ball_points
    from solvers.validation import InputError

    a = radius_for("I", 700)
    p = ball_points(700, 3, exclusion=2 * a)
    assert pdist(p).min() >= 2 * a and np.linalg.norm(p, axis=1).max() <= 0.5
    assert np.array_equal(p, ball_points(700, 3, exclusion=2 * a))  # seeded: the same cloud again
    assert pdist(ball_points(700, 3)).min() < 2 * a  # the paper's uniform points overlap
    hard = make_specs(700, [1.77], 1, size="I", start="hard")[0]
    soft = make_specs(700, [1.77], 1, size="I")[0]
    assert hard.settings()["exclusion"] == 2 * a and "exclusion" not in soft.settings() and hard.key != soft.key
    assert DropSpec(Scene(700, 1.77, 0, exclusion=2 * a), model=FiniteSize.of_rule("I", 700)).key == hard.key
    with pytest.raises(InputError, match="needs spheres"):
        make_specs(700, [1.77], 1, start="hard")
    with pytest.raises(InputError, match="random sequential"):
        ball_points(100, 0, exclusion=0.3)
    assert study.SPHERE_PHASES[-1].name == "I_N700_hard"
    assert [p.name for p in study.BALANCED_PHASES] == ["point_N700_hard-I", "I_N2800_hard", "point_N2800_hard-I"]
    assert study.BALANCED_PHASES[0].stage > study.SPHERE_PHASES[-1].stage


def test_point_forces_start_from_exactly_the_spheres_hard_clouds():
    """issue 41's 2 x 2: start hard-I gives point forces model I's exclusion, hence the same clouds, so the
    point and sphere drops pair by seed; and the point drop is still a point drop (no size in its key)."""
    import numpy as np

    from solvers.ensemble import make_specs
    from solvers.mobility import radius_for
    from solvers.validation import InputError

    sphere = make_specs(700, [1.77], 2, size="I", start="hard")
    point = make_specs(700, [1.77], 2, start="hard-I")
    for s, p in zip(sphere, point):
        assert p.scene.exclusion == s.scene.exclusion == 2 * radius_for("I", 700)
        assert np.array_equal(p.scene.initial_positions(), s.scene.initial_positions())
        assert "size" not in p.settings() and p.key != s.key
    assert make_specs(700, [1.77], 1, start="hard-II")[0].scene.exclusion == 2 * radius_for("II", 700)
    with pytest.raises(InputError, match="--start must be one of"):
        make_specs(700, [1.77], 1, start="hard-III")
