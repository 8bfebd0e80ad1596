"""Issue 39: what a new user ran into, third round.  Each test failed before its fix; a refusal is one line
on stderr, exit status 2, no traceback, and no stored drop lost or changed."""
from __future__ import annotations

from pathlib import Path

import pytest

from solvers.__main__ import main

ROOT = Path(__file__).resolve().parents[1]


def refused(capsys, argv, words):
    """main(argv) refuses in one line on stderr with exit status 2, naming `words`."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    return err[0]


# 7. the README's two commands run where only python3 exists, and CI runs the test command verbatim
def test_the_fresh_machine_commands_start_from_python3():
    readme = (ROOT / "README.md").read_text()
    fresh = [line for line in readme.splitlines() if ". .venv/bin/activate &&" in line]
    assert len(fresh) >= 2 and all(line.startswith("python3 -m venv .venv && ") for line in fresh), fresh
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert ci[-1] in fresh


# 9. an empty list of phases is refused, as --cells and --rungs are, and the help names every phase
def test_finite_size_refuses_an_empty_phase_list_and_its_help_names_every_phase(capsys, tmp_path):
    from solvers import finite_size

    refused(capsys, ["finite-size", "--phases", ",", "--root", str(tmp_path / "r")], "--phases")
    with pytest.raises(SystemExit):
        main(["finite-size", "--help"])
    out = " ".join(capsys.readouterr().out.split()).replace("_ N", "_N")  # argparse wraps long words
    assert all(c.name in out.replace(" ", "") for c in finite_size.STUDY.cells)
