"""Exit codes, one-line messages and help (issue 15, items 8, 9 and 11)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from solvers.__main__ import build_parser, main


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_out_naming_a_file_is_bad_input(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert main(["tables", "--out", str(f), "--n-particles", "20", "--seeds", "1"]) == 2
    assert "is a file, not a directory" in one_line_error(capsys)


def test_report_readme_naming_a_missing_file_is_bad_input(tmp_path, capsys):
    (tmp_path / "drops").mkdir()
    assert main(["report", "--out", str(tmp_path), "--readme", str(tmp_path / "missing.md")]) == 2
    assert "--readme" in one_line_error(capsys)


def test_scheduler_without_the_dask_extra_names_the_extra(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_distributed(name, *a, **k):
        if name == "distributed" or name.startswith("distributed."):
            raise ModuleNotFoundError("No module named 'distributed'")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_distributed)
    rc = main(["tables", "--n-particles", "20", "--seeds", "1", "--t-max", "4", "--out", str(tmp_path / "r"),
               "--scheduler", "tcp://127.0.0.1:1", "--no-progress"])
    assert rc == 2
    assert ".[dask]" in capsys.readouterr().err


def test_an_internal_failure_exits_1_and_says_it_is_not_the_input(tmp_path, capsys, monkeypatch):
    import solvers.__main__ as cli

    def broken(*a, **k):
        raise KeyError("a defect")

    monkeypatch.setattr(cli, "write_report", broken)  # the report the command calls fails inside
    (tmp_path / "drops").mkdir()
    assert main(["report", "--out", str(tmp_path)]) == 1
    err = one_line_error(capsys)
    assert "internal failure, not your input" in err and "KeyError" in err


def test_a_scheduler_with_no_worker_says_so_and_keeps_waiting(capsys):
    from solvers.ensemble import DaskExecutor

    class Client:
        calls = []

        def wait_for_workers(self, n, timeout=None):
            self.calls.append(timeout)
            if timeout is not None:
                raise TimeoutError("no workers")

    ex = DaskExecutor("tcp://example:8786")
    client = Client()
    ex._wait_for_a_worker(client)
    assert client.calls == [DaskExecutor.NO_WORKER_NOTICE, None]  # told once, then waits without a limit
    err = capsys.readouterr().err
    assert "no worker has joined" in err and "dask worker tcp://example:8786" in err


def test_every_option_has_help_and_the_methods_are_listed():
    import argparse

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    todo = list(sub.choices.items())
    while todo:  # the study command's studies are parsers of their own: walk them too
        name, p = todo.pop()
        for action in p._actions:
            if action.dest != "help":
                assert action.help, f"{name} {action.option_strings} has no help"
            if isinstance(action, argparse._SubParsersAction):
                todo += [(f"{name} {k}", v) for k, v in action.choices.items()]
    text = sub.choices["tables"].format_help()
    for word in ("ode113", "vode-adams", "lsoda", "abm4", "dop853", "default: 700", "default: 0.001"):
        assert word in text, word


def test_the_console_script_names_itself():
    script = Path(sys.executable).parent / "suspension-drops"
    if not script.exists():
        pytest.skip("the console script is not installed (pip install -e .)")
    out = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.startswith("usage: suspension-drops")
    assert "rewrites them from a store" in out.stdout


def test_the_readme_loader_example_runs_as_printed():
    """Issue 32: the three lines that load the 300-drop reference and take T against h/D."""
    import re

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    (loader,) = [b for b in re.findall(r"```python\n(.*?)```", readme, flags=re.S) if "load_store" in b]
    scope: dict = {}
    exec(compile(loader, "README.md", "exec"), scope)
    T = scope["T"]
    assert len(T) == 12 and (T > 100).all() and T.index.max() == float("inf")


def test_the_readme_library_example_runs():
    """The library examples of the command-line page (solve_ivp, integrate with a control), executed as printed."""
    import re

    page = (Path(__file__).resolve().parent.parent / "docs" / "cli.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", page, flags=re.S)
    solve_ivp_example, integrate_example = [b for b in blocks if "load_store" not in b]
    scope: dict = {}
    exec(compile(solve_ivp_example, "docs/cli.md", "exec"), scope)
    assert scope["sol"].status == 0 and scope["positions"].shape == (700, 3)
    scope = {}
    exec(compile(integrate_example, "docs/cli.md", "exec"), scope)
    assert scope["res"].status == 0 and scope["res"].method == "abm4" and scope["res"].options == {"dt": 0.1}
