"""The wall-crossing anatomy measures a step's local error per component (bench/wall_crossing_anatomy.py)."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))

import wall_crossing_anatomy as anatomy  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402

from solvers.ensemble.record import DropRecord  # noqa: E402
from solvers.provenance import arithmetic  # noqa: E402
from solvers.scene import Scene  # noqa: E402

STATISTICS = Path(__file__).resolve().parent.parent / "results" / "statistics"

RNG_SEED = 20261214


def test_the_local_error_finds_the_one_component_that_errs_and_weighs_it_in_both_norms():
    scene = Scene(6, 1.0, seed=3, t_max=10.0)
    rhs = scene.rhs("float64")
    y0 = scene.y0()
    exact = solve_ivp(rhs, (0.0, 0.5), y0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    rtol, atol = 1e-3, 1e-6
    k = 3 * 4 + 2  # particle 4, z
    w = rtol * abs(y0[k]) + atol
    y1 = exact.copy()
    y1[k] += 50 * w  # one component 50 tolerances off, the rest exact
    e = anatomy._local_error(rhs, 0.0, y0, 0.5, y1, rtol, atol)
    assert (e["max_component"], e["max_particle"], e["max_axis"]) == (k, 4, "z")
    assert math.isclose(e["max"], 50, rel_tol=1e-6)
    assert math.isclose(e["rms"], 50 / math.sqrt(y0.size), rel_tol=1e-6)  # the RMS norm sees it sqrt(3N) smaller
    noise = np.random.default_rng(RNG_SEED).normal(0.0, 1e-3, y0.size) * (rtol * np.abs(y0) + atol)
    assert anatomy._local_error(rhs, 0.0, y0, 0.5, exact + noise, rtol, atol)["max"] < 0.01


def test_a_drop_made_in_another_arithmetic_is_reported_not_replayed():
    path = next(p for p in sorted((STATISTICS / "vode-adams_rtol1e-2_mixed" / "drops").glob("N700_h1_*.json"))
                if json.loads(p.read_text())["reason"] == "wall_crossing")
    rec = DropRecord.from_json(json.loads(path.read_text()))
    elsewhere = dataclasses.replace(rec, cpu="Some Other CPU", target="native")
    assert elsewhere.arithmetic == "native on Some Other CPU" != arithmetic()
    out = anatomy.anatomy(elsewhere)  # returns before any step: nothing to compile or integrate
    assert out["reproduced"] is False and "another arithmetic (native on Some Other CPU)" in out["why"]
    assert out["seed"] == rec.seed and out["recorded_failure_time"] == rec.run["failure_time"]
