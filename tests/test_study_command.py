"""Issue 40.2: one study command, `study NAME ACTION`, for every study of the registry; the old spellings
still read as before, so the committed reports' commands keep working."""
from __future__ import annotations

import math
import shutil

import pytest

from solvers.__main__ import main
from solvers.cli_studies import ACTIONS, STUDIES, legacy_argv
from solvers.ensemble import Store, make_specs, run_drop, run_ensemble
from solvers import Tolerance
from solvers.ensemble.claims import owner_token


@pytest.mark.parametrize("argv, expected", [
    (["ladder", "--report-only", "--readme", "R.md"], ["study", "ladder", "report", "--readme", "R.md"]),
    (["finite-size", "--phases", "I_N700"], ["study", "finite-size", "run", "--phases", "I_N700"]),
    (["large-n", "--n", "1400", "--report-only"], ["study", "large-n", "report", "--n", "1400"]),
    (["study", "--report-only"], ["study", "work-precision", "report"]),
    (["study"], ["study", "work-precision", "run"]),
    (["study", "ladder", "status"], ["study", "ladder", "status"]),
    (["study", "--help"], ["study", "--help"]),
    (["tables", "--preset", "smoke"], ["tables", "--preset", "smoke"]),
])
def test_the_old_spellings_read_as_the_new_command(argv, expected):
    assert legacy_argv(argv) == expected


def test_every_study_takes_every_action(capsys):
    for name in STUDIES:
        for action in ACTIONS:
            with pytest.raises(SystemExit) as exc:
                main(["study", name, action, "--help"])
            assert exc.value.code == 0
    assert "finite-size" in capsys.readouterr().out


def test_a_study_name_or_action_not_in_the_registry_is_one_line(capsys):
    assert main(["study", "nothing", "run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "invalid choice: 'nothing'" in err[0] and "finite-size" in err[0]
    assert main(["study", "ladder", "rerun"]) == 2
    assert "invalid choice: 'rerun'" in capsys.readouterr().err


class InProcess:
    def run(self, specs, on_done):
        for s in specs:
            on_done(run_drop(s))


@pytest.mark.slow
def test_status_and_compact_of_a_studys_root(tmp_path, capsys):
    """The ladder's rung stores under a fresh root: status names each; compact folds each finished one and
    leaves the one in flight."""
    root = tmp_path / "ladder"
    ladder = STUDIES["ladder"]
    rungs = ladder.writable(ladder.cells, root)
    assert len(rungs) >= 2
    specs = make_specs(30, [math.inf], 1, "ode113", Tolerance(1e-3, 1e-6), 4.0, snapshot_seeds=0)
    for rung in rungs:
        run_ensemble(specs, Store(rung.path(root)), InProcess(), progress=False)
    busy = rungs[-1].path(root)
    (busy / "drops" / ".k.claim").write_text(owner_token())
    assert main(["study", "ladder", "status", "--root", str(root)]) == 0
    out = capsys.readouterr().out
    # these tiny drops are not the study's planned ones (N = 30): none of them counts toward the plan
    assert all(f"{r.name}: 0 of {len(r.specs())} planned drops; 1 drops finished" in out for r in rungs)
    assert "1 in flight" in out
    assert main(["study", "ladder", "compact", "--root", str(root)]) == 0
    captured = capsys.readouterr()
    assert f"{busy}: left as it is" in captured.err
    assert all(not (r.path(root) / "drops").exists() for r in rungs[:-1])
    shutil.rmtree(root)
    assert main(["study", "ladder", "compact", "--root", str(root)]) == 2  # nothing there to compact


@pytest.mark.slow  # every study's status reads every committed store's keys: about 10-20 s
def test_every_registered_study_offers_the_one_protocol():
    """Each study of the registry is a Study with its own report and cli module and the shared plan, frames,
    status and compact; its cells are the one Cell type, each store a distinct path."""
    from solvers.studies.base import Cell, Study

    for name, study in STUDIES.items():
        assert isinstance(study, Study) and study.name == name
        assert type(study).report is not Study.report and study.cli is not None
        assert all(isinstance(c, Cell) for c in study.cells)
        paths = [c.path(study.root) for c in study.cells]
        assert len(set(paths)) == len(paths), f"{name}: two cells share a store"
        lines = study.status(study.root).splitlines()
        assert len(lines) == 1 + len(study.cells) and all("planned drops" in line for line in lines[1:])


def test_a_cell_borrows_its_free_space_drops_and_plans_only_its_wall_ones():
    """The reciprocal cell's free-space drops are the paper setting's (the same keys), so its plan holds only
    its drops beside the wall, and its frame reads the free-space ones from the other store."""
    import math

    from solvers.studies import work_precision as wp

    cell = wp.BY_NAME["ode113_rtol1e-3_float64_reciprocal"]
    paper = wp.BY_NAME[wp.PAPER_CELL]
    own = cell.own_specs(seeds=3)
    assert own and all(s.scene.wall and s.settings()["sums"] == "reciprocal" for s in own)
    free = [s for s in cell.specs(seeds=3) if not s.scene.wall]
    assert {s.key for s in free} == {s.key for s in paper.specs(seeds=3) if not s.scene.wall}
    df = cell.frame(wp.ROOT, seeds=3)
    assert set(df.loc[df["h_over_d"] == math.inf, "key"]) == {s.key for s in free}


@pytest.mark.slow  # an end-to-end run: the full suite holds it, the not-slow loop stays under 2 min
def test_a_work_precision_report_of_some_cells_reads_the_reference_too(tmp_path, capsys):
    """--cells without the reference: the reference's store under --root is read for the comparison (a long
    run once ended in "the reference cell has no drops" after its last drop)."""
    import shutil as sh
    from pathlib import Path

    from solvers.studies import work_precision as wp

    root = tmp_path / "statistics"
    committed = Path(__file__).resolve().parent.parent / wp.ROOT
    for name in (wp.REFERENCE, wp.PAPER_CELL):
        sh.copytree(committed / name, root / name)
    assert main(["study", "work-precision", "report", "--cells", wp.PAPER_CELL, "--root", str(root)]) == 0
    assert wp.PAPER_CELL in (root / "cells.csv").read_text()
