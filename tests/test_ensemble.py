"""Ensemble runner, store and CLI: resume, executors, corrupt records, the smoke path end to end."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from processes import HAVE_PROC, descendants, wait_gone
from solvers.__main__ import main
from solvers import FixedStep, Tolerance
from solvers.ensemble import DropRecord, DropSpec, LocalExecutor, make_specs, run_drop, run_ensemble, run_plan
from solvers.scene import Scene, ball_points
from solvers.ensemble.record import VOLATILE_FIELDS
from solvers.ensemble.store import Store
from solvers.ensemble.record import UNRECORDED_ARITHMETIC
from solvers.provenance import arithmetic, cpu_model

# fields that depend on the machine's speed, not on the computation
TIMING = set(VOLATILE_FIELDS)
# how the stored positions are held: in memory as arrays, in the store as a file beside the record
SNAPSHOT_FIELDS = {"_snapshots", "snapshots_file", "snapshot_times"}


def small_specs(n_seeds=2, h=(math.inf, 1.0), t_max=60.0):
    return make_specs(60, list(h), n_seeds, "ode113", Tolerance(1e-3, 1e-6), t_max, snapshot_dt=4.0)


def comparable(rec):
    return {k: v for k, v in rec.to_json().items() if k not in TIMING | SNAPSHOT_FIELDS}


class InProcess:
    """Executor running drops in this process (fast, for store logic tests)."""

    def run(self, specs, on_done):
        for s in specs:
            on_done(run_drop(s))


def test_scene_same_configuration_at_every_height():
    a, b = Scene(50, math.inf, seed=4), Scene(50, 2.5, seed=4)
    base = ball_points(50, 4)
    assert np.array_equal(a.initial_positions(), base + a.centre)
    assert np.array_equal(b.initial_positions(), base + np.array([0.0, 0.0, 2.5]))
    assert not b.rhs().check_state(b.y0())
    assert np.all(np.linalg.norm(ball_points(500, 1), axis=1) <= 0.5)
    assert not np.array_equal(ball_points(10, 1), ball_points(10, 2))


@pytest.mark.parametrize("bad, match", [({"h_over_d": 0.5}, "h_over_d must be > 0.5"),
                                        ({"n_particles": 0}, "n_particles must be a positive integer"),
                                        ({"seed": -1}, "seed must be a non-negative integer"),
                                        ({"t_max": 0.0}, "t_max must be a positive finite number")])
def test_scene_rejects_bad_input(bad, match):
    with pytest.raises(ValueError, match=match):
        Scene(**bad)


def test_resume_neither_recomputes_nor_duplicates(tmp_path):
    specs = small_specs()
    store = Store(tmp_path)
    first = run_ensemble(specs, store, InProcess(), progress=False)
    assert first["ran"] == len(specs)
    before = {r.key: comparable(r) for r in store.records()}
    again = run_ensemble(specs, store, InProcess(), progress=False)
    assert again["ran"] == 0 and again["already"] == len(specs)
    store.path(specs[1].key).unlink()
    third = run_ensemble(specs, store, InProcess(), progress=False)
    assert third["ran"] == 1
    after = {r.key: comparable(r) for r in store.records()}
    assert after == before  # the re-run drop is bit-identical
    assert len(list(store.drops.glob("*.json"))) == len(specs)


def test_a_plan_over_two_stores_puts_each_drop_in_its_own_and_resumes(tmp_path):
    a = small_specs(n_seeds=1)
    b = make_specs(60, [math.inf], 1, "ode113", Tolerance(1e-2, 1e-5), 60.0, snapshot_dt=4.0)
    plan = [(tmp_path / "a", a[0]), (tmp_path / "b", b[0]), (tmp_path / "a", a[1])]
    counts = run_plan(plan, InProcess(), progress=False)
    assert counts[str(tmp_path / "a")]["ran"] == 2 and counts[str(tmp_path / "b")]["ran"] == 1
    assert {r.key for r in Store(tmp_path / "a").records()} == {s.key for s in a}
    assert {r.key for r in Store(tmp_path / "b").records()} == {b[0].key}
    again = run_plan(plan, InProcess(), progress=False)
    assert all(c["ran"] == 0 and c["left"] == 0 for c in again.values())
    assert again[str(tmp_path / "a")]["already"] == 2
    with pytest.raises(ValueError, match="settings"):  # a store refuses drops of another setting
        run_plan([(tmp_path / "a", b[0])], InProcess(), progress=False)


def test_a_record_carries_the_workers_cpu_time_and_cpu_and_an_older_one_reads_without_them(tmp_path):
    rec = run_drop(small_specs(n_seeds=1, h=(math.inf,))[0])
    assert rec.cpu_seconds > 0 and rec.wall_seconds > 0 and rec.threads >= 1
    assert rec.cpu == cpu_model() and rec.cpu  # CPU seconds compare only on one CPU model
    stored = rec.to_json()
    assert DropRecord.from_json(stored).cpu_seconds == rec.cpu_seconds and DropRecord.from_json(stored).cpu == rec.cpu
    assert DropRecord.from_json(stored).arithmetic == arithmetic()  # this process remakes it
    del stored["cpu_seconds"], stored["threads"], stored["cpu"], stored["target"]  # a store written before the fields
    assert DropRecord.from_json(stored).arithmetic == UNRECORDED_ARITHMETIC
    assert DropRecord.from_json(stored).cpu_seconds is None and "cpu_seconds" not in DropRecord.from_json(stored).to_json()


def test_corrupt_record_is_set_aside_and_rerun(tmp_path, capsys):
    specs = small_specs(n_seeds=1, h=(math.inf,))
    store = Store(tmp_path)
    run_ensemble(specs, store, InProcess(), progress=False)
    path = store.path(specs[0].key)
    path.write_text(path.read_text()[:40])  # truncated
    assert store.records() == []
    assert "unreadable" in capsys.readouterr().err
    assert (tmp_path / "corrupt" / path.name).exists()
    assert run_ensemble(specs, store, InProcess(), progress=False)["ran"] == 1


def test_local_processes_match_in_process(tmp_path):
    specs = small_specs(n_seeds=2, h=(1.0,))
    ref = {s.key: comparable(run_drop(s)) for s in specs}
    store = Store(tmp_path)
    run_ensemble(specs, store, LocalExecutor(workers=2), progress=False)
    assert {r.key: comparable(r) for r in store.records()} == ref


@pytest.mark.slow  # an end-to-end run: the full suite holds it, the not-slow loop stays under 2 min
@pytest.mark.skipif(not hasattr(signal, "SIGUSR1"), reason="no SIGUSR1 on this platform")
def test_drain_signal_finishes_the_drop_in_flight_and_starts_no_more(tmp_path):
    from solvers.ensemble.executors import DRAIN_SIGNAL

    specs = small_specs(n_seeds=2)  # four drops, one worker: drained after the first
    drained = {"sent": False}

    class DrainAfterFirst(Store):
        def write(self, rec):
            super().write(rec)
            if not drained["sent"]:
                drained["sent"] = True
                os.kill(os.getpid(), getattr(signal, DRAIN_SIGNAL))

    store = DrainAfterFirst(tmp_path)
    counts = run_ensemble(specs, store, LocalExecutor(workers=1), progress=False)
    assert counts["ran"] == 1 and counts["left"] == 3 and len(store.records()) == 1
    assert signal.getsignal(getattr(signal, DRAIN_SIGNAL)) is signal.SIG_DFL  # the handler is put back
    rest = run_ensemble(specs, Store(tmp_path), LocalExecutor(workers=1), progress=False)  # nothing held: resumes
    assert rest["already"] == 1 and rest["ran"] == 3 and rest["left"] == 0


@pytest.mark.slow  # an end-to-end run: the full suite holds it, the not-slow loop stays under 2 min
def test_dask_matches_local(tmp_path):
    distributed = pytest.importorskip("distributed")
    from solvers.ensemble import DaskExecutor

    specs = small_specs(n_seeds=2, h=(math.inf,))
    ref = {s.key: comparable(run_drop(s)) for s in specs}
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        store = Store(tmp_path)
        run_ensemble(specs, store, DaskExecutor(cluster.scheduler_address), progress=False)
    assert {r.key: comparable(r) for r in store.records()} == ref


def test_failed_drop_is_recorded_and_the_ensemble_goes_on(tmp_path, monkeypatch):
    specs = small_specs(n_seeds=2, h=(math.inf,))
    import solvers.ensemble.run as ens

    real = ens.integrate

    def flaky(rhs, y0, *a, **k):
        if abs(y0[0] - specs[0].scene.y0()[0]) < 1e-15:
            raise FloatingPointError("simulated failure")
        return real(rhs, y0, *a, **k)

    monkeypatch.setattr(ens, "integrate", flaky)
    store = Store(tmp_path)
    counts = run_ensemble(specs, store, InProcess(), progress=False)
    assert counts["ran"] == 2 and counts["failed"] == 1
    rec = json.loads(store.path(specs[0].key).read_text())
    assert rec["status"] == -1 and rec["reason"] == "error" and "simulated failure" in rec["message"]
    # issue 15.5: an "error" record (an exception, perhaps a bug since fixed) is run again on resume ...
    monkeypatch.setattr(ens, "integrate", real)
    again = run_ensemble(specs, store, InProcess(), progress=False)
    assert again["ran"] == 1 and again["already"] == 1
    assert json.loads(store.path(specs[0].key).read_text())["status"] >= 0
    # ... while the integrator's own failure statuses stay final
    rec = json.loads(store.path(specs[1].key).read_text())
    rec.update(status=-1, reason="wall_crossing")
    store.write(DropRecord.from_json(rec))
    assert run_ensemble(specs, store, InProcess(), progress=False)["ran"] == 0


@pytest.mark.slow
def test_cli_smoke_path_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["tables", "--preset", "smoke", "--n-particles", "60", "--h-over-d", "inf,1", "--seeds", "2",
               "--t-max", "80", "--out", str(out), "--workers", "1", "--no-progress"])
    assert rc == 0
    t3 = pd.read_csv(out / "table3.csv", dtype={"h_over_d": str})
    assert list(t3["h_over_d"].astype(str)) == ["inf", "1"]
    assert (t3["total"] == 2).all()
    assert (t3[["breakup_2", "breakup_3", "no_breakup", "failed"]].sum(axis=1) == t3["total"]).all()
    for name in ("table4.csv", "tables.md", "length_time_vs_h.png", "drop_statistics.png",
                 "report.json"):
        assert (out / name).exists(), name
    assert "Produced by `python -m solvers tables" in (out / "tables.md").read_text()
    assert main(["report", "--out", str(out)]) == 0


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_PROC, reason="needs Linux /proc to find the workers")
def test_sigkill_then_rerun_gives_one_record_per_drop_and_the_same_tables(tmp_path):
    # drops of a few seconds each, so the kill lands while the run is still going
    args = ["tables", "--n-particles", "100", "--h-over-d", "inf,1", "--seeds", "3", "--t-max", "600",
            "--workers", "1", "--no-progress"]
    ref = tmp_path / "ref"
    assert main([*args, "--out", str(ref)]) == 0
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "solvers", *args, "--out", str(killed)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    drops = killed / "drops"
    deadline = time.time() + 120
    while time.time() < deadline:
        if drops.exists() and len(list(drops.glob("*.json"))) >= 2:
            break
        time.sleep(0.02)
    workers = descendants(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    # killed mid-run, with no chance to clean up: the workers notice and exit, no more records are written
    assert not wait_gone(workers), "worker processes outlived a killed run"
    assert 2 <= len(list(drops.glob("*.json"))) < 6
    assert main([*args, "--out", str(killed)]) == 0
    assert len(list((killed / "drops").glob("*.json"))) == 6
    for name in ("table3.csv", "table4.csv"):
        assert pd.read_csv(killed / name).equals(pd.read_csv(ref / name))


def test_spec_rebuilds_from_its_record():
    for spec in make_specs(30, [math.inf, 2.0], 2, "ode113", Tolerance(1e-4, 1e-7), 50.0, sensitivity=True,
                           precision="mixed") + make_specs(30, [1.0], 1, "abm4", FixedStep(0.1), 20.0) + \
            make_specs(30, [1.0], 1, "lsoda", Tolerance(1e-3, 1e-6, max_nfev=5000), 20.0):
        rec = DropRecord.from_json({"key": spec.key, **spec.settings(), "status": 0, "reason": "finished"})
        assert DropSpec.from_record(rec) == spec


def test_no_budget_leaves_the_key_as_before():
    # stores written before max_nfev existed must still be found: the key only changes when a budget is set
    plain = make_specs(30, [1.0], 1, "ode113", Tolerance(1e-3, 1e-6), 20.0)[0]
    budget = make_specs(30, [1.0], 1, "ode113", Tolerance(1e-3, 1e-6, max_nfev=1000), 20.0)[0]
    assert "max_nfev" not in plain.settings() and budget.settings()["max_nfev"] == 1000
    assert plain.key != budget.key


def test_a_drop_over_its_budget_is_a_recorded_failure():
    spec = make_specs(200, [1.0], 1, "ode113", Tolerance(1e-3, 1e-6, max_nfev=300), 500.0)[0]
    rec = run_drop(spec)
    assert rec.status == -1 and rec.reason == "max_nfev", rec.message
    assert 300 < rec.run["nfev"] <= 300 + 2  # checked after each step: ode113 makes at most 2 per step
    assert "max_nfev = 300" in rec.message and not rec.broke


@pytest.mark.slow  # an end-to-end run: the full suite holds it, the not-slow loop stays under 2 min
def test_a_wall_free_store_gets_its_report_and_figures(tmp_path):
    """Issue 15.1: with h/D = inf only, the figures have no h axis to log-scale; the report must still be written."""
    out = tmp_path / "free"
    rc = main(["tables", "--n-particles", "60", "--h-over-d", "inf", "--seeds", "2", "--t-max", "80",
               "--out", str(out), "--workers", "1", "--no-progress"])
    assert rc == 0
    for name in ("table3.csv", "table4.csv", "tables.md", "summary.md", "length_time_vs_h.png", "drop_statistics.png"):
        assert (out / name).exists(), name


@pytest.mark.slow  # an end-to-end run: the full suite holds it, the not-slow loop stays under 2 min
def test_report_rewrites_only_its_own_stores_readme_block(tmp_path):
    """A README holds one generated block per store (the 300-drop reference and the 30-drop reproduction)."""
    from solvers.report.markdown import readme_markers

    out = tmp_path / "store"
    assert main(["tables", "--n-particles", "40", "--h-over-d", "inf", "--seeds", "1", "--t-max", "20",
                 "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    mine, other = readme_markers(out), readme_markers("results/other")
    readme = tmp_path / "README.md"
    readme.write_text(f"top\n{other[0]}\nOTHER\n{other[1]}\nmiddle\n{mine[0]}\nSTALE\n{mine[1]}\nend\n")
    assert main(["report", "--out", str(out), "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert "STALE" not in text and "OTHER" in text and f"Generated from `{out}`" in text
    assert text.startswith("top\n") and text.endswith("end\n")


def test_two_cpu_generations_a_virtual_machine_names_alike_are_two_cpu_models(tmp_path):
    """Zen 1 and Zen 3 hosts both call themselves 'AMD EPYC': their drops' CPU seconds must not be pooled."""
    def cpuinfo(family):
        path = tmp_path / f"cpuinfo{family}"
        processor = f"vendor_id\t: AuthenticAMD\ncpu family\t: {family}\nmodel\t\t: 1\nmodel name\t: AMD EPYC\n"
        path.write_text(processor + "\n" + processor.replace(str(family), "99"))  # only the first processor
        return path

    zen1, zen3 = cpu_model(cpuinfo(23)), cpu_model(cpuinfo(25))
    assert zen1 != zen3
    assert zen1 == "AMD EPYC (family 23, model 1)"


def test_a_process_names_its_commit_once_so_its_own_outputs_do_not_mark_it_dirty(monkeypatch):
    """A script writes its .json, then its .md: the second footer must not call the tree dirty because of
    the first file (the commit is asked once per process)."""
    from solvers import provenance as prov

    calls = []

    def git(args, **kw):
        calls.append(args)
        dirty = "M results/x.json" if len(calls) > 2 else ""  # the tree changes after the first question
        return subprocess.CompletedProcess(args, 0, stdout="abc1234" if "rev-parse" in args else dirty)

    prov.git_commit.cache_clear()
    monkeypatch.setattr(prov.subprocess, "run", git)
    try:
        assert prov.git_commit() == "abc1234"
        assert prov.git_commit() == "abc1234" and len(calls) == 2
    finally:
        prov.git_commit.cache_clear()
