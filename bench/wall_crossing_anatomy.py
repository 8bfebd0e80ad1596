"""Why a drop fails by a wall crossing: the failing step's local error, component by component.

    python bench/wall_crossing_anatomy.py --store results/statistics/vode-adams_rtol1e-2_mixed \
        [--store ...] [--h 1] [--limit 12]

Each failed drop of each store (reason wall_crossing; adaptive methods only: a fixed step has no
error test to pass) is replayed from its record's settings, step by
step with the same solver class the driver uses, until the step that puts a particle at or through
the wall z = 0; the replay must fail at the recorded time, bit for bit, or the drop is reported as
not reproduced (another arithmetic: run it with SUSPENSION_DROPS_TARGET=zen1-avx2, the study's, on
any AVX2 host; drops made natively elsewhere replay only there).  From the state before that step
the same interval is integrated again with DOP853 at rtol 1e-12 in float64: the difference is the
step's local error e.  With the tolerance weights w_i = rtol |y_i| + atol of the step's start,
the script reports the weighted RMS of e / w (what VODE and LSODA hold to 1) and its maximum (what
ode113 holds to 1), the component where the maximum sits, whether that is the crossing particle's z,
and the crossing particle's distance to its nearest neighbour and to the wall before the step.
The same is done for the steps before it, for contrast.

Writes results/statistics/wall_crossing.md and .json (the command, machine and versions beside them).
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from collections import deque
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import solvers  # noqa: F401,E402  (before NumPy: a store target in the environment must precede it)
import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from solvers.ensemble.store import Store  # noqa: E402
from solvers.integrators import get_method  # noqa: E402
from solvers.integrators.base import WALL  # noqa: E402
from solvers.ensemble.spec import DropSpec  # noqa: E402
from solvers.provenance import arithmetic, can_remake, markdown_footer, provenance  # noqa: E402

REFERENCE_RTOL = 1e-12  # the failing step redone by DOP853 from the same start: its local error
CONTRAST_STEPS = 5  # earlier steps measured the same way


def _local_error(rhs64, t0: float, y0: np.ndarray, t1: float, y1: np.ndarray, rtol: float, atol: float) -> dict:
    ref = solve_ivp(rhs64, (t0, t1), y0, method="DOP853", rtol=REFERENCE_RTOL, atol=REFERENCE_RTOL)
    e = y1 - ref.y[:, -1]
    ratio = np.abs(e) / (rtol * np.abs(y0) + atol)
    k = int(np.argmax(ratio))
    return {"t0": t0, "h": t1 - t0, "rms": float(np.sqrt(np.mean(ratio ** 2))), "max": float(ratio[k]),
            "max_component": k, "max_particle": k // 3, "max_axis": "xyz"[k % 3]}


def _neighbour(pos: np.ndarray, k: int) -> float:
    d = np.linalg.norm(pos - pos[k], axis=1)
    d[k] = np.inf
    return float(d.min())


def anatomy(record) -> dict:
    """Replay one failed drop (a DropRecord) and measure its failing step (see the module docstring)."""
    spec = DropSpec.from_record(record)  # the record's settings, defaults as the store meant them
    scene, method = spec.scene, get_method(spec.method)
    rtol, atol = spec.control.rtol, spec.control.atol
    out = {"method": spec.method, "rtol": rtol, "precision": spec.precision, "seed": scene.seed,
           "h_over_d": scene.h_over_d, "recorded_failure_time": record.run["failure_time"],
           "recorded_particle": record.run["failure_particle"], "arithmetic": record.arithmetic}
    if not can_remake(record):  # no replay here can reach it: say where one can
        return out | {"reproduced": False, "why": f"made in another arithmetic ({record.arithmetic}), not this "
                                                  f"process's ({arithmetic()}): not replayed"}
    rhs, rhs64 = scene.rhs(spec.precision), scene.rhs("float64")
    extra = {"first_output": spec.snapshot_dt} if getattr(method.solver, "USES_FIRST_OUTPUT", False) else {}
    solver = method.solver(rhs, 0.0, scene.y0(), scene.t_max, **spec.control.solver_options(), **extra)
    history = deque(maxlen=CONTRAST_STEPS + 1)  # the failing step and those before it, not the whole run
    steps = 0
    while solver.status == "running":
        t_old, y_old = solver.t, solver.y.copy()
        solver.step()
        if solver.status == "failed":
            break
        history.append((t_old, y_old, solver.t, solver.y.copy()))
        steps += 1
        bad = rhs.check_state(solver.y)
        if bad is not None:
            break
    run = record.run
    if not history or rhs.check_state(history[-1][3]) is None:
        return out | {"reproduced": False, "why": "the replay did not cross the wall"}
    t0, y0, t1, y1 = history[-1]
    particle = rhs.check_state(y1)[0]
    out["reproduced"] = bool(t1 == run["failure_time"] and particle == run["failure_particle"])
    if not out["reproduced"]:
        return out | {"why": f"the replay crossed at t = {t1:.6g} (particle {particle})"}
    pos = y0.reshape(-1, 3)
    failing = _local_error(rhs64, t0, y0, t1, y1, rtol, atol)
    out |= {"step": steps, "failing": failing,
            "max_at_crossing_particle_z": failing["max_component"] == 3 * particle + 2,
            "z_before": float(pos[particle, 2]), "z_after": float(y1[3 * particle + 2]),
            "nearest_neighbour_before": _neighbour(pos, particle),
            "contrast": [_local_error(rhs64, *step, rtol, atol) for step in list(history)[:-1]]}
    return out


def _by_setting(rows: list[dict]) -> dict:
    out: dict = {}
    for r in rows:
        out.setdefault((r["method"], r["rtol"], r["precision"]), []).append(r)
    return out


def _markdown(rows: list[dict], stores: list[str], command: str) -> str:
    lines = ["# Anatomy of the wall crossings", "",
             f"Stores {', '.join(f'`{s}`' for s in stores)}: each failed drop (reason `{WALL}`) replayed step "
             "by step to its failing step, "
             f"whose local error e is measured against DOP853 at rtol {REFERENCE_RTOL:g} from the same start "
             "(float64). Weighted by w = rtol |y| + atol at the step's start: the RMS of e/w is what VODE and "
             "LSODA accept when at most 1; the max of e/w is what ode113 accepts when at most 1. "
             f"'earlier steps' gives the median RMS and max over the {CONTRAST_STEPS} steps before.", "",
             "| method | rtol | precision | seed | h/D | reproduced | t | step h | RMS e/w | max e/w | max at "
             "| crossing particle's z? | z before [D] | nearest neighbour [D] | earlier steps: RMS / max |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if not r.get("reproduced"):
            lines.append(f"| {r['method']} | {r['rtol']:g} | {r['precision']} | {r['seed']} | {r['h_over_d']:g} | "
                         f"no: {r.get('why', '')} |  |  |  |  |  |  |  |  |  |")
            continue
        f, c = r["failing"], r["contrast"]
        lines.append(
            f"| {r['method']} | {r['rtol']:g} | {r['precision']} | {r['seed']} | {r['h_over_d']:g} | yes | "
            f"{f['t0'] + f['h']:.6g} | {f['h']:.3g} | {f['rms']:.3g} | "
            f"{f['max']:.3g} | particle {f['max_particle']} {f['max_axis']} | "
            f"{'yes' if r['max_at_crossing_particle_z'] else 'no'} | {r['z_before']:.3g} | "
            f"{r['nearest_neighbour_before']:.3g} | {np.median([s['rms'] for s in c]):.3g} / "
            f"{np.median([s['max'] for s in c]):.3g} |")
    done = [r for r in rows if r.get("reproduced")]
    lines += ["", f"{len(done)} of {len(rows)} failed drops replayed to the same failing step, bit for bit. In "
                  f"{sum(r['max_at_crossing_particle_z'] for r in done)} of them the largest weighted error of the "
                  "failing step is the crossing particle's z. Per setting, each step's true error in the method's "
                  "own norm (the quantity its error estimate must keep at most 1 for the step to be accepted):", ""]
    for (method, rtol, precision), group in _by_setting(done).items():
        norm = get_method(method).norm
        own = np.array([r["failing"][norm] for r in group])
        before = np.array([np.median([s[norm] for s in r["contrast"]]) for r in group])
        before_max = np.array([np.median([s["max"] for s in r["contrast"]]) for r in group])
        drops = f"{len(group)} drop" + ("s" if len(group) > 1 else "")
        lines.append(f"- {method} rtol {rtol:g} {precision} ({norm} norm, {drops}): failing step "
                     f"{np.median(own):.3g} (median; {own.min():.3g} to {own.max():.3g}); the steps before "
                     f"{np.median(before):.3g}, whose largest single component is at {np.median(before_max):.3g} "
                     "(median over drops of each drop's median).")
    if done:
        ratio = np.array([r["failing"]["max"] / r["failing"]["rms"] for r in done])
        lines += ["", f"Median max/RMS of the failing steps: {float(np.median(ratio)):.3g} (at most sqrt(3N) = "
                      f"{math.sqrt(3 * 700):.3g} for N = 700): one pair carries the error."]
    return "\n".join(lines) + "\n" + markdown_footer(command)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", action="append", required=True, help="an ensemble store holding failed drops")
    ap.add_argument("--h", type=float, default=1.0, help="h/D of the drops to replay (default 1)")
    ap.add_argument("--limit", type=int, default=12, help="at most this many failed drops, lowest seeds first")
    ap.add_argument("--out", default=str(ROOT / "results" / "statistics" / "wall_crossing"),
                    help="output path without suffix (.md and .json are written)")
    args = ap.parse_args(argv)
    records = []
    for store in args.store:
        failed = [r for r in Store(store).records() if r.reason == WALL and float(r.h_over_d) == args.h
                  and r.setting("rtol") is not None]
        records += sorted(failed, key=lambda r: r.seed)[:args.limit]
    if not records:
        print(f"no {WALL} drops of an adaptive method at h/D = {args.h:g} in {', '.join(args.store)}", file=sys.stderr)
        return 2
    rows = [anatomy(r) for r in records]
    command = "python bench/wall_crossing_anatomy.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    out = Path(args.out)
    out.with_suffix(".json").write_text(json.dumps({"provenance": provenance(command), "rows": rows}, indent=1,
                                                   default=float))
    out.with_suffix(".md").write_text(_markdown(rows, args.store, command))
    print(out.with_suffix(".md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
