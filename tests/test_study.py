"""The statistical work-precision study's command at toy size: run, resume, report (issue 12)."""
from __future__ import annotations

import pytest

from solvers.studies import work_precision as wp
from solvers.studies.work_precision import report as study
from solvers.studies.work_precision import figures as work_precision_figures
from solvers.__main__ import main

CELLS = "ode113_rtol1e-5_float64,ode113_rtol1e-2_mixed,abm4_dt0.2_mixed,ode113_rtol1e-3_float64"


@pytest.mark.slow
def test_the_study_runs_resumes_and_reports(tmp_path, capsys):
    argv = ["study", "--root", str(tmp_path), "--cells", CELLS, "--seeds", "3", "--n-particles", "40",
            "--t-max", "60", "--workers", "1", "--no-progress"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert err.count("ran 6 drops") == 4  # 3 seeds x 2 h/D per cell
    assert main(argv) == 0
    assert capsys.readouterr().err.count("ran 0 drops (6 already") == 4  # resumed, nothing recomputed
    for name in ("cells.csv", "cells.md", "verdicts.csv", "cell_verdicts.csv", "statistical_work_precision.png",
                 "statistical_work_precision_detail.png"):
        assert (tmp_path / name).exists(), name
    assert main(argv[:5] + ["--seeds", "3", "--report-only"]) == 0


def test_the_registry_names_one_reference_and_shares_the_ensemble_store():
    assert study.REFERENCE == "ode113_rtol1e-5_float64"
    shared = [c for c in study.CELLS if c.store]
    assert [c.name for c in shared] == ["ode113_rtol1e-3_mixed"] and shared[0].store == "results/ensemble_300"
    assert len({c.name for c in study.CELLS}) == len(study.CELLS)


def test_an_unknown_cell_is_bad_input(capsys, tmp_path):
    assert main(["study", "--root", str(tmp_path), "--cells", "nope"]) == 2
    assert "unknown nope" in capsys.readouterr().err


def _row(cell, h, drops, nfev, shift=0.0):
    return {"cell": cell, "h_over_d": h, "drops": drops, "nfev_median": nfev, "length_shift_pct": shift,
            "length_shift_ci_pct": 5.0, "time_shift_pct": shift, "time_shift_ci_low_pct": shift - 5.0,
            "time_shift_ci_high_pct": shift + 5.0, "length_shift_p": 1e-6 if shift else 1.0,
            "time_shift_p": 1e-6 if shift else 1.0, "logrank_p": 0.5, "failed": 0, "failed_p": 1.0, "anderson_darling_L_p": 0.5,
            "min_detectable_length_pct": 6.5, "min_detectable_time_pct": 11.0, "family_detectable_length_pct": 9.1,
            "family_detectable_time_pct": 16.0, "cpu_seconds_median": nfev / 400,
            "cpu_seconds_drops": drops, "wall_seconds_median": nfev / 350}


def test_only_complete_cells_get_a_verdict():
    import math

    import pandas as pd

    rows = []
    for h in ("inf", "1"):
        rows += [_row(study.REFERENCE, h, 300, 10000), _row("ode113_rtol1e-3_float64", h, 300, 4000),
                 _row("ode113_rtol1e-4_mixed", h, 300, 5000),
                 _row("ode113_rtol1e-2_mixed", h, 2, 3000),  # cheapest, but only two drops: no verdict
                 _row("vode-adams_rtol1e-3_mixed", h, 300, 1500, shift=20.0),  # complete and shifted
                 _row("vode-adams_rtol1e-2_mixed", h, 300, 1000, shift=20.0)]
    ver = study.verdicts(pd.DataFrame(rows), seeds=300).set_index("method")
    assert ver.loc["ode113", "cheapest_not_distinguished"] == "ode113_rtol1e-3_float64 (cheaper cells still filling)"
    assert ver.loc["ode113", "cells_complete"] == 2 and ver.loc["ode113", "cost_vs_paper_setting"] == 1.0
    assert ver.loc["ode113", "cpu_vs_paper_setting"] == 1.0
    calm = pd.DataFrame(rows).replace({"length_shift_p": {1e-6: 1.0}, "time_shift_p": {1e-6: 1.0}})
    costs = study.verdicts(calm, seeds=300).set_index("method").loc["vode-adams"]
    assert costs["cheapest_not_distinguished"] == "vode-adams_rtol1e-2_mixed"
    assert costs["cost_vs_paper_setting"] == 1000 / 4000 and costs["cpu_vs_paper_setting"] == 1000 / 4000
    words = study.verdict_sentences(ver.reset_index(), study.cell_verdicts(pd.DataFrame(rows), seeds=300))
    assert "- ode113: the cheapest setting not distinguished from the reference (no test of its family rejects) is " \
           "rtol 0.001 (float64), at 1× the paper setting's velocity evaluations and 1× its CPU time (cheaper cells " \
           "still filling); none is shown equivalent within the margins" in words  # these rows carry no intervals
    assert "- vode-adams: every setting is distinguished from the reference." in words
    assert "- vode-adams_rtol1e-2_mixed is distinguishable: length_shift_p at h/D inf, p 1e-06" in words
    assert ver.loc["vode-adams", "cheapest_not_distinguished"] == "none"
    per_cell = study.cell_verdicts(pd.DataFrame(rows), seeds=300).set_index("cell")
    assert study.REFERENCE not in per_cell.index
    assert per_cell.loc["vode-adams_rtol1e-2_mixed", "verdict"] == study.DIFFERENT
    assert per_cell.loc["vode-adams_rtol1e-2_mixed", "closest_test"] == "length_shift_p at h/D inf"
    assert math.isclose(per_cell.loc["vode-adams_rtol1e-2_mixed", "family_adjusted_p"], 1e-5)  # ten tests measured
    assert per_cell.loc["ode113_rtol1e-4_mixed", "verdict"] == study.SAME
    assert per_cell.loc["ode113_rtol1e-2_mixed", "verdict"] == study.NOT_JUDGED + "cell still filling"
    table = pd.DataFrame(rows)
    table.loc[table["cell"] == study.REFERENCE, "drops"] = 100  # the reference still filling: nothing is judged
    ver = study.verdicts(table, seeds=300)
    assert (ver["cheapest_not_distinguished"] == "not yet: cells still filling").all()
    assert (study.cell_verdicts(table, seeds=300)["verdict"] == study.NOT_JUDGED + "reference still filling").all()
    assert study.verdict_sentences(ver, study.cell_verdicts(table, seeds=300)) == ""  # nothing judged, nothing said
    block = study.readme_block(table, ver, 300)
    assert "Complete cells: ode113_rtol1e-3_float64" in block and study.REFERENCE + ": 200 of 600" in block
    assert "| vode-adams_rtol1e-2_mixed | 600 | length_shift_p at h/D inf | 1e-06 | 1e-05 | not judged" in block


def test_the_plan_interleaves_the_cells_by_rounds_of_seeds_and_fills_the_fixed_step_cells_last(tmp_path):
    cells = [study.BY_NAME[n] for n in CELLS.split(",")]
    seeds = wp.STUDY_ROUND + 3  # a full round and a short one
    plan = [(str(r), s) for r, s in wp.STUDY.plan(cells, seeds, tmp_path, n_particles=40, t_max=60.0)]
    per_cell = {str(c.path(tmp_path)): c.specs(seeds, n_particles=40, t_max=60.0) for c in cells}
    assert sorted((r, s.key) for r, s in plan) == sorted((r, s.key) for r, ss in per_cell.items() for s in ss)
    fixed = [c.fixed_step for c in cells]
    assert fixed == [False, False, True, False]  # abm4 sits between adaptive cells in the list given
    stage = [str(study.BY_NAME["abm4_dt0.2_mixed"].path(tmp_path)) == r for r, _ in plan]
    assert stage == sorted(stage)  # every adaptive drop before any fixed-step one
    adaptive = [(r, s) for (r, s), late in zip(plan, stage) if not late]
    rounds = [s.scene.seed // wp.STUDY_ROUND for _, s in adaptive]
    assert rounds == sorted(rounds)  # no drop of round 2 before every drop of round 1
    first_round = [r for (r, s), k in zip(adaptive, rounds) if k == 0]
    order = list(dict.fromkeys(first_round))
    assert order == [str(c.path(tmp_path)) for c in cells if not c.fixed_step]  # the reference first, then registry order
    assert len(first_round) == 3 * wp.STUDY_ROUND * len(study.STUDY_H)


def test_the_trajectory_contrast_reads_the_study_methods_and_is_skipped_without_the_sweep(tmp_path):
    import json

    rows = [{"method": m, "scene": "free", "level": 1e-3, "status": s, "nfev": 500, "error_10": 1e-3, "error_50": 5.0}
            for m, s in (("ode113", 0), ("dop853", 0), ("abm4", -1))]
    path = tmp_path / "work_precision.json"
    path.write_text(json.dumps({"rows": rows}))
    assert list(work_precision_figures._trajectory_rows(path)["method"]) == ["ode113"]  # not the reference method, not a failure
    assert work_precision_figures._trajectory_rows(tmp_path / "absent.json").empty
    assert study.BY_NAME["abm4_dt0.2_mixed"].label == "dt 0.2" and study.BY_NAME[study.REFERENCE].label == "rtol 1e-05"


def test_what_is_left_is_costed_from_the_records_and_an_uncosted_row_is_not_guessed():
    import math

    import pandas as pd

    table = pd.DataFrame([_row(study.REFERENCE, "inf", 100, 8000), _row(study.REFERENCE, "1", 300, 6000),
                          _row("abm4_dt0.1_mixed", "inf", 40, 14000)])
    table["cpu_seconds_mean"] = [36.0, 50.0, math.nan]  # the abm4 row has no one-thread drop yet
    left = study.still_to_run(table, seeds=300)
    assert left == {"drops": 200 + 260, "worker_hours": 200 * 36.0 / 3600, "drops_uncosted": 260}
    assert "460 drops, about 2.0 worker-hours" in study._left_sentence(left)
    assert study._left_sentence(study.still_to_run(table.assign(drops=300), seeds=300)) == ""


def test_the_fast_preset_runs_the_cheapest_equivalent_cell_of_the_committed_verdict():
    """wp.FAST_CELL is written from the study's verdict, never before it: it must be what verdicts.csv and
    cells.csv say, and the fast preset must run exactly that cell's setting."""
    from pathlib import Path

    import pandas as pd

    from solvers.__main__ import _settings, build_parser

    root = Path(__file__).resolve().parent.parent / study.ROOT
    if (root / "verdicts.csv").exists():
        assert study.fastest_equivalent(pd.read_csv(root / "verdicts.csv"), pd.read_csv(root / "cells.csv")) == wp.FAST_CELL
    s = _settings(build_parser().parse_args(["tables", "--preset", "fast"]))
    cell = study.BY_NAME[wp.FAST_CELL]
    assert (s["method"], s["control"], s["precision"], s["sums"]) == (cell.method, cell.control, cell.precision,
                                                                      cell.sums)
    assert s["model"] == "auto" and s["sensitivity"] is False and s["t_max"] == 3920.0
    paper = _settings(build_parser().parse_args(["tables", "--preset", "paper"]))
    assert paper["precision"] == "float64" and paper["model"] == "blake" and paper["sensitivity"] is True
    assert paper["h_values"] == s["h_values"] and paper["seeds"] == s["seeds"]


def test_the_paper_preset_runs_the_papers_setting_in_the_sum_the_committed_verdict_shows_equivalent():
    """wp.PAPER_PRESET_CELL differs from the reference in the wall sum's rounding only, and is the preset's only while
    the committed verdict calls it equivalent; outside what that sum was judged for (another precision, spheres,
    another backend) the preset falls back to the ordered sum instead of refusing."""
    from pathlib import Path

    import pandas as pd

    from solvers.__main__ import _settings, build_parser

    cell, ref = study.BY_NAME[wp.PAPER_PRESET_CELL], study.BY_NAME[wp.PAPER_CELL]
    assert (cell.method, cell.control, cell.precision) == (ref.method, ref.control, ref.precision)
    assert (cell.sums, ref.sums) == ("reciprocal", "ordered")
    verdicts = Path(__file__).resolve().parent.parent / study.ROOT / "cell_verdicts.csv"
    if verdicts.exists():
        row = pd.read_csv(verdicts).set_index("cell").loc[wp.PAPER_PRESET_CELL]
        assert row["equivalence"] == "equivalent" and row["drops"] >= 600
    paper = _settings(build_parser().parse_args(["tables", "--preset", "paper"]))
    assert (paper["method"], paper["control"], paper["precision"], paper["sums"]) == (
        cell.method, cell.control, cell.precision, cell.sums)
    for extra in (["--precision", "mixed"], ["--size", "I"], ["--backend", "cuda"]):
        assert _settings(build_parser().parse_args(["tables", "--preset", "paper", *extra]))["sums"] == "ordered"
    assert _settings(build_parser().parse_args(["tables", "--preset", "paper", "--sums", "ordered"]))["sums"] == \
        "ordered"
    # the CUDA backend has a reciprocal sum of its own, not judged by a cell: a flag away, never the preset's
    assert _settings(build_parser().parse_args(["tables", "--preset", "paper", "--backend", "cuda", "--sums",
                                                "reciprocal"]))["sums"] == "reciprocal"
