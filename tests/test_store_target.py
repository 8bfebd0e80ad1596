"""The store target: the study's drops in one arithmetic on any x86-64 host with AVX2 and FMA.

The stored drops were made on an AMD EPYC (Zen 1) host; a worker in the store target must make the same
drops bit for bit on whatever host runs this test (on an Intel AVX-512 host, natively, it does not).
"""
from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from solvers._jit import NATIVE_TARGET, STORE_TARGET, TARGET_ENV
from solvers.ensemble import DropRecord, DropSpec, LocalExecutor, run_ensemble
from solvers.ensemble.record import VOLATILE_FIELDS
from solvers.ensemble.store import Store

pytestmark = pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="an x86-64 target")

STATISTICS = Path(__file__).resolve().parent.parent / "results" / "statistics"
# two cheap stored drops made on the Zen 1 host: ode113 and VODE-Adams, mixed precision, beside the wall
STORED = ((STATISTICS / "ode113_rtol1e-2_mixed", "N700_h1_seed70_ode113_8fdaceec5d"),
          (STATISTICS / "vode-adams_rtol1e-2_mixed", "N700_h1_seed37_vode-adams_f2bb0a0c24"))
# what else in the environment picks an arithmetic: a probe starts without any of it
CHOOSERS = (TARGET_ENV, "NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")
PROBE = """
import json, os, sys
if sys.argv[1] == "numpy-first":
    import numpy
import solvers._jit as jit
from numba.core import config
from numpy._core._multiarray_umath import __cpu_features__ as numpy_features
print(json.dumps({"target": jit.TARGET, "tuning": jit.VECTOR_TUNING, "cpu_name": config.CPU_NAME,
                  "features": config.CPU_FEATURES, "numpy_avx512": bool(numpy_features.get("X86_V4")),
                  "openblas": os.environ.get("OPENBLAS_CORETYPE")}))
"""


def probe(target: str | None, order: str = "solvers-first") -> dict:
    env = {k: v for k, v in os.environ.items() if k not in CHOOSERS}
    if target is not None:
        env[TARGET_ENV] = target
    out = subprocess.run([sys.executable, "-c", PROBE, order], env=env, capture_output=True, text=True,
                         timeout=120, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_store_target_pins_numba_numpy_and_openblas_together():
    got = probe(STORE_TARGET)
    if "lacks AVX2" in got["tuning"]:
        pytest.skip(got["tuning"])
    assert got["target"] == STORE_TARGET and got["cpu_name"] == "znver1"
    assert "+avx512" not in got["features"] and "+avx2" in got["features"]
    assert not got["numpy_avx512"] and got["openblas"] == "Zen"


def test_without_it_a_process_computes_natively():
    got = probe(None)
    assert got["target"] == NATIVE_TARGET and got["cpu_name"] is None and got["openblas"] is None


def test_a_target_that_comes_too_late_is_refused_not_half_applied():
    got = probe(STORE_TARGET, order="numpy-first")  # NumPy already dispatches: nothing is pinned
    assert got["target"] == NATIVE_TARGET and "NumPy was imported before solvers" in got["tuning"]
    assert got["cpu_name"] is None


@pytest.mark.slow
def test_store_target_workers_remake_drops_stored_on_another_host_bit_for_bit(tmp_path, monkeypatch):
    for name in CHOOSERS:
        monkeypatch.delenv(name, raising=False)
    stored = [next(d for d in Store(root).stored() if d["key"] == key) for root, key in STORED]
    specs = [DropSpec.from_record(DropRecord.from_json(rec)) for rec in stored]
    store = Store(tmp_path)
    run_ensemble(specs, store, LocalExecutor(workers=1, target=STORE_TARGET), progress=False)
    assert TARGET_ENV not in os.environ  # the workers' environment, not this process's
    again = {r.key: r.to_json() for r in store.records()}
    for rec in stored:
        new = again[rec["key"]]
        assert new["target"] == STORE_TARGET
        differ = [f for f in sorted((set(rec) | set(new)) - set(VOLATILE_FIELDS))
                  if rec.get(f, "<absent>") != new.get(f, "<absent>")]
        assert differ == [], f"{rec['key']} differs in {differ}"


def test_the_rerun_check_picks_only_drops_this_process_can_remake():
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
    import rerun_identical
    from solvers.provenance import arithmetic

    def rec(key, nfev, **made):
        return {"key": key, "status": 0, "reason": "observer", "nfev": nfev, **made}

    here = ({"target": STORE_TARGET, "cpu": "x"} if arithmetic() == STORE_TARGET
            else {"target": NATIVE_TARGET, "cpu": arithmetic().removeprefix(f"{NATIVE_TARGET} on ")})
    records = [rec("old", 30), rec("elsewhere", 10, cpu="Some Other CPU", target=NATIVE_TARGET),
               rec("here", 20, **here)]
    assert [r["key"] for r in rerun_identical._cheapest(records, 5)] == ["here", "old"]  # cheapest first
    assert [r["key"] for r in rerun_identical._cheapest(records, 5, made_in="unrecorded")] == ["old"]
