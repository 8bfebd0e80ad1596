"""Issue 40: a finished store compacted into records.parquet and snapshots.npz reads, reports and resumes as
its per-drop files did, bit for bit; a damaged compact file is refused, never read as data."""
from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from solvers import Tolerance, load_store
from solvers.__main__ import main
from solvers.ensemble import Store, make_specs, run_drop, run_ensemble
from solvers.ensemble import compact
from solvers.ensemble.claims import owner_token
from solvers.validation import InputError


class InProcess:
    def run(self, specs, on_done):
        for s in specs:
            on_done(run_drop(s))


def _specs(seeds, first=0):
    """Tiny drops (N = 40, T_k = 20) at two distances; seed 0 keeps its snapshots and a movie trajectory."""
    return make_specs(40, [math.inf, 2.0], seeds, "ode113", Tolerance(1e-3, 1e-6), 20.0, snapshot_dt=4.0,
                      snapshot_seeds=0, trajectory_seeds=(0,), first_seed=first)


def _fake(key, seed, h, rng, snapshots=False, trajectory=False):
    """A finished record as a run writes it (no integration: these tests are about the files)."""
    from solvers.ensemble import DropRecord

    rec = DropRecord.from_json({
        "key": key, "status": 1, "reason": "observer", "broke": snapshots, "h_over_d": h, "seed": seed,
        "n_particles": 40, "n_fragments": 2 if snapshots else 1, "time": 10.0 if snapshots else None,
        "length": 4.0 if snapshots else None, "t_final": 20.0, "nfev": 100 + seed})
    if snapshots:
        rec.snapshots = {label: (t, rng.normal(size=(40, 3)).astype(np.float32))
                         for label, t in (("before", 0.0), ("onset", 10.0), ("split", 12.0), ("confirmed", 14.0))}
    if trajectory:
        rec.trajectory = (np.arange(5.0), rng.normal(size=(5, 40, 3)).astype(np.float32))
    return rec


@pytest.fixture(scope="module")
def loose_store(tmp_path_factory):
    """Four drops at two distances: one kept its snapshots, one its movie trajectory."""
    root = tmp_path_factory.mktemp("loose")
    rng = np.random.default_rng(20261221)
    store = Store(root)
    for i, (seed, h) in enumerate([(0, math.inf), (1, math.inf), (0, 2.0), (1, 2.0)]):
        store.write(_fake(f"N40_h{h:g}_seed{seed}_fake", seed, h, rng, snapshots=i == 2, trajectory=i == 0))
    return root


def _copy(src, dst):
    shutil.copytree(src, dst)
    return dst


def _positions(store):
    out = {}
    for rec in store.records():
        out[rec.key] = (store.position_arrays(rec.key, rec.snapshots_file), store.trajectory(rec))
    return out


def test_compacted_store_reads_the_same_records_frame_and_positions(loose_store, tmp_path):
    root = _copy(loose_store, tmp_path / "s")
    before = Store(root)
    stored, frame, positions = before.stored(), load_store(root), _positions(before)
    assert any(a is not None for a, _ in positions.values()) and any(t is not None for _, t in positions.values())
    done = Store(root).compact()
    assert done == {"compacted": 4, "total": 4}
    assert not (root / "drops").exists()  # every per-drop file folded in and removed
    assert (root / compact.RECORDS).exists() and (root / compact.SNAPSHOTS).exists()
    after = Store(root)
    assert [compact.record_text(r) for r in after.stored()] == [compact.record_text(r) for r in stored]
    pd.testing.assert_frame_equal(load_store(root), frame)
    for key, (arrays, traj) in _positions(after).items():
        old_arrays, old_traj = positions[key]
        assert (arrays is None) == (old_arrays is None)
        for name, a in (arrays or {}).items():
            assert a.dtype == old_arrays[name].dtype and a.tobytes() == old_arrays[name].tobytes()
        assert (traj is None) == (old_traj is None)
        if traj is not None:
            assert all(np.array_equal(x, y) for x, y in zip(traj, old_traj))


@pytest.mark.slow
def test_compacted_store_resumes_beside_its_parquet_and_compacts_again(tmp_path):
    root = tmp_path / "s"
    run_ensemble(_specs(2), Store(root), InProcess(), progress=False)
    Store(root).compact()
    counts = run_ensemble(_specs(3), Store(root), InProcess(), progress=False)  # seeds 0, 1 held: only seed 2 runs
    assert counts["already"] == 4 and counts["ran"] == 2
    assert len(list((root / "drops").glob("*.json"))) == 2
    assert len(load_store(root)) == 6
    assert Store(root).compact() == {"compacted": 2, "total": 6}
    assert len(load_store(root)) == 6 and not (root / "drops").exists()


def test_a_per_drop_record_overrides_its_compacted_one(loose_store, tmp_path):
    """A drop rerun after compaction (an error record, recomputed) is read from its new file."""
    root = _copy(loose_store, tmp_path / "s")
    Store(root).compact()
    rec = dict(Store(root).stored()[0])
    rec["message"] = "recomputed"
    (root / "drops").mkdir()
    (root / "drops" / f"{rec['key']}.json").write_text(json.dumps(rec))
    messages = {r["key"]: r["message"] for r in Store(root).stored()}
    assert messages[rec["key"]] == "recomputed" and len(messages) == 4


def test_a_damaged_records_file_is_refused(loose_store, tmp_path):
    root = _copy(loose_store, tmp_path / "s")
    Store(root).compact()
    table = pq.read_table(root / compact.RECORDS)
    texts = table.column("record").to_pylist()
    texts[0] = texts[0].replace('"seed":0', '"seed":7')  # an edit that keeps the file valid Parquet
    assert texts[0] != table.column("record").to_pylist()[0]
    edited = table.set_column(table.schema.get_field_index("record"), "record", pa.array(texts, pa.string()))
    pq.write_table(edited.replace_schema_metadata(table.schema.metadata), root / compact.RECORDS)
    with pytest.raises(InputError, match="does not match its own count and checksum"):
        load_store(root)
    (root / compact.RECORDS).write_bytes(b"PAR1 not really")
    with pytest.raises(InputError, match="unreadable"):
        Store(root).stored()


def test_compact_refuses_a_store_in_flight_and_keeps_every_file(loose_store, tmp_path):
    root = _copy(loose_store, tmp_path / "s")
    (root / "drops" / ".k.claim").write_text(owner_token())
    before = sorted(p.name for p in (root / "drops").iterdir())
    with pytest.raises(InputError, match="in flight"):
        Store(root).compact()
    assert sorted(p.name for p in (root / "drops").iterdir()) == before and not (root / compact.RECORDS).exists()


def test_a_read_back_that_differs_removes_nothing(loose_store, tmp_path, monkeypatch):
    root = _copy(loose_store, tmp_path / "s")
    before = sorted(p.name for p in (root / "drops").iterdir())
    real = compact._write_arrays

    def flip_one_bit(path, arrays):
        name = sorted(arrays)[0]
        bad = arrays[name].copy()
        bad.view(np.uint8).flat[0] ^= 1
        real(path, {**arrays, name: bad})

    monkeypatch.setattr(compact, "_write_arrays", flip_one_bit)
    with pytest.raises(InputError, match="read back differently"):
        Store(root).compact()
    assert sorted(p.name for p in (root / "drops").iterdir()) == before
    assert not (root / compact.RECORDS).exists() and not (root / compact.SNAPSHOTS).exists()
    assert not [p for p in root.iterdir() if p.name.startswith(".")]  # no temporary file left


@pytest.mark.slow
def test_compact_command_and_report_on_a_compacted_store(tmp_path, capsys):
    root = tmp_path / "s"
    run_ensemble(_specs(2), Store(root), InProcess(), progress=False)
    assert main(["compact", str(root)]) == 0
    assert "4 per-drop record(s) folded in" in capsys.readouterr().out
    assert main(["status", str(root)]) == 0
    assert "4 drops finished" in capsys.readouterr().out
    assert main(["report", str(root), "--format", "csv"]) == 0
    assert len(pd.read_csv(root / "drops.csv")) == 4
    assert main(["compact", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is not a results store" in err


def test_a_seed_view_reads_its_seeds_of_another_store_and_writes_nothing(loose_store, tmp_path, capsys):
    source = _copy(loose_store, tmp_path / "all")
    Store(source).compact()
    view = tmp_path / "first"
    view.mkdir()
    (view / "view.json").write_text(json.dumps({"source": "../all", "seeds": [1, 1]}))
    assert sorted(load_store(view)["seed"]) == [1, 1]
    assert Store(view).snapshot_file_sizes() == []  # seed 0 kept the trajectories, and is not in the view
    with pytest.raises(InputError, match="seed view"):
        Store(view).write(_fake("x", 1, 2.0, np.random.default_rng(0)))
    with pytest.raises(InputError, match="seed view"):
        Store(view).claim("x")
    with pytest.raises(InputError, match="seed view"):
        Store(view).compact()
    assert main(["status", str(view)]) == 0 and "2 drops finished" in capsys.readouterr().out
    (view / "view.json").write_text(json.dumps({"source": "../nowhere", "seeds": [0, 1]}))
    with pytest.raises(InputError, match="not a results store"):
        Store(view)


def test_compacting_a_study_root_compacts_each_store_and_leaves_one_in_flight(loose_store, tmp_path, capsys):
    root = tmp_path / "study"
    done, busy = _copy(loose_store, root / "a"), _copy(loose_store, root / "b")
    (busy / "drops" / ".k.claim").write_text(owner_token())
    assert main(["compact", str(root)]) == 0
    captured = capsys.readouterr()
    assert f"{done}: 4 per-drop record(s) folded in" in captured.out
    assert f"{busy}: left as it is" in captured.err and "in flight" in captured.err
    assert not (done / "drops").exists() and len(list((busy / "drops").glob("*.json"))) == 4
    assert main(["compact", str(busy)]) == 2  # named directly, a store in flight is refused


def test_the_frame_is_json_normalize_s_on_records_with_nested_and_empty_objects():
    """record.frame builds its columns by hand for speed: the same frame as pandas' json_normalize(sep="/") in
    the one column order, with nested objects, an empty one, lists and a field only some records hold."""
    from solvers.ensemble.record import column_order, frame

    stored = [{"key": "b", "h_over_d": 1.0, "seed": 1, "variants": {"gap": {"time": 2.0, "sizes": [3, 4]}, "x": {}},
               "z_path": [[0.0, 1.0]], "late": None},
              {"key": "a", "h_over_d": "inf", "seed": 0, "variants": {"gap": {"time": None}}, "only_here": True},
              {"key": "c", "h_over_d": 1.0, "seed": 0, "variants": {}, "z_path": []}]
    got = frame(stored)
    want = pd.json_normalize(stored, sep="/")
    want = want[column_order(list(want.columns))].sort_values(["h_over_d", "seed", "key"], ascending=[False, True, True])
    pd.testing.assert_frame_equal(got, want.reset_index(drop=True))
    # the one order: plain fields first (only_here first appears after record 1's nested fields), then
    # each object's fields together
    assert list(got.columns)[:6] == ["key", "h_over_d", "seed", "z_path", "late", "only_here"]
    assert [c for c in got.columns if "/" in c] == ["variants/gap/time", "variants/gap/sizes"]
    assert "variants/x" not in got and "variants/gap/sizes" in got


def test_arrow_s_frame_of_the_texts_is_the_json_module_s(loose_store, tmp_path):
    """A compacted store's frame comes from Arrow's JSON reader: the same frame as from the parsed records."""
    from solvers.ensemble.record import frame, frame_of_texts

    store = tmp_path / "s"
    shutil.copytree(loose_store, store)
    Store(store).compact()
    held = Store(store).compacted()
    texts = [held.texts[k] for k in sorted(held.texts)]
    pd.testing.assert_frame_equal(frame_of_texts(texts), frame([held.records[k] for k in sorted(held.records)]),
                                  check_exact=True)
    pd.testing.assert_frame_equal(Store(store).frame(), frame(Store(store).stored()), check_exact=True)


@pytest.mark.slow
def test_arrow_s_frame_is_the_json_module_s_on_every_committed_store():
    from pathlib import Path

    from solvers.ensemble.record import frame, frame_of_texts

    root = Path(__file__).resolve().parent.parent / "results"
    stores = sorted(p.parent for p in root.rglob(compact.RECORDS))
    assert len(stores) > 20
    for store in stores:
        held = compact.read(store)
        texts = [held.texts[k] for k in sorted(held.texts)]
        pd.testing.assert_frame_equal(frame_of_texts(texts), frame([held.records[k] for k in sorted(held.texts)]),
                                      check_exact=True, obj=str(store))
