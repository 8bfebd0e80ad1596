"""Why a drop fails by a wall crossing: the failing step's local error, component by component.

    python bench/wall_crossing_anatomy.py --store results/statistics/vode-adams_rtol1e-2_mixed \
        [--store ...] [--h 1] [--limit 12]

Each failed drop of each store (reason wall_crossing) is replayed from its record's settings, step by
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

A fixed step (abm4) has no error test to pass, so its steps' errors are given in D (w_i = 1), beside
how far the crossing particle moved relative to its nearest neighbour in the failing step, as a
fraction of their separation: where that is of order one, the step does not resolve the pair's
motion.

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


def _local_error(rhs64, t0: float, y0: np.ndarray, t1: float, y1: np.ndarray, rtol: float, atol: float,
                 watch: int | None = None) -> dict:
    """The step's local error e against DOP853 from the same start, weighted by w = rtol |y0| + atol: its RMS,
    its maximum and where that sits; with watch, also that component's signed e/w and its exact end value."""
    ref = solve_ivp(rhs64, (t0, t1), y0, method="DOP853", rtol=REFERENCE_RTOL, atol=REFERENCE_RTOL)
    exact = ref.y[:, -1]
    w = rtol * np.abs(y0) + atol
    ratio = np.abs(y1 - exact) / w
    k = int(np.argmax(ratio))
    out = {"t0": t0, "h": t1 - t0, "rms": float(np.sqrt(np.mean(ratio ** 2))), "max": float(ratio[k]),
           "max_component": k, "max_particle": k // 3, "max_axis": "xyz"[k % 3]}
    if watch is not None:
        out |= {"watched_error": float((y1[watch] - exact[watch]) / w[watch]), "watched_exact": float(exact[watch])}
    return out


def _neighbour(pos: np.ndarray, k: int) -> tuple[int, float]:
    d = np.linalg.norm(pos - pos[k], axis=1)
    d[k] = np.inf
    j = int(np.argmin(d))
    return j, float(d[j])


def _weights(spec) -> tuple[float, float]:
    """(rtol, atol) of the error weights w = rtol |y| + atol: the method's own, or 1 (errors in D) for a
    fixed step, which has none."""
    if get_method(spec.method).adaptive:
        return spec.control.rtol, spec.control.atol
    return 0.0, 1.0


def _pair_motion(y0: np.ndarray, y1: np.ndarray, k: int, j: int) -> float:
    """How far particle k moved relative to particle j in a step, over their separation before it."""
    before = y0.reshape(-1, 3)[k] - y0.reshape(-1, 3)[j]
    after = y1.reshape(-1, 3)[k] - y1.reshape(-1, 3)[j]
    return float(np.linalg.norm(after - before) / np.linalg.norm(before))


def anatomy(record) -> dict:
    """Replay one failed drop (a DropRecord) and measure its failing step (see the module docstring)."""
    spec = DropSpec.from_record(record)  # the record's settings, defaults as the store meant them
    scene, method = spec.scene, get_method(spec.method)
    rtol, atol = _weights(spec)
    control = spec.control.settings()  # rtol for an adaptive method, dt for a fixed step, None for the other
    out = {"method": spec.method, "rtol": control["rtol"], "dt": control["dt"], "precision": spec.precision,
           "seed": scene.seed,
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
    failing = _local_error(rhs64, t0, y0, t1, y1, rtol, atol, watch=3 * particle + 2)
    neighbour, separation = _neighbour(pos, particle)
    out |= {"step": steps, "failing": failing,
            "max_at_crossing_particle_z": failing["max_component"] == 3 * particle + 2,
            "z_before": float(pos[particle, 2]), "z_after": float(y1[3 * particle + 2]),
            "crossing_particle": particle, "nearest_neighbour": neighbour,
            "nearest_neighbour_before": separation, "pair_motion": _pair_motion(y0, y1, particle, neighbour),
            "contrast": [_local_error(rhs64, *step, rtol, atol) for step in list(history)[:-1]]}
    return out


def _by_setting(rows: list[dict], control: str) -> dict:
    """The rows grouped by (method, its control's value: "rtol" or "dt", precision)."""
    out: dict = {}
    for r in rows:
        out.setdefault((r["method"], r[control], r["precision"]), []).append(r)
    return out


def _table_row(r: dict, control: str, cells: list[str], width: int) -> str:
    """One drop's row: its setting and seed, then the measured cells, or why it was not replayed (blanks
    pad it to `width` measured columns)."""
    head = f"| {r['method']} | {r[control]:g} | {r['precision']} | {r['seed']} | {r['h_over_d']:g} | "
    if not r.get("reproduced"):
        cells = [f"no: {r.get('why', '')}"] + [""] * (width - 1)
    else:
        cells = ["yes"] + cells
    return head + " | ".join(cells) + " |"


def _adaptive_section(rows: list[dict]) -> list[str]:
    lines = ["Each failed drop of an adaptive method replayed step by step to its failing step, "
             f"whose local error e is measured against DOP853 at rtol {REFERENCE_RTOL:g} from the same start "
             "(float64). Weighted by w = rtol |y| + atol at the step's start: the RMS of e/w is what VODE and "
             "LSODA accept when at most 1; the max of e/w is what ode113 accepts when at most 1. "
             f"'earlier steps' gives the median RMS and max over the {CONTRAST_STEPS} steps before.", "",
             "| method | rtol | precision | seed | h/D | reproduced | t | step h | RMS e/w | max e/w | max at "
             "| crossing particle's z? | z before [D] | nearest neighbour [D] | earlier steps: RMS / max |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f, c = r.get("failing"), r.get("contrast")
        cells = [] if f is None else [
            f"{f['t0'] + f['h']:.6g}", f"{f['h']:.3g}", f"{f['rms']:.3g}", f"{f['max']:.3g}",
            f"particle {f['max_particle']} {f['max_axis']}", "yes" if r["max_at_crossing_particle_z"] else "no",
            f"{r['z_before']:.3g}", f"{r['nearest_neighbour_before']:.3g}",
            f"{np.median([s['rms'] for s in c]):.3g} / {np.median([s['max'] for s in c]):.3g}"]
        lines.append(_table_row(r, "rtol", cells, 10))
    done = [r for r in rows if r.get("reproduced")]
    lines += ["", f"{len(done)} of {len(rows)} failed drops replayed to the same failing step, bit for bit. In "
                  f"{sum(r['max_at_crossing_particle_z'] for r in done)} of them the largest weighted error of the "
                  "failing step is the crossing particle's z. Per setting, each step's true error in the method's "
                  "own norm (the quantity its error estimate must keep at most 1 for the step to be accepted):", ""]
    for (method, rtol, precision), group in _by_setting(done, "rtol").items():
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
    return lines


def _fixed_section(rows: list[dict]) -> list[str]:
    """The fixed-step drops: no error test, so the true local error in D, and how far the step moved the
    crossing particle against its nearest neighbour, as a fraction of their separation."""
    lines = ["A fixed step has no error test: each failed drop replayed to its failing step, whose true local "
             f"error e (against DOP853 at rtol {REFERENCE_RTOL:g}, float64) is given in D, its largest component. "
             "'pair motion' is how far the step moved the crossing particle relative to its nearest neighbour, "
             f"over their separation before it. 'earlier steps': the median over the {CONTRAST_STEPS} steps before.",
             "", "| method | dt | precision | seed | h/D | reproduced | t | max e [D] | max at | crossing particle "
             "(its nearest neighbour) | max at its z? | z before [D] | z after: method / exact [D] | "
             "nearest neighbour [D] | pair motion | earlier steps: max e [D] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f, c = r.get("failing"), r.get("contrast")
        cells = [] if f is None else [
            f"{f['t0'] + f['h']:.6g}", f"{f['max']:.3g}", f"particle {f['max_particle']} {f['max_axis']}",
            f"{r['crossing_particle']} ({r['nearest_neighbour']})", "yes" if r["max_at_crossing_particle_z"] else "no",
            f"{r['z_before']:.3g}", f"{r['z_after']:.3g} / {f['watched_exact']:.3g}",
            f"{r['nearest_neighbour_before']:.3g}", f"{r['pair_motion']:.3g}",
            f"{np.median([s['max'] for s in c]):.3g}"]
        lines.append(_table_row(r, "dt", cells, 11))
    done = [r for r in rows if r.get("reproduced")]
    stays_off = sum(r["failing"]["watched_exact"] > 0 for r in done)
    lines += ["", f"{len(done)} of {len(rows)} failed drops replayed to the same failing step, bit for bit. In "
                  f"{stays_off} of them the exact step from the same start leaves the crossing particle off the "
                  "wall (z after > 0): the crossing is the step's error, not the flow's."]
    for (method, dt, precision), group in _by_setting(done, "dt").items():
        err = np.array([abs(r["failing"]["watched_error"]) / r["z_before"] for r in group])
        motion = np.array([r["pair_motion"] for r in group])
        drops = f"{len(group)} drop" + ("s" if len(group) > 1 else "")
        lines.append(f"- {method} dt {dt:g} {precision} ({drops}): the failing step's error in the crossing "
                     f"particle's z is {np.median(err):.3g} times its distance to the wall before the step (median; "
                     f"{err.min():.3g} to {err.max():.3g}); the step moved it against its nearest neighbour by "
                     f"{np.median(motion):.3g} of their separation (median; {motion.min():.3g} to {motion.max():.3g}).")
    return lines


def _markdown(rows: list[dict], stores: list[str], command: str) -> str:
    adaptive = [r for r in rows if get_method(r["method"]).adaptive]
    fixed = [r for r in rows if not get_method(r["method"]).adaptive]
    lines = ["# Anatomy of the wall crossings", "",
             f"Stores {', '.join(f'`{s}`' for s in stores)}: the drops that failed by a wall crossing "
             f"(reason `{WALL}`).", ""]
    if adaptive:
        lines += ["## Adaptive methods", ""] + _adaptive_section(adaptive) + [""]
    if fixed:
        lines += ["## Fixed step", ""] + _fixed_section(fixed) + [""]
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
        failed = [r for r in Store(store).records() if r.reason == WALL and float(r.h_over_d) == args.h]
        records += sorted(failed, key=lambda r: r.seed)[:args.limit]
    if not records:
        print(f"no {WALL} drops at h/D = {args.h:g} in {', '.join(args.store)}", file=sys.stderr)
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
