"""`benchmark NAME` (solvers/benchmark.py): its refusals, and its verdict read the study's way from stores."""
from __future__ import annotations

import math

import pytest

from solvers import benchmark as bm
from solvers.__main__ import main
from solvers.integrators import Tolerance
from solvers.report.cells import compare_cells, equivalent
from solvers.studies.base import Cell


@pytest.mark.parametrize("argv, words", [
    (["benchmark", "abm4"], "a fixed-step method needs --dt"),
    (["benchmark", "nosuch"], "method must be one of"),
    (["benchmark", "cpu", "--rtol", "1e-3"], "--rtol and --dt are a method's"),
    (["benchmark", "ode113", "--rtol", "0,1e-3"], "--rtol must list positive numbers"),
])
def test_bad_input_is_one_line(argv, words, capsys, tmp_path):
    assert main(argv + ["--out", str(tmp_path / "b"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


@pytest.mark.slow  # it reads two committed stores and runs the study's tests on them (about 15 s)
def test_the_verdict_is_the_studys_comparison_with_the_committed_reference():
    """The paper setting in float64 (the study's committed cell, 30 seeds) read as a benchmark cell and as its own
    peer: its rows are compare_cells' against results/ensemble_300, its costs are 1 against itself, and the page
    says what 30 seeds cannot decide."""
    store = "results/statistics/ode113_rtol1e-3_float64"
    cell = Cell("paper_float64", (math.inf, 1.0), 30, method="ode113", control=Tolerance(), precision="float64",
                store=store)
    peer = Cell(bm.PEER, (math.inf, 1.0), 30, method="ode113", control=Tolerance(), precision="float64", store=store)
    table, rows = bm.verdicts([cell, peer], root=None)
    direct = compare_cells({bm.REFERENCE.name: bm.REFERENCE.frame(None), "paper_float64": cell.frame(None)},
                           bm.REFERENCE.name)
    mine = table[table["cell"] == "paper_float64"].reset_index(drop=True)
    assert list(mine["length_shift_pct"]) == list(direct[direct["cell"] == "paper_float64"]["length_shift_pct"])
    r = rows.set_index("cell").loc["paper_float64"]
    assert r["drops"] == 60 and r["nfev_vs_peer"] == 1.0
    assert r["equivalent"] == equivalent(mine)
    text = bm.page("paper_float64", table, rows, "cmd", "provenance", 30)
    assert "What this size cannot decide" in text and "| paper_float64 |" in text
