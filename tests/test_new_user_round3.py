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
    # CI runs the README's test command verbatim, then (issue 43) the example plugins; nothing before it runs tests
    runs = [line for line in ci if line in fresh]
    assert runs == [fresh[-1]] and not any("pytest" in line for line in ci[:ci.index(fresh[-1])])


# 9. an empty list of phases is refused, as --cells and --rungs are, and the help names every phase
def test_finite_size_refuses_an_empty_phase_list_and_its_help_names_every_phase(capsys, tmp_path):
    from solvers.studies import finite_size

    refused(capsys, ["finite-size", "--phases", ",", "--root", str(tmp_path / "r")], "--phases")
    with pytest.raises(SystemExit):
        main(["finite-size", "--help"])
    out = " ".join(capsys.readouterr().out.split()).replace("_ N", "_N")  # argparse wraps long words
    assert all(c.name in out.replace(" ", "") for c in finite_size.STUDY.cells)


# 1. a study reads its committed reference read-only, wherever it is run from, and writes only under --root
def test_a_study_never_plans_a_committed_store_and_refuses_a_missing_reference(capsys, tmp_path, monkeypatch):
    from solvers.studies import work_precision as study

    monkeypatch.chdir(tmp_path)
    shared = study.BY_NAME["ode113_rtol1e-3_mixed"]
    assert shared.path(tmp_path / "r") == ROOT / "results" / "ensemble_300"  # not the current directory's
    plan = study.STUDY.plan(seeds=1, root=tmp_path / "r")
    assert plan and all(str(path).startswith(str(tmp_path / "r")) for path, _ in plan)
    refused(capsys, ["study", "--seeds", "1", "--cells", shared.name, "--root", str(tmp_path / "r")],
            study.REFERENCE)
    assert not (tmp_path / "results").exists() and not (tmp_path / "r").exists()


# 8. a report reads its point-force references from the repository, not from the current directory
@pytest.mark.slow  # the whole finite-size report over the committed stores: about 10-20 s
def test_the_finite_size_report_does_not_depend_on_the_current_directory(tmp_path, monkeypatch, capsys):
    import shutil

    from solvers.studies import finite_size

    root = tmp_path / "fs"
    shutil.copytree(ROOT / "results" / "finite_size" / "I_N700", root / "I_N700")
    monkeypatch.chdir(tmp_path)
    assert finite_size.POINT_STORES[700] == ROOT / "results" / "ensemble_300"
    assert main(["finite-size", "--report-only", "--root", str(root)]) == 0
    assert "spheres I" in (root / "models.csv").read_text()


def test_a_ladder_report_over_no_drops_is_refused_not_announced(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "ladder.md").write_text("an older report")
    refused(capsys, ["ladder", "--report-only", "--root", str(tmp_path / "r")], "no model-ladder drops")


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    """Three tiny finished drops (N = 30, T_k = 12), computed once for the module; tests copy it."""
    import math

    from solvers import Tolerance
    from solvers.ensemble import Store, make_specs, run_drop, run_ensemble

    class InProcess:
        def run(self, specs, on_done):
            for s in specs:
                on_done(run_drop(s))

    root = tmp_path_factory.mktemp("tiny")
    specs = make_specs(30, [math.inf], 3, "ode113", Tolerance(1e-3, 1e-6), 12.0, snapshot_dt=4.0, snapshot_seeds=0)
    run_ensemble(specs, Store(root), InProcess(), progress=False)
    return root


def copy_of(store, tmp_path):
    import shutil

    return Path(shutil.copytree(store, tmp_path / "s"))


# 4. no tabular cache can answer for records that are gone: load_store reads the records themselves (and a
# compacted store's records.parquet, checked by count and checksum: tests/test_compact.py)
def test_load_store_does_not_return_a_deleted_drop(tiny_store, tmp_path):
    import solvers
    from solvers.ensemble import Store

    s = copy_of(tiny_store, tmp_path)
    Store(s).export("parquet")
    assert len(solvers.load_store(s)) == 3
    first = sorted((s / "drops").glob("*.json"))[0]
    first.unlink()  # the README's retry step
    (s / "drops.parquet").touch()  # even with the flat table newer than every record
    assert len(solvers.load_store(s)) == 2


# 5. a claim must prove its owner: a live pid alone (reused after kill -9, or a copied store) does not
def test_a_claim_holding_only_a_live_pid_is_stale_and_status_says_how_to_clear_it(tiny_store, tmp_path, capsys):
    import os

    from solvers.ensemble import Store
    from solvers.ensemble.claims import owner_token
    from solvers.ensemble.status import store_status

    s = copy_of(tiny_store, tmp_path)
    first = sorted((s / "drops").glob("*.json"))[0]
    key = first.stem
    first.unlink()
    (s / "drops" / f".{key}.claim").write_text("1")  # pid 1 is alive, and is not the owner
    text = store_status(s)
    assert "0 in flight" in text and "1 stale claim" in text and ".*.claim" in text
    assert Store(s).claim(key)  # taken over
    assert (s / "drops" / f".{key}.claim").read_text() == owner_token()
    (s / "drops" / f".{key}.claim").write_text(f"{os.getppid()} 1 another-boot")  # right pid, wrong process
    assert Store(s).claim(key)


# 12. status names an unreadable record, and forgets a set-aside one once it is recomputed
def test_status_names_an_unreadable_record_and_a_recomputed_one(tiny_store, tmp_path):
    from solvers.ensemble.status import store_status

    s = copy_of(tiny_store, tmp_path)
    rec = sorted((s / "drops").glob("*.json"))[0]
    good = rec.read_text()
    rec.write_text(good[: len(good) // 2])
    text = store_status(s)
    assert "2 drops finished" in text and f"unreadable: {rec.name}" in text
    (s / "corrupt").mkdir()
    (s / "corrupt" / rec.name).write_text(good[: len(good) // 2])
    rec.write_text(good)  # recomputed
    text = store_status(s)
    assert "3 drops finished" in text and "run the same command again" not in text and "recomputed since" in text


# 6. report refuses a directory that is not a store before writing anything into it; 16. the store is
# positional in every command that reads one, --out kept as its alias
def test_report_refuses_a_non_store_and_every_reader_takes_the_store_positionally(tiny_store, tmp_path, capsys):
    plain = tmp_path / "plain"
    plain.mkdir()
    refused(capsys, ["report", "--out", str(plain)], "not a results store")
    assert list(plain.iterdir()) == []
    s = copy_of(tiny_store, tmp_path)
    assert main(["status", str(s)]) == 0 and main(["status", "--out", str(s)]) == 0
    assert main(["report", str(s)]) == 0 and (s / "summary.md").exists()
    refused(capsys, ["report", str(s), "--out", str(plain)], "two stores given")
    refused(capsys, ["pictures"], "give the results store directory")


# 2. a finite-size store is not reported as the paper's model: its size and start head the summary and mark
# the sigma columns
@pytest.mark.slow  # an end-to-end report over a whole committed store (5 s): the full suite holds it
def test_a_finite_size_store_is_named_and_marked_off_protocol(tmp_path, capsys):
    import json
    import shutil

    root = tmp_path / "fsI"
    shutil.copytree(ROOT / "results" / "finite_size" / "I_N700_hard", root)
    assert main(["report", str(root)]) == 0
    summary = (root / "summary.md").read_text()
    head = summary.split("\n\n")[1]
    assert "spheres of size rule I" in head and "hard start" in head
    assert "Not the paper's protocol" in summary and "size I (paper point)" in summary and "\u2020" in summary
    assert "exclusion" in (root / "tables.md").read_text().split("## Table III")[0]
    report = json.loads((root / "report.json").read_text())
    assert any(d.startswith("size I") for d in report["not_the_papers_protocol"])
    assert report["settings"]["sums"] == "ordered"  # spheres have one wall sum


# 3. one store, one wall model: a second rung at another distance is refused, --model auto's map is not
def test_a_store_refuses_a_second_wall_model_at_another_distance(capsys, tmp_path):
    from solvers.ensemble.store_settings import wall_model_conflict
    from solvers.ladder import auto_model

    args = ["--n-particles", "20", "--t-max", "4", "--seeds", "1", "--workers", "1", "--no-progress",
            "--snapshot-seeds", "0", "--out", str(tmp_path)]
    assert main(["tables", "--h-over-d", "inf,2", *args]) == 0
    capsys.readouterr()
    refused(capsys, ["tables", "--h-over-d", "4", "--model", "none", *args], "one wall model")
    assert wall_model_conflict({2.0: "blake"}, {float("inf"): "none"}) is None  # free space holds any model
    hs = [1.0, 5.0, 30.0, 100.0]
    assert wall_model_conflict({h: auto_model(h) for h in hs}) is None


# 13. spheres start with every centre at least a from the wall
def test_spheres_refuse_a_distance_that_puts_a_centre_within_a_of_the_wall(capsys, tmp_path):
    from solvers.ensemble import make_specs
    from solvers.mobility import radius_for

    a = radius_for("I", 100)
    refused(capsys, ["tables", "--size", "I", "--n-particles", "100", "--h-over-d", "0.51", "--seeds", "1",
                     "--t-max", "4", "--no-progress", "--out", str(tmp_path / "s")], "0.5 + a/D")
    assert make_specs(100, [0.5 + 1.01 * a], 1, size="I")  # just outside: accepted
    assert make_specs(100, [0.51], 1)  # point forces keep h/D > 0.5


# 10. large-n and study go through the same up-front limits as tables; 16. which print no repr
def test_every_command_that_runs_drops_refuses_an_absurd_size_up_front(capsys, tmp_path):
    err = refused(capsys, ["large-n", "--n", "1000000", "--seeds", "1", "--root",
                           str(tmp_path / "x"), "--no-progress"], "core-days")
    assert "Tolerance(" not in err and "rtol 0.001, atol 1e-06" in err
    refused(capsys, ["study", "--n-particles", "1000000", "--seeds", "1", "--root", str(tmp_path / "y"),
                     "--no-progress"], "core-days")
    assert not list((tmp_path / "x").rglob("*.json")) and not list((tmp_path / "y").rglob("*.json"))


# 11. movie: the message names the seeds that did keep a trajectory; --key with --seed is refused; a
# trajectory seed outside the run is refused; tables says when a trajectory seed is already stored without one
@pytest.mark.slow  # an end-to-end run: the full suite holds it, the not-slow loop stays under 2 min
def test_movie_and_trajectory_seeds_say_what_they_do(capsys, tmp_path):
    from solvers.ensemble import make_specs
    from solvers.validation import InputError

    args = ["--n-particles", "30", "--t-max", "8", "--h-over-d", "1", "--seeds", "2", "--workers", "1",
            "--no-progress", "--snapshot-seeds", "0", "--out", str(tmp_path)]
    assert main(["tables", *args, "--trajectory-seeds", "0"]) == 0
    capsys.readouterr()
    err = refused(capsys, ["movie", str(tmp_path), "--seed", "1"], "no drop of seed 1 kept a trajectory")
    assert "seeds 0 did" in err and "new --out" in err
    key = next(p.stem for p in (tmp_path / "drops").glob("*seed0*.json"))
    refused(capsys, ["movie", str(tmp_path), "--key", key, "--seed", "1"], "--key names one drop")
    assert main(["tables", *args, "--trajectory-seeds", "1"]) == 0
    assert "already in the store and are not rerun" in capsys.readouterr().err
    with pytest.raises(InputError, match="--trajectory-seeds 5"):
        make_specs(30, [1.0], 2, trajectory_seeds=[5])


# 14. the Python API names the argument it refuses
@pytest.mark.parametrize("call, words", [
    (lambda m: m.make_kernel(0), "n must be a positive integer"),
    (lambda m: m.make_kernel(-3), "n must be a positive integer"),
    (lambda m: m.make_kernel(2.7), "n must be a positive integer"),
    (lambda m: m.make_kernel(10, scale=float("nan")), "scale must be a finite non-zero number"),
])
def test_make_kernel_refuses_what_is_not_a_particle_count_or_a_scale(call, words):
    from solvers import mobility
    from solvers.validation import InputError

    with pytest.raises((InputError, TypeError), match=words):
        call(mobility)


def test_an_int_out_array_and_loose_unknowns_are_refused_and_t_is_documented():
    import numpy as np

    from solvers import integrate
    from solvers.integrators.base import Result
    from solvers.kernels import VelocityKernel
    from solvers.mobility import make_kernel
    from solvers.validation import InputError

    with pytest.raises((InputError, TypeError), match="n must be"):
        VelocityKernel(0, True)
    k = make_kernel(4)
    pos = np.random.default_rng(0).uniform(-0.5, 0.5, (4, 3))
    with pytest.raises(InputError, match="float64"):
        k(pos, np.zeros(12, dtype=int))
    rhs = lambda t, y: -y  # noqa: E731
    with pytest.raises(TypeError, match="unknown option.*foo"):
        integrate(rhs, [1.0], (0, 1), foo=1)
    with pytest.raises(InputError, match="t_eval must hold finite"):
        integrate(rhs, [1.0], (0, 1), t_eval=[float("nan")])
    r = integrate(rhs, [1.0], (0, 1))
    assert r.t.size == 0 and "empty without t_eval" in Result.__doc__


# 15. one line: a closed pipe is quiet, a warning is one note without a source path, a failure says how to
# resume, and no verdict prints nan
def test_a_closed_pipe_is_quiet(tiny_store):
    import subprocess
    import sys

    r = subprocess.run(f"{sys.executable} -m solvers status {tiny_store} | true", shell=True, cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.stderr == ""


def test_warnings_are_one_line_notes_and_a_failure_says_how_to_resume(tiny_store, tmp_path, capsys, monkeypatch):
    import warnings

    import solvers.__main__ as report  # the command's own binding of write_report

    s = copy_of(tiny_store, tmp_path)

    def warns(*a, **k):
        for _ in range(3):
            warnings.warn("an input array is constant", RuntimeWarning)
        return {"missing": []}

    monkeypatch.setattr(report, "write_report", warns)
    assert main(["report", str(s)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["python -m solvers: note: RuntimeWarning: an input array is constant"]

    def breaks(*a, **k):
        raise KeyError("a defect")

    monkeypatch.setattr(report, "write_report", breaks)
    assert main(["report", str(s)]) == 1
    assert "run the same command again to resume" in capsys.readouterr().err


def test_a_missing_statistic_is_said_in_words():
    from solvers.report.markdown import km_interval, num

    assert num(float("nan"), "+.2f") == "too few drops" and num(1.234, "+.2f") == "+1.23"
    assert km_interval(508.0, 442.0, float("nan")) == "508 [442, unbounded]"
    assert "not reached" in km_interval(float("nan"), float("nan"), float("nan"))


# 16. wording: flags, not field names; --start, not an exclusion distance; a file in the way is a file;
# -inf reaches the option's own check; --workers above the cores is said
def test_messages_name_the_flags_a_user_typed(capsys, tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    refused(capsys, ["tables", "--rtol", "2", "--out", str(tmp_path / "o")], "--rtol must lie")
    refused(capsys, ["tables", "--out", str(f / "sub"), "--n-particles", "20"], "is a file")
    refused(capsys, ["tables", "--h-over-d", "-inf", "--n-particles", "20", "--out", str(tmp_path / "o")],
            "-inf must be > 0.5")
    args = ["--n-particles", "20", "--seeds", "1", "--t-max", "4", "--h-over-d", "inf", "--no-progress",
            "--snapshot-seeds", "0", "--out", str(tmp_path / "s")]
    assert main(["tables", *args, "--workers", "1000"]) == 0
    assert "--workers 1000 is more than" in capsys.readouterr().err
    err = refused(capsys, ["tables", *args, "--start", "hard-I"], "--start (uniform in the store, hard")
    assert "exclusion" not in err and "--root for a study" in err


# 15. with neither the package nor HOME writable, Numba caches under the temporary directory, not a traceback
def test_numba_caches_in_tmp_when_its_own_places_are_read_only():
    from solvers._jit import cache_dir_fallback

    assert cache_dir_fallback(False, False, {}, "/tmp").startswith("/tmp/suspension-drops-numba-")
    assert cache_dir_fallback(True, False, {}, "/tmp") is None
    assert cache_dir_fallback(False, True, {}, "/tmp") is None
    assert cache_dir_fallback(False, False, {"NUMBA_CACHE_DIR": "/x"}, "/tmp") is None  # the user's wins


def test_a_run_whose_drops_folder_vanishes_remakes_it_at_the_next_claim(tmp_path):
    import shutil

    from solvers.ensemble import Store

    store = Store(tmp_path / "s")
    store.drops.mkdir(parents=True)
    shutil.rmtree(store.drops)
    assert store.claim("k") and (store.drops / ".k.claim").exists()
