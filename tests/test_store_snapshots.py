"""Positions stored with each drop around its event, pictures drawn from them, and what a store refuses."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from solvers.__main__ import main
from solvers import Tolerance
from solvers.ensemble import DropRecord, DropSpec, make_specs, run_drop, run_ensemble
from solvers.ensemble.store import Store
from solvers.report import write_report

RNG_SEED = 20261213


def fake_record(key: str, rng, snapshots: bool) -> DropRecord:
    rec = DropRecord.from_json({
        "key": key, "status": 1, "reason": "observer", "broke": True, "h_over_d": 1.0, "seed": 0,
        "n_particles": 200, "n_fragments": 2, "detector_link": 2.5, "detector_min_fragment": 0.1,
        "detector_bend": 0.5, "detector_confirm_time": 20.0, "detector_max_gap": 4.0, "time": 100.0, "length": 40.0,
        "split_time": 120.0, "confirm_time": 140.0, "t_final": 140.0})
    if snapshots:
        rec.snapshots = {label: (t, (rng.normal(size=(200, 3)) + [0, 0, 3]).astype(np.float32))
                             for label, t in (("before", 0.0), ("onset", 100.0), ("split", 120.0),
                                              ("confirmed", 140.0))}
    return rec


def test_snapshots_round_trip_beside_the_record(tmp_path):
    rng = np.random.default_rng(RNG_SEED)
    store = Store(tmp_path)
    rec = fake_record("a", rng, snapshots=True)
    expected = {k: v[1].copy() for k, v in rec.snapshots.items()}
    store.write(rec)
    (back,) = store.records()
    assert back.snapshots is None and back.snapshots_file == "a.npz"  # positions live in the npz, not the record
    assert back.snapshot_times == {"before": 0.0, "onset": 100.0, "split": 120.0, "confirmed": 140.0}
    shots = store.snapshots(back)
    for label, pos in expected.items():
        assert np.array_equal(shots[label][1], pos)  # float32 stored exactly
    assert store.snapshots(fake_record("b", rng, snapshots=False)) is None


def test_pictures_draw_the_stored_event_and_refuse_a_drop_without(tmp_path, capsys):
    rng = np.random.default_rng(RNG_SEED)
    store = Store(tmp_path)
    store.write(fake_record("with", rng, snapshots=True))
    store.write(fake_record("without", rng, snapshots=False))
    assert main(["pictures", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "breakup_snapshots.png").stat().st_size > 0
    capsys.readouterr()
    assert main(["pictures", "--out", str(tmp_path), "--key", "without"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "without has no stored snapshots" in err


def test_snapshots_kept_below_the_seed_limit_and_outside_the_key():
    specs = make_specs(60, [1.0], 3, "ode113", Tolerance(1e-3, 1e-6), 20.0, snapshot_seeds=2)
    assert [s.keep_snapshots for s in specs] == [True, True, False]
    plain = make_specs(60, [1.0], 3, "ode113", Tolerance(1e-3, 1e-6), 20.0, snapshot_seeds=0)
    assert [s.key for s in specs] == [s.key for s in plain]


def test_a_real_drop_stores_its_event(tmp_path):
    """A small drop that breaks: its stored onset snapshot is at the recorded T, and its path ends at the end."""
    spec = DropSpec(__import__("solvers").Scene(120, math.inf, seed=3, t_max=600.0), precision="mixed",
                    keep_snapshots=True)
    rec = run_drop(spec)
    assert rec.broke, rec.message
    store = Store(tmp_path)
    store.write(rec)
    (back,) = store.records()
    out = back.outcome
    assert back.snapshot_times["onset"] == out.time
    assert back.snapshot_times["split"] == out.split_time
    assert back.snapshot_times["confirmed"] == out.confirm_time
    assert back.snapshot_times["before"] == pytest.approx(max(0.0, out.time - 100.0))
    assert back.z_path[0] == [0.0, pytest.approx(0.0, abs=0.1)]
    assert sum(out.fragment_sizes) <= 120 and len(out.fragment_sizes) == out.n_fragments


def test_an_old_record_without_the_gap_rebuilds_under_the_old_rule():
    spec = make_specs(60, [1.0], 1, "ode113", Tolerance(1e-3, 1e-6), 20.0)[0]
    rec = {"key": spec.key, **spec.settings(), "status": 0, "reason": "finished"}
    assert DropSpec.from_record(DropRecord.from_json(rec)).detector.max_gap == spec.detector.max_gap
    old = dict(rec)
    del old["detector_max_gap"]
    import dataclasses

    old_spec = dataclasses.replace(spec, detector=dataclasses.replace(spec.detector, max_gap=0.0))
    old["key"] = old_spec.key
    assert "detector_max_gap" not in old_spec.settings()
    assert DropSpec.from_record(DropRecord.from_json(old)).detector.max_gap == 0.0


class InProcess:
    def run(self, specs, on_done):
        for s in specs:
            on_done(run_drop(s))


def test_report_refuses_a_store_with_mixed_settings(tmp_path):
    store = Store(tmp_path)
    for t_max in (20.0, 30.0):
        run_ensemble(make_specs(40, [math.inf], 1, "ode113", Tolerance(1e-3, 1e-6), t_max, snapshot_dt=4.0), store,
                     InProcess(), progress=False)
    with pytest.raises(ValueError, match=r"different settings: t_max \(20.0, 30.0\)"):
        write_report(store, tmp_path, "test")


def test_records_never_delete_a_live_writers_temporary_file(tmp_path):
    store = Store(tmp_path)
    store.drops.mkdir(parents=True)
    live = store.drops / f".x.json.{os.getpid()}.tmp"
    live.write_text("{")
    dead_pid = 2 ** 22 + 12345  # above the default pid_max: no such process
    dead = store.drops / f".y.json.{dead_pid}.tmp"
    dead.write_text("{")
    store.records()
    assert live.exists() and not dead.exists()


@pytest.mark.parametrize("field, value", [("status", "0"), ("broke", "false"), ("time", "12"), ("seed", 1.5),
                                          ("status", True)])
def test_a_record_with_a_wrong_type_is_quarantined_and_the_report_names_it(tmp_path, capsys, field, value):
    """Issues 15.6-7: a bad record is set aside like a truncated one, and the tables say which drop is missing."""
    import json

    store = Store(tmp_path)
    specs = make_specs(40, [math.inf], 3, "ode113", Tolerance(1e-3, 1e-6), 20.0, snapshot_dt=4.0)
    run_ensemble(specs, store, InProcess(), progress=False)
    path = store.path(specs[1].key)
    rec = json.loads(path.read_text())
    rec[field] = value
    path.write_text(json.dumps(rec))
    assert main(["report", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert f"field {field!r}" in err and "1 record(s)" in err
    assert specs[1].key in (tmp_path / "tables.md").read_text()
    assert "run the same" in (tmp_path / "summary.md").read_text().lower()
    run_ensemble(specs, store, InProcess(), progress=False)  # recomputed: no longer missing
    assert store.quarantined() == []


@pytest.mark.slow
def test_two_concurrent_runs_on_one_store_share_the_drops(tmp_path):
    """Issue 15.4: neither run crashes, every drop is run once, and the two runs split the work."""
    import re
    import subprocess
    import sys

    argv = [sys.executable, "-m", "solvers", "tables", "--n-particles", "40", "--h-over-d", "inf,2", "--seeds", "6",
            "--t-max", "40", "--out", str(tmp_path), "--workers", "1", "--no-progress", "--snapshot-seeds", "0"]
    procs = [subprocess.Popen(argv, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-500:] for o in outs]
    ran = [int(re.search(r"ran (\d+) drops", o[1]).group(1)) for o in outs]
    assert sum(ran) == 12 and min(ran) >= 1  # each drop once, both runs worked
    assert len(list((tmp_path / "drops").glob("*.json"))) == 12
    assert not list((tmp_path / "drops").glob(".*"))  # no claim or temporary file left behind


class _MarkerStore(Store):
    """A store whose drops are empty marker files: the claim protocol alone, with no drop to run."""

    def _finished(self, key):
        return self.path(key).exists()


def _claim_all(root, keys, log):
    store = _MarkerStore(root)
    with open(log, "w") as fh:
        for key in keys:
            if store.claim(key):
                fh.write(key + "\n")
                store.path(key).touch()  # the record first, then the claim goes, as run_ensemble does
                store.release(key)


def test_racing_claims_give_every_drop_to_exactly_one_process(tmp_path):
    """Four processes claim the same 400 drops, a quarter of them behind stale claims: each drop is taken once.
    Before the claim was made whole (link, not O_EXCL then write), looked for the record again once held, and
    took stale claims over under a lock, a drop could be taken twice."""
    import multiprocessing

    keys = [f"k{i:03d}" for i in range(400)]
    store = Store(tmp_path)
    store.drops.mkdir(parents=True)
    for key in keys[::4]:
        (store.drops / f".{key}.claim").write_text(str(2 ** 22 + 12345))  # a bare pid: never provably alive
    ctx = multiprocessing.get_context("fork")
    logs = [tmp_path / f"log{i}" for i in range(4)]
    procs = [ctx.Process(target=_claim_all, args=(tmp_path, keys, log)) for log in logs]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0, 0, 0]
    taken = [k for log in logs for k in log.read_text().split()]
    assert sorted(taken) == keys  # every drop once, none twice
    assert not list(store.drops.glob(".*"))  # no claim or temporary file left behind


def test_a_claim_won_after_the_drop_was_finished_elsewhere_is_let_go(tmp_path, monkeypatch):
    """The interleaving behind the doubled drop: the record was absent when looked for, then another run wrote
    it and let its claim go, then this run's claim succeeded.  The claim must see the record and step back."""
    store = Store(tmp_path)
    store.drops.mkdir(parents=True)
    looks = iter([False, True])
    monkeypatch.setattr(store, "_finished", lambda key: next(looks))
    assert not store.claim("k")
    assert not list(store.drops.glob(".*"))


def test_a_dead_processes_claim_is_taken_over(tmp_path):
    store = Store(tmp_path)
    store.drops.mkdir(parents=True)
    (store.drops / ".k.claim").write_text(str(2 ** 22 + 12345))  # no such process
    assert store.claim("k")
    from solvers.ensemble.claims import owner_token

    (store.drops / ".j.claim").write_text(owner_token(os.getppid()))  # a live process, proved by its start time
    assert not store.claim("j")
    store.release("k")
    assert not (store.drops / ".k.claim").exists()


@pytest.mark.slow
def test_a_run_with_other_settings_is_refused_before_any_work(tmp_path, capsys):
    """Issue 15.3: --t-max 20 then --t-max 30 into one --out: refused in one line, nothing run or pooled."""
    argv = ["tables", "--n-particles", "40", "--h-over-d", "inf", "--seeds", "1", "--out", str(tmp_path),
            "--workers", "1", "--no-progress", "--snapshot-seeds", "0"]
    assert main(argv + ["--t-max", "20"]) == 0
    capsys.readouterr()
    assert main(argv + ["--t-max", "30"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--t-max (20.0 in the store, 30.0 asked)" in err[0]
    assert len(list((tmp_path / "drops").glob("*.json"))) == 1


def test_every_stored_record_reads_as_a_drop_record_and_the_current_layout_round_trips():
    """The committed stores: a current-layout record (protocol_mixed) comes back from DropRecord exactly as
    stored, so writing a record through the type changes nothing; an older layout (paper/, before z_path,
    fragment sizes and the gap rule) still reads, with the absent fields as they meant then."""
    from pathlib import Path

    results = Path(__file__).resolve().parent.parent / "results"
    current = Store(results / "protocol_mixed").stored()
    older = Store(results / "paper").stored()
    assert len(current) == 360 and len(older) == 330
    for stored in current:
        assert DropRecord.from_json(stored).to_json() == stored, stored["key"]
    for stored in older:
        rec = DropRecord.from_json(stored)
        assert rec.z_path is None and rec.outcome.fragment_sizes is None
        assert rec.detector_parameters().max_gap == 0.0
        assert DropSpec.from_record(rec).key == rec.key


def test_two_processes_exporting_the_csv_at_once_do_not_take_each_others_temporary_file(tmp_path, monkeypatch):
    """Issue 15.4, seen again: the last step of two concurrent runs, both exporting drops.csv. A shared
    temporary name let one process rename the other's file away (FileNotFoundError)."""
    store = Store(tmp_path)
    names = []
    real_replace = os.replace

    def spy(src, dst):
        names.append(Path(src).name)
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    store.export("csv")
    store.export("parquet")
    assert names == [f".drops.csv.{os.getpid()}.tmp", f".drops.parquet.{os.getpid()}.tmp"]
    assert (tmp_path / "drops.csv").exists() and (tmp_path / "drops.parquet").exists()
