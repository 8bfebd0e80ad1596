"""Command line: `tables` runs an ensemble and writes Tables III-IV and figures; `report` rewrites them from a store.

Bad input gives a one-line message on stderr and exit status 2; Ctrl-C keeps
every finished drop (re-run the same command to resume) and exits 130, SIGTERM
likewise with 143.  A run drained by SIGUSR1 (it starts no new drop and finishes
those in flight) writes its report and exits 75 (EX_TEMPFAIL: run it again to go
on), so scripts can tell it from a finished run (0).
"""
from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import traceback
from pathlib import Path

from .ensemble.spec import AUTO_MODEL, STARTS, UNIFORM_START
from .ensemble.store import Store, VIEW_FORMATS, is_store
from .study import BY_NAME, FAST_CELL
from .limits import MAX_DROPS, check_run
from .mobility import BACKENDS, DEFAULT_WALL_MODEL, POINT_SIZE, PRECISIONS, SIZES, WALL_MODELS
from .protocol import EXPERIMENT_H, PAPER_ATOL, PAPER_H, PAPER_N, PAPER_RTOL, PAPER_T_MAX
from .validation import InputError
from .cli_studies import add_study_parsers, compact_stores, legacy_argv, run_study_command
from .cli_common import (DRAINED,  # noqa: F401  (DRAINED: the exit status tests and users read from here)
                         PROG, Parser, UsageError, _check_workers, _dir_arg, _readme_file, _status, _writable_dir)
from .ensemble import DaskExecutor, LocalExecutor, SNAPSHOT_SEEDS, counts_line, make_specs, run_ensemble
from .integrators import METHODS
from .report import write_report
from .ensemble.store_settings import refuse_new_settings
from .breakup import MIN_VALID_N
from .report.movie import FORMATS, draw_movie, pick_drop
from .ensemble.status import store_status
from .report.pictures import draw, pick


# a preset names no tolerance: its method's default control is the paper's (protocol.py)
PRESETS = {
    "paper": {"n_particles": PAPER_N, "h_over_d": PAPER_H + "," + EXPERIMENT_H, "seeds": 30, "method": "ode113",
              "t_max": PAPER_T_MAX, "sensitivity": True},
    # the paper's scenes at the cheapest setting the statistical study shows equivalent (study.FAST_CELL),
    # without the detector variants, the wall model by the ladder's rule
    "fast": {"n_particles": PAPER_N, "h_over_d": PAPER_H + "," + EXPERIMENT_H, "seeds": 30, "cell": FAST_CELL,
             "t_max": PAPER_T_MAX, "sensitivity": False, "model": AUTO_MODEL},
    # the README's main job: the same code path, small enough for a few minutes on 2 cores
    "smoke": {"n_particles": PAPER_N, "h_over_d": "inf,5,1", "seeds": 4, "method": "ode113", "t_max": 1500.0,
              "sensitivity": False},
}


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: the drops in flight stop, the finished ones stay in the store."""


def _on_sigterm(signum, frame):
    raise Terminated()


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


def _store_input(sp) -> None:
    """The store a command reads (report, movie, pictures, status): positional, or --out as before."""
    sp.add_argument("store", nargs="?", type=_dir_arg, help="the results store directory")
    sp.add_argument("--out", type=_dir_arg, dest="out_alias", help="the same store, as an option")


def _the_store(args) -> Path:
    """The one store asked, refused in one line unless it is a store (before anything is written to it)."""
    given = list(dict.fromkeys(p for p in (args.store, args.out_alias) if p is not None))
    if not given:
        raise UsageError(f"{args.command}: give the results store directory, e.g. "
                         f"python -m solvers {args.command} runs/smoke")
    if len(given) > 1:
        raise UsageError(f"{args.command}: two stores given ({given[0]} and --out {given[1]}); give one")
    if not is_store(given[0]):
        raise UsageError(f"{given[0]} is not a results store (no drops/ folder and no records.parquet): give a "
                         "directory a run wrote")
    return given[0]


def build_parser() -> argparse.ArgumentParser:
    smoke = PRESETS["smoke"]
    p = Parser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    t = sub.add_parser("tables", help="run an ensemble (resumable) and write Tables III-IV and figures",
                       description="Run every drop not yet in the store (resumable), then write Tables III-IV, "
                                   "fits and figures. Options left out take the preset's value.")
    t.add_argument("--preset", choices=sorted(PRESETS), default="smoke",
                   help="settings to start from: smoke (N = %d, h/D = %s, %d seeds, T_k = %g; a few minutes), "
                        "paper (the paper's protocol: N = 700, 11 h/D plus 1.77, 30 seeds, T_k = 3920, detector "
                        "variants on) or fast (the paper's scenes at the cheapest setting the statistical study shows "
                        "equivalent, %s, no detector variants, --model auto) (default: smoke)"
                        % (smoke["n_particles"], smoke["h_over_d"], smoke["seeds"], smoke["t_max"], FAST_CELL))
    t.add_argument("--n-particles", type=int, metavar="N", help="particles per drop (default: %d)" % smoke["n_particles"])
    t.add_argument("--h-over-d", metavar="LIST",
                   help="comma list of distances from the wall in D, inf for no wall (paper: %s)" % PAPER_H)
    t.add_argument("--seeds", type=int, metavar="S", help="number of configurations, seeds 0..S-1")
    t.add_argument("--method", metavar="NAME",
                   help="integrator: %s (default: %s)" % (", ".join(METHODS), smoke["method"]))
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
    t.add_argument("--no-progress", action="store_true", help="no progress bar (for logs and batch jobs)")
    t.add_argument("--backend", choices=tuple(BACKENDS), default="cpu",
                   help="where the velocity sums run: cpu (Numba, this machine's cores) or cuda (an NVIDIA GPU, "
                        "needs the [cuda] extra) (default: cpu)")
    t.add_argument("--snapshot-seeds", type=int, default=None, metavar="K",
                   help="store the positions at T - 100 tau, T, split and confirmation for seeds below K "
                        "(default: %d; 0: none)" % SNAPSHOT_SEEDS)
    t.add_argument("--model", choices=[*WALL_MODELS, AUTO_MODEL], default=None,
                   help="the wall model (the model ladder, README 'Which model a scene needs'): blake (full images, "
                        "the paper's), drift (the images' field linearised at the body centre), none (no images), "
                        "or auto (the cheapest the ladder's verdict allows at each h/D, solvers/ladder.py; recorded "
                        "per drop) (default: %s; the fast preset: auto)" % DEFAULT_WALL_MODEL)
    t.add_argument("--size", choices=SIZES, default=POINT_SIZE,
                   help="point forces (the paper's model) or finite-size spheres (RPY, beside the wall Swan & Brady) "
                        "of the paper's radius rules: I (N (d/D)^3 = 0.1) or II (d = 25 um in D = 1.13 mm); "
                        "README 'Finite size' (default: %(default)s)")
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
    r = sub.add_parser("report", help="write Tables III-IV and figures from an existing store",
                       description="Rewrite the tables, fits and figures of a store without running any drop.")
    _store_input(r)
    r.add_argument("--readme", type=Path, help="also rewrite the generated results block of this README")
    r.add_argument("--format", choices=VIEW_FORMATS, default=None,
                   help="also write every drop as one flat table beside the report: drops.csv or drops.parquet "
                        "(default: none; the store is its records, and load_store reads them)")
    add_study_parsers(sub)
    mov = sub.add_parser("movie", help="draw a drop breaking up (GIF or MP4) from its stored trajectory",
                         description="One drop of a store that kept its trajectory (tables --trajectory-seeds), "
                                     "drawn frame by frame from the stored positions: the wall, the body's "
                                     "fragments coloured, the tail grey.")
    _store_input(mov)
    mov.add_argument("--key", help="the drop (its record's key); default: the first drop with a trajectory")
    mov.add_argument("--seed", type=int, help="or the drop of this seed ...")
    mov.add_argument("--h-over-d", type=float, help="... at this h/D")
    mov.add_argument("--name", default="breakup.gif", help="file name in --out, .gif or .mp4 (default: breakup.gif)")
    mov.add_argument("--fps", type=int, default=12, help="frames per second (default: 12)")
    stp = sub.add_parser("status", help="what a store holds: drops done, failed, in flight, set aside, its settings",
                         description="Counts of a results store, read without changing it: finished drops "
                                     "(broken, unbroken by T_k, failed), drops in flight (live claims), records "
                                     "set aside in corrupt/, and the store's settings.")
    _store_input(stp)
    pic = sub.add_parser("pictures", help="draw broken drops of a store around T from their stored positions")
    _store_input(pic)
    pic.add_argument("--count", type=int, default=4, help="how many drops, spread over h/D (default: 4)")
    pic.add_argument("--fragments", type=int, default=2,
                     help="only drops that broke into at least this many fragments (default: 2)")
    pic.add_argument("--key", action="append", help="draw this drop (its record's key); repeatable")
    pic.add_argument("--name", default="breakup_snapshots.png",
                     help="file name of the picture in --out (default: breakup_snapshots.png)")
    cmp = sub.add_parser("compact", help="fold a finished store's per-drop files into records.parquet and "
                                         "snapshots.npz, verified bit for bit before any file is removed",
                         description="Write every record into one zstd Parquet and every stored position into "
                                     "one npz, read both back and compare each record and array with its "
                                     "per-drop file, and only then remove the per-drop files. The store reads, "
                                     "reports and resumes as before; drops run later land as per-drop files "
                                     "until it is compacted again.")
    cmp.add_argument("stores", nargs="+", type=Path, metavar="STORE",
                     help="results store directories, or a study's root (every store in it)")
    return p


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


MAX_PICTURES = 24  # drops drawn in one picture: more is not a picture anyone can read
PICTURE_FORMATS = (".png", ".pdf", ".svg", ".jpg")


def _picture_name(name: str) -> None:
    """--name is a plain file name in the store, with a format matplotlib writes."""
    if not name or Path(name).name != name or name in (".", ".."):
        raise UsageError(f"--name must be a plain file name inside --out (no directories), got {name!r}")
    if Path(name).suffix.lower() not in PICTURE_FORMATS:
        raise UsageError(f"--name must end in one of {', '.join(PICTURE_FORMATS)}, got {name!r}")


def _flag(option: str) -> str:
    return "--" + option.replace("_", "-")


def _settings(args) -> dict:
    s = dict(PRESETS[args.preset])
    s.setdefault("precision", "float64")
    s.setdefault("model", DEFAULT_WALL_MODEL)
    cell = None
    if "cell" in s:  # a preset that names a study cell takes its method, tolerance and precision

        cell = BY_NAME[s.pop("cell")]
        s["method"], s["precision"] = cell.method, cell.precision
    for name in ("n_particles", "h_over_d", "seeds", "method", "t_max", "sensitivity", "precision", "model"):
        v = getattr(args, name)
        if v is not None:
            s[name] = v
    if s["method"] not in METHODS:
        raise UsageError(f"--method must be one of {', '.join(METHODS)}; got {s['method']!r}")
    # the one rule (Method.control_from), spelt as flags; its InputError is the user's to fix (exit 2)
    s["control"] = METHODS[s["method"]].control_from(_flag, rtol=args.rtol, atol=args.atol, dt=args.dt,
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


def main(argv=None) -> int:
    """The command line: one line on stderr for every refusal, failure or warning."""
    import warnings

    with warnings.catch_warnings():
        seen: set = set()

        def one_line(message, category, filename, lineno, file=None, line=None):  # no source path, once each
            text = f"{PROG}: note: {category.__name__}: {message}"
            if text not in seen:
                seen.add(text)
                print(text, file=sys.stderr)

        warnings.showwarning = one_line
        rc = _main(argv)
    try:
        sys.stdout.flush()  # here, not at exit: a closed pipe is then ours to handle
    except BrokenPipeError:
        return _closed_pipe()
    return rc


def _closed_pipe() -> int:
    """The reader stopped reading (| head, | true): as CLI tools do, stop quietly with 128 + SIGPIPE."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # nothing left to flush at exit
    except (OSError, ValueError):
        pass
    return 141


def _negative_values(argv: list[str]) -> list[str]:
    """--h-over-d -inf as --h-over-d=-inf: argparse reads a value that starts with '-' and is not a plain
    negative number as the next option, and would answer "expected one argument"; joined, the value reaches
    the option's own check, which says what is wrong with it."""
    out: list[str] = []
    for a in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and a[:1] == "-" and a[1:2] not in ("-", "") \
                and (a[1:2].isdigit() or a[1:2] == "." or a[1:].lower().startswith(("inf", "nan"))):
            out[-1] = f"{out[-1]}={a}"
        else:
            out.append(a)
    return out


def _main(argv=None) -> int:
    argv = _negative_values(sys.argv[1:] if argv is None else list(argv))
    command = PROG + " " + " ".join(shlex.quote(a) for a in argv)
    try:
        args = build_parser().parse_args(legacy_argv(argv))  # the command as typed stays in the provenance

        if args.command in ("report", "movie", "status", "pictures"):
            args.out = _the_store(args)
        _check_workers(getattr(args, "workers", None))
        if args.command == "report":
            _writable_dir(args.out, "--out")
            _readme_file(args.readme)
            store = Store(args.out)
            if args.format is not None:
                print(f"table of every drop written to {store.export(args.format)}")
            report = write_report(store, args.out, command, readme=args.readme)
            print(f"tables and figures written to {args.out}")
            _say_missing(report, args.out)
            return 0
        if args.command == "study":
            return run_study_command(args, command)
        if args.command == "movie":
            if not args.name or Path(args.name).name != args.name or Path(args.name).suffix.lower() not in FORMATS:
                raise UsageError(f"--name must be a plain file name ending in {' or '.join(FORMATS)}, got {args.name!r}")
            if not 1 <= args.fps <= 60:
                raise UsageError(f"--fps must be between 1 and 60, got {args.fps}")
            _writable_dir(args.out, "--out")
            store = Store(args.out)
            rec = pick_drop(store.records(), args.key, args.seed, args.h_over_d)
            print(f"movie written to {draw_movie(store, rec, args.out / args.name, args.fps)}")
            return 0
        if args.command == "compact":
            return compact_stores(args.stores)
        if args.command == "status":
            print(store_status(args.out))
            return 0
        if args.command == "pictures":
            if not 1 <= args.count <= MAX_PICTURES:
                raise UsageError(f"--count must be between 1 and {MAX_PICTURES} (drops in one picture), got {args.count}")
            if args.fragments < 2:
                raise UsageError(f"--fragments must be at least 2 (a break-up has two fragments or more), "
                                 f"got {args.fragments}")
            _picture_name(args.name)
            _writable_dir(args.out, "--out")
            store = Store(args.out)
            records = store.records()
            if args.key:
                by_key = {r.key: r for r in records}
                missing = [k for k in args.key if k not in by_key]
                if missing:
                    raise UsageError(f"--key: {', '.join(missing)} not in {args.out}")
                chosen = [by_key[k] for k in args.key]
            else:
                chosen = pick(records, args.count, args.fragments)
            if not chosen:
                raise UsageError(f"--out: {args.out} holds no broken drops with stored snapshots to draw")
            print(f"pictures written to {draw(store, chosen, args.out, command, args.name)}")
            return 0
        s = _settings(args)

        out = args.out or Path("runs") / args.preset
        _writable_dir(out, "--out")
        specs = make_specs(s["n_particles"], s["h_values"], s["seeds"], s["method"], s["control"], s["t_max"],
                           sensitivity=s["sensitivity"], precision=s["precision"], backend=args.backend,
                           check_device=not args.scheduler, trajectory_seeds=_seed_list(args.trajectory_seeds),
                           model=s["model"], size=args.size, start=args.start,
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
    except (UsageError, InputError) as exc:  # bad input or environment: the user can fix it
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return _closed_pipe()
    except OSError as exc:  # the environment (a full disk, a read-only store, a name too long): one line
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"{PROG}: error: {exc.strerror or exc}{where} (finished drops are kept in the store)", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print("\ninterrupted: every finished drop is in the store; run the same command again to resume",
              file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    except Exception as exc:  # a defect, or e.g. a worker killed by the system: one line, no traceback
        where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        at = f" at {Path(where.filename).name}:{where.lineno}" if where else ""
        print(f"{PROG}: failed: {exc.__class__.__name__}: {exc}{at} (an internal failure, not your input: "
              "finished drops are kept in the store, so run the same command again to resume; please report it with "
              "the command)", file=sys.stderr)
        return 1


def cli() -> None:
    """The entry point of `python -m solvers` and of the `suspension-drops` console script."""
    import signal

    signal.signal(signal.SIGTERM, _on_sigterm)  # here, not in main(): main() is also called in-process
    sys.exit(main())


if __name__ == "__main__":
    cli()
