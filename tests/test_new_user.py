"""Issue 32: what a new user ran into, second round.  Each test failed before its fix; a refusal is one line
on stderr, exit status 2, no traceback, and no stored drop lost or changed."""
from __future__ import annotations

import json
import math

import pandas as pd
import pytest

from solvers import Tolerance
from solvers.__main__ import main
from solvers.ensemble import Store, make_specs, run_drop, run_ensemble

class InProcess:
    def run(self, specs, on_done):
        for s in specs:
            on_done(run_drop(s))


RNG_SEED = 20261217
SMALL = ["--n-particles", "30", "--t-max", "12", "--seeds", "1", "--workers", "1", "--no-progress",
         "--snapshot-seeds", "0"]


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    """Three tiny finished drops (N = 40, T_k = 20), computed once for the module."""
    root = tmp_path_factory.mktemp("store")
    specs = make_specs(40, [math.inf], 3, "ode113", Tolerance(1e-3, 1e-6), 20.0, snapshot_dt=4.0, snapshot_seeds=0)
    run_ensemble(specs, Store(root), InProcess(), progress=False)
    return root, specs


def _copy(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


def refused(capsys, argv, *words, after_notes=False):
    """main(argv) refuses in one line with exit status 2, naming every word (after_notes: the run's own
    notes may come first, the refusal is then its last line)."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    if after_notes:
        assert all(not e.startswith("Traceback") for e in err)
        err = err[-1:]
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    for w in words:
        assert w in err[0], (w, err[0])
    return err[0]


# 3. mistyped record fields go to corrupt/, never block the report
@pytest.mark.parametrize("field, value", [("variants", "oops"), ("detector_link", "2.5"), ("time", float("nan")),
                                          ("variants", {"gap_0": {"broke": True, "time": None, "length": 3.0}})])
def test_a_mistyped_field_is_quarantined_and_the_report_still_writes(small_store, tmp_path, capsys, field, value):
    root = _copy(small_store[0], tmp_path / "s")
    key = small_store[1][1].key
    path = Store(root).path(key)
    rec = json.loads(path.read_text())
    rec["broke"], rec[field] = True, value
    if field != "time":
        rec["time"], rec["length"] = rec.get("time") or 10.0, rec.get("length") or 1.0
    path.write_text(json.dumps(rec))
    assert main(["report", "--out", str(root)]) == 0
    err = capsys.readouterr().err
    assert "moved to" in err and "1 record(s)" in err
    assert (root / "corrupt" / path.name).exists()


# 4. a record from a newer version is refused, not quarantined and recomputed
def test_a_record_from_a_newer_version_is_refused_and_left_in_place(small_store, tmp_path, capsys):
    root = _copy(small_store[0], tmp_path / "s")
    path = Store(root).path(small_store[1][0].key)
    rec = json.loads(path.read_text())
    rec["record_version"] = 99
    path.write_text(json.dumps(rec))
    refused(capsys, ["report", "--out", str(root)], "newer version")
    assert path.exists() and not (root / "corrupt").exists()


# 12. the store's settings are written once, before the first drop
def test_the_store_settings_are_fixed_by_the_first_run_before_any_drop(tmp_path, capsys):
    from solvers.ensemble.store_settings import SETTINGS_FILE, refuse_new_settings

    store = Store(tmp_path)
    a = make_specs(30, [math.inf], 1, t_max=10.0)
    b = make_specs(30, [math.inf], 1, t_max=12.0)
    refuse_new_settings(store, a)  # the first run's guard writes the settings, no drop yet
    assert (tmp_path / SETTINGS_FILE).exists() and not list(store.drops.glob("*.json"))
    with pytest.raises(ValueError, match="--t-max"):
        refuse_new_settings(store, b)
    refuse_new_settings(store, a)  # the same settings: fine


# 13. report rewrites drops.csv (asked for: the store is its records, the flat table a view on request)
def test_report_rewrites_drops_csv(small_store, tmp_path):
    root = _copy(small_store[0], tmp_path / "s")
    (root / "drops.csv").write_text("stale\n")
    assert main(["report", "--out", str(root), "--format", "csv"]) == 0
    assert (root / "drops.csv").read_text().startswith("key")


# 1. duplicate distances and sizes are run once, with a note
def test_duplicate_distances_are_run_once_with_a_note(capsys):
    from solvers.__main__ import _h_list

    assert _h_list("5,5") == [5.0]
    assert _h_list("inf,1e400") == [math.inf]
    assert "repeats" in capsys.readouterr().err


# 2, 6, 7, 8. sizes and numbers with no meaning are refused before any work
@pytest.mark.parametrize("extra, words", [
    (["--n-particles", "1180591620717411303424"], ["GiB per drop"]),
    (["--n-particles", "1000000000"], ["GiB per drop"]),
    (["--method", "abm4", "--dt", "1e-300", "--t-max", "1e300"], ["core-days", "--allow-large"]),
    (["--seeds", "1000000000000"], ["drops in one run"]),
    (["--rtol", "2"], ["rtol must lie in"]),
    (["--rtol", "1e-300"], ["rtol must lie in"]),
    (["--atol", "1e300"], ["atol must be below"]),
    (["--h-over-d", "1e308"], ["use inf"]),
    (["--method", "abm4", "--dt", "1e6", "--t-max", "10"], ["exceeds T_k"]),
])
def test_meaningless_or_absurd_settings_are_refused_in_one_line(tmp_path, capsys, extra, words):
    refused(capsys, ["tables", "--out", str(tmp_path / "s"), "--no-progress", *extra], *words)
    assert not (tmp_path / "s" / "drops").exists() or not list((tmp_path / "s" / "drops").iterdir())


def test_an_empty_out_is_refused(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    refused(capsys, ["tables", "--out", "", *SMALL], "--out")
    assert list(tmp_path.iterdir()) == []


# 5. the environment's faults are the user's to fix: exit 2, one line
def test_a_store_path_that_cannot_be_made_is_one_line(capsys, tmp_path):
    (tmp_path / "f").write_text("")
    refused(capsys, ["tables", "--out", str(tmp_path / "f" / "sub"), *SMALL])
    refused(capsys, ["tables", "--out", str(tmp_path / ("x" * 300)), *SMALL])
    store = tmp_path / "d"
    store.mkdir()
    (store / "drops").write_text("")
    refused(capsys, ["tables", "--out", str(store), *SMALL])


# 9. pictures' options are checked
@pytest.mark.parametrize("extra, words", [(["--name", "../../escape.png"], ["plain file name"]),
                                          (["--name", ""], ["plain file name"]),
                                          (["--name", "nosuchdir/x.png"], ["plain file name"]),
                                          (["--name", "foo.xyz"], [".png"]),
                                          (["--fragments", "0"], ["--fragments"]),
                                          (["--fragments", "-3"], ["--fragments"]),
                                          (["--count", "1000000000"], ["--count"])])
def test_picture_options_are_checked(small_store, capsys, extra, words):
    refused(capsys, ["pictures", "--out", str(small_store[0]), *extra], *words)


# 10, 11, 17. studies: a missing base, an empty cell list, --workers beside --scheduler
def test_study_options_that_mean_nothing_are_refused(capsys, tmp_path):
    refused(capsys, ["large-n", "--base", str(tmp_path / "nonexistent"), "--root", str(tmp_path / "r")], "--base")
    refused(capsys, ["study", "--cells", "", "--root", str(tmp_path / "r")], "--cells")
    refused(capsys, ["ladder", "--rungs", ",", "--root", str(tmp_path / "r")], "--rungs")
    refused(capsys, ["tables", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2", "--out", str(tmp_path / "s")],
            "--workers")


# 16. the library's checks are SciPy's, or a one-line refusal
def test_library_inputs_are_checked_in_one_line():
    import numpy as np
    from scipy.integrate import solve_ivp

    from solvers import ODE113, integrate
    from solvers.validation import InputError

    f = lambda t, y: -y  # noqa: E731
    with pytest.raises(ValueError, match="rtol must be a scalar"):
        solve_ivp(f, (0, 1), [1.0, 2.0], method=ODE113, rtol=np.array([1e-3, 1e-3]))
    with pytest.raises(ValueError, match="atol must be a scalar or a vector of length 2"):
        solve_ivp(f, (0, 1), [1.0, 2.0], method=ODE113, atol=np.array([1e-6, 1e-6, 1e-6]))
    assert solve_ivp(f, (0, 1), [1.0, 2.0], method=ODE113, atol=np.array([1e-6, 1e-7])).status == 0
    with pytest.raises(InputError, match="y0 must be"):
        integrate(f, "abc", (0, 1))
    with pytest.raises(InputError, match="snapshot_seeds"):
        make_specs(700, [1.0], 2, snapshot_seeds="a")
    with pytest.raises(InputError, match="at least one h/D"):
        make_specs(700, [], 2)


def test_the_closest_pair_is_found_without_a_dense_matrix():
    import numpy as np

    from solvers.rhs import DropRHS

    p = np.random.default_rng(RNG_SEED).normal(size=(60, 3)) + [0, 0, 5]
    p[41] = p[12] + [2e-4, 0, 0]
    assert DropRHS(60, True).diagnose(p.ravel()) == (12, "particles 12 and 41 are 0.0002 D apart")


def test_dask_tasks_run_on_one_numba_thread(monkeypatch):
    import numba

    from solvers.ensemble import executors

    seen = []
    monkeypatch.setattr(executors, "run_drop", lambda spec: seen.append(numba.get_num_threads()) or spec)
    before = numba.get_num_threads()
    try:
        assert executors.run_drop_on_dask("spec") == "spec"
    finally:
        numba.set_num_threads(before)
    assert seen == [executors.DASK_NUMBA_THREADS]


def test_the_device_check_script_uses_a_python_that_exists():
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "bench" / "device_check.sh").read_text()
    assert "timeout 470 python " not in text and '"$PY" bench/device_check.py' in text


# 14. SIGUSR1 drains a Dask run as it drains a local one; a drained run has its own exit status
@pytest.mark.slow
def test_the_drain_signal_drains_a_dask_run(tmp_path):
    import os
    import signal

    distributed = pytest.importorskip("distributed")
    from solvers.ensemble import DaskExecutor

    specs = make_specs(30, [math.inf], 6, t_max=6.0, snapshot_seeds=0)
    store = Store(tmp_path)
    sent = []

    def on_first(rec):
        if not sent:
            sent.append(os.kill(os.getpid(), signal.SIGUSR1))

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        ex = DaskExecutor(cluster.scheduler_address)
        counts = run_ensemble(specs, store, _Tap(ex, on_first), progress=False)
    assert sent and counts["ran"] >= 1 and counts["left"] >= 1
    assert counts["ran"] + counts["left"] == len(specs)  # nothing lost: the rest resumes
    from solvers.__main__ import DRAINED, _status

    assert _status(counts) == DRAINED and _status({**counts, "left": 0}) == 0


class _Tap:
    """An executor that calls `tap` on each finished drop before passing it on."""

    def __init__(self, inner, tap):
        self.inner, self.tap = inner, tap

    def run(self, specs, on_done):
        self.inner.run(specs, lambda rec: (self.tap(rec), on_done(rec)))


def test_a_scheduler_that_is_not_there_is_one_line(capsys, tmp_path):
    args = ["--n-particles", "30", "--t-max", "12", "--seeds", "1", "--no-progress", "--out", str(tmp_path / "s")]
    refused(capsys, ["tables", "--scheduler", "not a url", *args], "--scheduler", "cannot connect", after_notes=True)


# 5. a full disk: exit 2 in one line, and no partial file, temporary file or claim left behind
def test_a_full_disk_leaves_no_partial_file_and_no_claim(tmp_path, capsys, monkeypatch):
    import errno

    from solvers.ensemble import store as store_module

    real, calls = store_module.json.dump, []

    def full(*a, **k):  # the store's settings fit; the first record does not
        calls.append(1)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(*a, **k)

    monkeypatch.setattr(store_module.json, "dump", full)
    out = tmp_path / "s"
    refused(capsys, ["tables", "--out", str(out), "--h-over-d", "inf", *SMALL], "No space left on device",
            after_notes=True)
    drops = out / "drops"
    assert len(calls) == 2  # the record's write is what failed
    assert [p.name for p in drops.iterdir()] == [], list(drops.iterdir())  # no record, tmp or claim
    assert sorted(p.name for p in out.iterdir()) == ["drops", "settings.json"]


# what users expect: a loader, status, a summary that says what it is
def test_load_store_gives_one_row_per_drop_with_lists_and_variant_columns(small_store, tmp_path):
    import solvers

    root = _copy(small_store[0], tmp_path / "s")
    df = solvers.load_store(root)
    assert len(df) == 3 and set(df["seed"]) == {0, 1, 2}
    assert all(isinstance(v, list) and all(len(p) == 2 for p in v) for v in df["z_path"])
    assert main(["report", "--out", str(root), "--format", "parquet"]) == 0
    flat = pd.read_parquet(root / "drops.parquet")  # the flat table on request: the same rows
    assert flat["key"].tolist() == df["key"].tolist() and len(flat.columns) == len(df.columns)
    with pytest.raises(ValueError, match="not a results store"):
        solvers.load_store(tmp_path / "nowhere")


def test_status_counts_a_store_without_changing_it(small_store, capsys):
    root = small_store[0]
    before = sorted(p.name for p in (root / "drops").iterdir())
    assert main(["status", str(root)]) == 0
    out = capsys.readouterr().out
    assert "3 drops finished" in out and "h/D inf: 3 drops" in out and "n_particles 40" in out
    assert sorted(p.name for p in (root / "drops").iterdir()) == before


def test_the_summary_says_what_it_is_and_marks_sigma_off_protocol(small_store, tmp_path):
    root = _copy(small_store[0], tmp_path / "s")
    assert main(["report", "--out", str(root)]) == 0
    text = (root / "summary.md").read_text()
    assert "**What this is:** N = 40, T_k = 20 tau, ode113" in text
    assert "Not the paper's protocol" in text and "length_diff_sigma\u2020" in text
    assert "1 distances" not in text and "3 to 3" not in text and "experiments at" not in text


# a movie: opt-in trajectory frames for chosen seeds, drawn by `movie` from the store
def test_chosen_seeds_keep_a_trajectory_and_movie_draws_it(tmp_path, capsys):
    import numpy as np
    from PIL import Image

    specs = make_specs(30, [1.0], 2, t_max=12.0, snapshot_seeds=0, trajectory_seeds=[1])
    assert [s.trajectory_every for s in specs] == [0, 2]
    assert [s.key for s in specs] == [s.key for s in make_specs(30, [1.0], 2, t_max=12.0)]  # not a setting
    store = Store(tmp_path)
    run_ensemble(specs, store, InProcess(), progress=False)
    rec = {r.seed: r for r in store.records()}
    assert rec[0].trajectory_file is None
    times, frames = store.trajectory(rec[1])
    assert np.allclose(times, [0, 4, 8, 12]) and frames.shape == (4, 30, 3)
    assert np.allclose(frames[0], specs[1].scene.initial_positions(), atol=1e-6)  # frame 0 is the start
    assert main(["movie", "--out", str(tmp_path), "--name", "m.gif", "--fps", "4"]) == 0
    with Image.open(tmp_path / "m.gif") as im:
        assert im.n_frames == 4
    refused(capsys, ["movie", "--out", str(tmp_path), "--seed", "0"], "trajectory")
    refused(capsys, ["movie", "--out", str(tmp_path), "--name", "m.xyz"], "--name")


def test_report_copes_with_a_store_of_error_records_only(tmp_path, capsys):
    from solvers.ensemble import DropRecord
    from solvers.ensemble.record import RERUN_REASON

    specs = make_specs(30, [math.inf, 1.0], 1, t_max=10.0, snapshot_seeds=0)
    store = Store(tmp_path)
    for s in specs:
        store.write(DropRecord(key=s.key, settings=s.settings(), code="x", status=-1, reason=RERUN_REASON,
                               message="MemoryError: cannot allocate"))
    refused(capsys, ["report", "--out", str(tmp_path)], "no finished drops", "error record", "MemoryError")


def test_a_cuda_run_sent_to_a_cluster_is_not_refused_for_this_machine_having_no_gpu(capsys, tmp_path):
    args = ["--n-particles", "30", "--t-max", "12", "--seeds", "1", "--no-progress", "--out", str(tmp_path / "s")]
    err = refused(capsys, ["tables", "--backend", "cuda", "--scheduler", "not a url", *args], "--scheduler",
                  after_notes=True)
    assert "GPU" not in err


def test_a_store_under_proc_or_a_non_store_is_one_line(capsys):
    refused(capsys, ["tables", "--out", "/proc/no/such/store", *SMALL], "/proc")
    refused(capsys, ["pictures", "--out", "/proc"], "not a results store")


@pytest.mark.slow  # three end-to-end tables runs (5 s): the full suite holds it
def test_a_wall_model_is_a_setting_per_distance_and_the_summary_names_it(tmp_path, capsys):
    args = ["--n-particles", "30", "--t-max", "10", "--seeds", "1", "--workers", "1", "--no-progress",
            "--snapshot-seeds", "0", "--out", str(tmp_path)]
    assert main(["tables", "--model", "drift", "--h-over-d", "inf,5", *args]) == 0  # free space has no model
    assert "wall model drift" in (tmp_path / "summary.md").read_text()
    refused(capsys, ["tables", "--model", "none", "--h-over-d", "5", *args], "h/D = 5 with model drift",
            after_notes=True)
    capsys.readouterr()
    assert main(["tables", "--model", "none", "--h-over-d", "inf", *args]) == 0  # the free-space drop is shared
