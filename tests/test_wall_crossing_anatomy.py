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

from solvers.ensemble.record import DropRecord  # noqa: E402
from solvers.ensemble.store import Store  # noqa: E402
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
    rec = next(DropRecord.from_json(d) for d in Store(STATISTICS / "vode-adams_rtol1e-2_mixed").stored()
               if d["h_over_d"] == 1 and d["reason"] == "wall_crossing")
    elsewhere = dataclasses.replace(rec, cpu="Some Other CPU", target="native")
    assert elsewhere.arithmetic == "native on Some Other CPU" != arithmetic()
    out = anatomy.anatomy(elsewhere)  # returns before any step: nothing to compile or integrate
    assert out["reproduced"] is False and "another arithmetic (native on Some Other CPU)" in out["why"]
    assert out["seed"] == rec.seed and out["recorded_failure_time"] == rec.run["failure_time"]


def test_a_fixed_step_is_measured_in_d_and_by_how_far_it_moves_the_pair():
    from solvers.integrators import FixedStep, Tolerance

    scene = Scene(4, 1.0, seed=0, t_max=10.0)
    assert anatomy._weights(anatomy.DropSpec(scene, "abm4", FixedStep(0.1))) == (0.0, 1.0)  # e/w is e in D
    assert anatomy._weights(anatomy.DropSpec(scene, "ode113", Tolerance(1e-2, 1e-5))) == (1e-2, 1e-5)
    y0 = np.zeros(6)
    y0[3:] = [0.01, 0.0, 0.0]  # a pair 0.01 D apart
    y1 = y0.copy()
    y1[3:] = [0.01, 0.005, 0.0]  # particle 1 moved 0.005 D sideways against particle 0
    assert math.isclose(anatomy._pair_motion(y0, y1, 1, 0), 0.5)
    assert anatomy._neighbour(np.array([[0.0, 0, 1], [0.0, 0, 3], [0.0, 0, 1.5]]), 0) == (2, 0.5)


def test_fixed_step_rows_get_their_own_table_and_say_whether_the_exact_step_crosses():
    failing = {"t0": 155.9, "h": 0.1, "rms": 1e-4, "max": 0.009, "max_component": 3 * 7 + 2, "max_particle": 7,
               "max_axis": "z", "watched_error": -0.0089, "watched_exact": 0.0075}
    row = {"method": "abm4", "rtol": None, "dt": 0.1, "precision": "mixed", "seed": 11, "h_over_d": 1.0,
           "reproduced": True, "failing": failing, "max_at_crossing_particle_z": True, "z_before": 0.0066,
           "z_after": -0.0014, "crossing_particle": 7, "nearest_neighbour": 3, "nearest_neighbour_before": 6e-4,
           "pair_motion": 0.2, "contrast": [dict(failing, max=5e-6)] * 5}
    unreplayed = dict(row, seed=12, reproduced=False, why="made in another arithmetic")
    text = anatomy._markdown([row, unreplayed], ["store"], "cmd")
    assert "## Fixed step" in text and "## Adaptive methods" not in text
    assert "| abm4 | 0.1 | mixed | 11 | 1 | yes | 156 | 0.009 | particle 7 z | 7 (3) | yes |" in text
    assert "-0.0014 / 0.0075" in text
    assert "1 of 2 failed drops replayed" in text and "In 1 of them the exact step" in text
    assert "1.35 times its distance to the wall" in text  # |e_z| / z_before = 0.0089 / 0.0066
