"""CPU cost per evaluation by cell, h/D, CPU and arithmetic, from records (bench/cost_by_arithmetic.py)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from solvers.ensemble.store import Store

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))

import cost_by_arithmetic  # noqa: E402
from solvers._jit import STORE_TARGET  # noqa: E402
from solvers.studies.work_precision import BY_NAME  # noqa: E402

CELL = "vode-adams_rtol1e-2_mixed"
STORED = Path(__file__).resolve().parent.parent / "results" / "statistics" / CELL


def test_drops_are_grouped_by_what_they_ran_on_and_costed_per_evaluation(tmp_path):
    drops = tmp_path / CELL / "drops"
    drops.mkdir(parents=True)
    made = [({}, 3e-3), ({"cpu": "Some CPU", "target": STORE_TARGET}, 2e-3), ({"cpu": "Some CPU"}, 5e-3)]
    sources = [d for d in Store(STORED).stored() if d["key"].startswith("N700_h1_seed1")][:len(made)]
    for rec, (fields, per_eval) in zip(sources, made):
        for name in ("cpu", "target"):
            rec.pop(name, None)
        rec.update(fields, threads=1, cpu_seconds=per_eval * rec["nfev"])
        (drops / f"{rec['key']}.json").write_text(json.dumps(rec))
    rows = {r["arithmetic"]: r for r in cost_by_arithmetic.rows(tmp_path, [BY_NAME[CELL]])}
    assert set(rows) == {"unrecorded", STORE_TARGET, "native on Some CPU"}
    assert rows[STORE_TARGET]["ms_per_evaluation_median"] == pytest.approx(2.0)
    assert rows["unrecorded"]["ms_per_evaluation_median"] == pytest.approx(3.0)
    assert rows["native on Some CPU"]["cpu"] == "Some CPU" and all(r["h_over_d"] == 1.0 for r in rows.values())
