"""The statistical work-precision study's command at toy size: run, resume, report (issue 12)."""
from __future__ import annotations

from solvers import study
from solvers.__main__ import main

CELLS = "ode113_rtol1e-5_float64,ode113_rtol1e-2_mixed,abm4_dt0.2_mixed,ode113_rtol1e-3_float64"


def test_the_study_runs_resumes_and_reports(tmp_path, capsys):
    argv = ["study", "--root", str(tmp_path), "--cells", CELLS, "--seeds", "3", "--n-particles", "40",
            "--t-max", "60", "--workers", "1", "--no-progress"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert err.count("ran 6 drops") == 4  # 3 seeds x 2 h/D per cell
    assert main(argv) == 0
    assert capsys.readouterr().err.count("ran 0 drops (6 already") == 4  # resumed, nothing recomputed
    for name in ("cells.csv", "cells.md", "verdicts.csv", "statistical_work_precision.png"):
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
