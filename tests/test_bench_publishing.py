"""Benchmarks publish only whole runs, and the README speed block refuses a partial file (issue 15.13)."""
from __future__ import annotations

import json
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

BENCH = Path(__file__).resolve().parent.parent / "bench"
sys.path.insert(0, str(BENCH))

import common  # noqa: E402
import readme_speed  # noqa: E402


def config(args=(), **opts):
    base = {"keyword": "", "markexpr": "", "lf": False, "failedfirst": False, "deselect": None}
    base.update(opts)
    return SimpleNamespace(option=SimpleNamespace(**base), args=list(args))


@pytest.mark.parametrize("cfg, partial", [
    (config(["bench"]), False), (config(["bench/test_kernels.py"]), False),
    (config(["bench"], keyword="mixed"), True), (config(["bench"], markexpr="slow"), True),
    (config(["bench/test_kernels.py::test_kernel"]), True), (config(["bench"], lf=True), True)])
def test_partial_selections_are_recognised(cfg, partial):
    assert (common.partial_selection(cfg) is not None) == partial


def test_a_partial_run_does_not_overwrite_results(tmp_path, monkeypatch):
    monkeypatch.setattr(common, "PARTIAL", "-k 'mixed'")
    common.publish(tmp_path, "x", {"rows": []}, ["# x"], "cmd")
    assert not list(tmp_path.iterdir())
    monkeypatch.setattr(common, "PARTIAL", None)
    common.publish(tmp_path, "x", {"rows": []}, ["# x"], "cmd")
    assert (tmp_path / "x.json").exists() and (tmp_path / "x.md").exists()


def test_readme_speed_refuses_a_kernel_file_with_missing_rows(tmp_path, monkeypatch):
    rows = [{"impl": "ours", "scene": "wall", "n": 700, "seconds_min": 1e-3, "speedup_vs_pystokes": 5.0}]
    (tmp_path / "kernel_benchmark.json").write_text(json.dumps({
        "rows": rows, "provenance": {"machine": {"numba_threads": 2}, "command": "c", "git_commit": "x",
                                     "date_utc": "2026-12-13"}}))
    monkeypatch.setattr(readme_speed, "RESULTS", tmp_path)
    monkeypatch.setattr(readme_speed, "ROOT", tmp_path)
    with pytest.raises(SystemExit, match="lacks the N = 700 rows ours-mixed wall"):
        readme_speed.block()


@pytest.mark.parametrize("detector_s, word", [(0.5, "not met"), (0.04, "met")])
def test_readme_speed_states_the_detector_goal_from_the_worst_profiled_drop(tmp_path, monkeypatch, detector_s, word):
    profile = [{"preset": "paper", "scene": "free", "variants": True, "detector_s": detector_s, "total_s": 1.0},
               {"preset": "paper", "scene": "h2.5", "variants": True, "detector_s": detector_s / 2, "total_s": 1.0},
               {"preset": "fast", "scene": "free", "variants": False, "detector_s": 0.9, "total_s": 1.0}]
    (tmp_path / "detector_cost.json").write_text(json.dumps({
        "rows": [{"n": 700, "bank_s": 2e-3, "neighbours_s": 1e-3, "kernel_s": 6e-4}],
        "provenance": {"machine": {}, "command": "c", "git_commit": "x", "date_utc": "2026-12-18"}}))
    monkeypatch.setattr(readme_speed, "RESULTS", tmp_path)
    monkeypatch.setattr(readme_speed, "ROOT", tmp_path)
    (line,) = readme_speed._detector_goal_lines(profile)
    assert f"at most {100 * detector_s:.0f} % in the profile (`paper`, free), {word}." in line
    assert "the bank costs 2.00 ms, of which the neighbour search" in line and "is 1.00 ms" in line
