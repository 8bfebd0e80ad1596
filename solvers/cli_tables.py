"""The main job, `tables`: its presets, its options and its run (every drop not yet in the store, then
Tables III-IV and the figures)."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .breakup import MIN_VALID_N
from .cli_common import UsageError, _dir_arg, _status, _writable_dir
from .ensemble import DaskExecutor, LocalExecutor, SNAPSHOT_SEEDS, counts_line, make_specs, run_ensemble
from .ensemble.spec import AUTO_MODEL, STARTS, UNIFORM_START
from .ensemble.store import Store
from .ensemble.store_settings import refuse_new_settings
from .integrators import METHODS, get_method
from .limits import MAX_DROPS, check_run
from .validation import InputError
from .mobility import (BACKENDS, DEFAULT_WALL_MODEL, POINT_SIZE, PRECISIONS, SIZES, SUMS, WALL_MODELS, Sums,
                       has_reciprocal_sum, model_for)
from .protocol import EXPERIMENT_H, PAPER_ATOL, PAPER_H, PAPER_N, PAPER_RTOL, PAPER_T_MAX
from .report import write_report
from .studies.work_precision.cells import BY_NAME, FAST_CELL, PAPER_PRESET_CELL


# a preset names no tolerance: its method's default control is the paper's (protocol.py)
PRESETS = {
    # the paper's protocol in the arithmetic the statistical study showed equivalent (study.PAPER_PRESET_CELL)
    "paper": {"n_particles": PAPER_N, "h_over_d": PAPER_H + "," + EXPERIMENT_H, "seeds": 30,
              "cell": PAPER_PRESET_CELL,
              "t_max": PAPER_T_MAX, "sensitivity": True},
    # the paper's scenes at the cheapest setting the statistical study shows equivalent (study.FAST_CELL),
    # without the detector variants, the wall model by the ladder's rule
    "fast": {"n_particles": PAPER_N, "h_over_d": PAPER_H + "," + EXPERIMENT_H, "seeds": 30, "cell": FAST_CELL,
             "t_max": PAPER_T_MAX, "sensitivity": False, "model": AUTO_MODEL},
    # the README's main job: the same code path, small enough for a few minutes on 2 cores
    "smoke": {"n_particles": PAPER_N, "h_over_d": "inf,5,1", "seeds": 4, "method": "ode113", "t_max": 1500.0,
              "sensitivity": False},
}



def _h_list(text: str) -> list[float]:
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            v = float(part)
        except ValueError:
            raise UsageError(f"--h-over-d: {part!r} is not a number (use a comma list such as inf,5,1)") from None
        if math.isnan(v) or v <= 0.5:
            raise UsageError(f"--h-over-d: {part} must be > 0.5 (drop clear of the wall) or inf")
        if v in out:  # 5,5 or inf,1e400: one row each, said once
            print(f"note: --h-over-d: {part} repeats h/D = {v:g}; it is run once", file=sys.stderr)
            continue
        out.append(v)
    if not out:
        raise UsageError("--h-over-d: give at least one value")
    return out



def _seed_list(text: str | None) -> list[int]:
    if not text:
        return []
    try:
        seeds = [int(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--trajectory-seeds: {text!r} is not a comma list of seeds") from None
    if any(k < 0 for k in seeds):
        raise UsageError(f"--trajectory-seeds: seeds are >= 0, got {text}")
    return seeds



def _flag(option: str) -> str:
    return "--" + option.replace("_", "-")


def _settings(args) -> dict:
    s = dict(PRESETS[args.preset])
    s.setdefault("precision", "float64")
    s.setdefault("model", DEFAULT_WALL_MODEL)
    cell = None
    if "cell" in s:  # a preset that names a study cell takes its method, tolerance, precision and sums
        cell = BY_NAME[s.pop("cell")]
        s["method"], s["precision"], s["sums"] = cell.method, cell.precision, cell.sums
    s.setdefault("sums", Sums.ORDERED.value)
    for name in ("n_particles", "h_over_d", "seeds", "method", "t_max", "sensitivity", "precision", "model", "sums"):
        v = getattr(args, name)
        if v is not None:
            s[name] = v
    try:
        method = get_method(s["method"])
    except InputError as exc:  # an unknown name, or a plugin that failed: its one line, as the flag's
        raise UsageError(f"--{exc}" if str(exc).startswith("method") else f"--method {exc}") from None
    # the one rule (Method.control_from), spelt as flags; its InputError is the user's to fix (exit 2)
    s["control"] = method.control_from(_flag, rtol=args.rtol, atol=args.atol, dt=args.dt,
                                                     max_nfev=args.max_nfev)
    if cell is not None and s["method"] == cell.method and not any(
            v is not None for v in (args.rtol, args.atol, args.dt, args.max_nfev)):
        s["control"] = cell.control
    v = s["t_max"]
    if not (math.isfinite(v) and v > 0):
        raise UsageError(f"--t-max must be a positive finite number, got {v!r}")
    for name in ("n_particles", "seeds"):
        if s[name] < 1:
            raise UsageError(f"--{name.replace('_', '-')} must be a positive integer, got {s[name]!r}")
    # a cell's wall sum was judged in its precision on its backend (another backend sums in another order: another
    # arithmetic, not judged), and exists only where has_reciprocal_sum says: a run outside any of them takes the
    # default order unless it names one
    if cell is not None and args.sums is None:
        model = model_for(DEFAULT_WALL_MODEL, args.size, s["n_particles"])
        if (s["precision"] != cell.precision or args.backend != cell.backend
                or not has_reciprocal_sum(model, args.backend)):
            s["sums"] = Sums.ORDERED.value
    s["h_values"] = _h_list(s["h_over_d"]) if isinstance(s["h_over_d"], str) else list(s["h_over_d"])
    if args.scheduler and args.workers is not None:
        raise UsageError("--workers sets local processes and is not used with --scheduler: give the Dask workers "
                         "their processes where they start (dask worker ADDRESS --nworkers K --nthreads 1)")
    check_run(s["n_particles"], s["t_max"], s["control"], s["seeds"] * len(s["h_values"]), args.allow_large,
              _flag)
    return s


def _say_missing(report: dict, out: Path) -> None:
    if report.get("missing"):
        print(f"note: {len(report['missing'])} record(s) in {out / 'corrupt'} could not be read; their drops are "
              "missing from the tables: run the same tables command again to recompute them", file=sys.stderr)



def add_tables_parser(sub) -> None:
    smoke = PRESETS["smoke"]
    t = sub.add_parser("tables", help="run an ensemble (resumable) and write Tables III-IV and figures",
                       description="Run every drop not yet in the store (resumable), then write Tables III-IV, "
                                   "fits and figures. Options left out take the preset's value.")
    t.add_argument("--preset", choices=sorted(PRESETS), default="smoke",
                   help="settings to start from: smoke (N = %d, h/D = %s, %d seeds, T_k = %g; a few minutes), "
                        "paper (the paper's protocol: N = 700, 11 h/D plus 1.77, 30 seeds, T_k = 3920, detector "
                        "variants on, in the arithmetic the statistical study shows equivalent, %s) or fast (the "
                        "paper's scenes at the cheapest setting the statistical study shows equivalent, %s, no "
                        "detector variants, --model auto) (default: smoke)"
                        % (smoke["n_particles"], smoke["h_over_d"], smoke["seeds"], smoke["t_max"], PAPER_PRESET_CELL,
                           FAST_CELL))
    t.add_argument("--n-particles", type=int, metavar="N", help="particles per drop (default: %d)" % smoke["n_particles"])
    t.add_argument("--h-over-d", metavar="LIST",
                   help="comma list of distances from the wall in D, inf for no wall (paper: %s)" % PAPER_H)
    t.add_argument("--seeds", type=int, metavar="S", help="number of configurations, seeds 0..S-1")
    t.add_argument("--method", metavar="NAME",
                   help="integrator: %s, a plugin's name, or package.module:Class (an OdeSolver subclass) "
                        "(default: %s)" % (", ".join(METHODS), smoke["method"]))
    t.add_argument("--rtol", type=float, help="relative tolerance, adaptive methods (default: %g)" % PAPER_RTOL)
    t.add_argument("--atol", type=float, help="absolute tolerance, adaptive methods (default: %g)" % PAPER_ATOL)
    t.add_argument("--dt", type=float, help="step size in tau, fixed-step methods (abm4); required there")
    t.add_argument("--t-max", type=float, help="T_k in tau: a drop unbroken by then counts as no break-up "
                                               "(default: smoke %g, paper %g)" % (smoke["t_max"], PAPER_T_MAX))
    t.add_argument("--out", type=_dir_arg, help="results store and report directory (default: runs/<preset>)")
    t.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    t.add_argument("--scheduler", metavar="ADDRESS",
                   help="send the drops to this dask.distributed scheduler (needs the [dask] extra)")
    t.add_argument("--max-nfev", type=int, default=None, metavar="N",
                   help="evaluation budget per drop for adaptive methods: a drop that needs more fails with "
                        "reason max_nfev (default: none)")
    t.add_argument("--precision", choices=PRECISIONS, default=None,
                   help="kernel arithmetic (mixed: float32 pair arithmetic on float-float coordinates) "
                        "(default: float64; the fast preset's cell's)")
    t.add_argument("--sums", choices=SUMS, default=None,
                   help="how the wall sum visits the pairs: ordered (every ordered pair, every stored drop's), "
                        "reciprocal (each unordered pair once, both terms from one pass: about half the work; "
                        "point forces with full images, on the cpu or cuda backend; another rounding, so another "
                        "drop) or tiles "
                        "(mixed precision only: float32 tiles in free space too, another free-space drop) "
                        "(default: ordered; the paper and fast presets: their cell's, for point forces on the CPU in "
                        "its precision)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar (for logs and batch jobs)")
    t.add_argument("--backend", metavar="NAME", default="cpu",
                   help="where the velocity sums run: cpu (Numba, this machine's cores), cuda (an NVIDIA GPU, "
                        "needs the [cuda] extra), a plugin's name or package.module:Class (registered: %s) "
                        "(default: cpu)" % ", ".join(BACKENDS))
    t.add_argument("--snapshot-seeds", type=int, default=None, metavar="K",
                   help="store the positions at T - 100 tau, T, split and confirmation for seeds below K "
                        "(default: %d; 0: none)" % SNAPSHOT_SEEDS)
    t.add_argument("--model", choices=[*WALL_MODELS, AUTO_MODEL], default=None,
                   help="the wall model (the model ladder, docs/model_ladder.md): blake (full images, "
                        "the paper's), drift (the images' field linearised at the body centre), none (no images), "
                        "or auto (the cheapest the ladder's verdict allows at each h/D, solvers/ladder.py; recorded "
                        "per drop) (default: %s; the fast preset: auto)" % DEFAULT_WALL_MODEL)
    t.add_argument("--size", choices=SIZES, default=POINT_SIZE,
                   help="point forces (the paper's model) or finite-size spheres (RPY, beside the wall Swan & Brady) "
                        "of the paper's radius rules: I (N (d/D)^3 = 0.1) or II (d = 25 um in D = 1.13 mm); "
                        "docs/finite_size.md (default: %(default)s)")
    t.add_argument("--start", choices=STARTS, default=UNIFORM_START,
                   help="the initial cloud: uniform (the paper's points, spheres overlapping where they fall) or hard "
                        "(spheres only: no two centres closer than 2a, random sequential addition) "
                        "(default: %(default)s)")
    t.add_argument("--trajectory-seeds", metavar="LIST",
                   help="comma list of seeds whose drops also keep their positions every 4 tau, for "
                        "`movie` (about 1 MB a drop at N = 700) (default: none)")
    t.add_argument("--allow-large", action="store_true",
                   help="run even above the limit on one drop's estimated time, a week of one core (solvers/limits.py; "
                        "the drops of one run stay capped at %d)" % MAX_DROPS)
    t.add_argument("--sensitivity", action=argparse.BooleanOptionalAction, default=None,
                   help="also run the one-parameter detector variants (default: on for paper, off for smoke)")


def run_tables(args, command: str) -> int:
    """The main job: run every drop not yet in the store, then write its tables and figures."""
    s = _settings(args)

    out = args.out or Path("runs") / args.preset
    _writable_dir(out, "--out")
    specs = make_specs(s["n_particles"], s["h_values"], s["seeds"], s["method"], s["control"], s["t_max"],
                       sensitivity=s["sensitivity"], precision=s["precision"], backend=args.backend,
                       check_device=not args.scheduler, trajectory_seeds=_seed_list(args.trajectory_seeds),
                       model=s["model"], size=args.size, start=args.start, sums=s["sums"],
                       **({} if args.snapshot_seeds is None else {"snapshot_seeds": args.snapshot_seeds}))
    executor = DaskExecutor(args.scheduler) if args.scheduler else LocalExecutor(args.workers)
    store = Store(out)

    refuse_new_settings(store, specs)
    done = store.finished_keys()
    kept_none = sorted({s.scene.seed for s in specs if s.trajectory_every and s.key in done})
    if kept_none:
        print(f"note: --trajectory-seeds {','.join(map(str, kept_none))}: those drops are already in the store and "
              "are not rerun, so they keep no trajectory (delete their records, drops/<key>.json, to recompute "
              "them with one)", file=sys.stderr)

    if s["n_particles"] < MIN_VALID_N:
        print(f"note: the break-up detector is valid for N >= {MIN_VALID_N}; at N = {s['n_particles']} "
              "the sampling noise of its bending amplitude reaches half its threshold, so T is noise-dominated",
              file=sys.stderr)
    first = specs[0]
    body = "point forces" if first.size == POINT_SIZE else f"spheres {first.size}"
    start = f", {args.start} start" if args.start != UNIFORM_START else ""
    print(f"{len(specs)} drops -> {out} ({s['method']}, {s['precision']} precision, wall model {s['model']}, "
          f"{body}{start}, N = {s['n_particles']}, h/D = {s['h_over_d']}, {s['seeds']} seeds, "
          f"T_k = {s['t_max']:g} tau)", file=sys.stderr)
    counts = run_ensemble(specs, store, executor, progress=not args.no_progress)
    print(counts_line(counts), file=sys.stderr)
    report = write_report(store, out, command)
    print(f"tables and figures written to {out}")
    _say_missing(report, out)
    return _status(counts)
