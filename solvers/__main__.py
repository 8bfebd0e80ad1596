"""Command line: `python -m solvers tables ...` runs an ensemble and writes Tables III-IV; `report` only tables.

Bad input gives a one-line message on stderr and exit status 2; Ctrl-C keeps
every finished drop (re-run the same command to resume) and exits 130, SIGTERM
likewise with 143.
"""
from __future__ import annotations

import argparse
import math
import shlex
import sys
from pathlib import Path

PAPER_H = "inf,70,30,10,6.5,5,3.5,2.5,1.5,1,0.75"
# the experiments' h = 2 mm (paper, Sec. II): an extra row, not in the paper's Table IV
EXPERIMENT_H = "1.77"
PRESETS = {
    "paper": {"n_particles": 700, "h_over_d": PAPER_H + "," + EXPERIMENT_H, "seeds": 30, "method": "ode113", "rtol": 1e-3,
              "atol": 1e-6, "dt": None, "t_max": 3920.0, "sensitivity": True},
    # the README's main job: the same code path, small enough for a few minutes on 2 cores
    "smoke": {"n_particles": 700, "h_over_d": "inf,5,1", "seeds": 4, "method": "ode113", "rtol": 1e-3,
              "atol": 1e-6, "dt": None, "t_max": 1500.0, "sensitivity": False},
}


class UsageError(Exception):
    pass


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: the drops in flight stop, the finished ones stay in the store."""


def _on_sigterm(signum, frame):
    raise Terminated()


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise UsageError(message)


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
        out.append(v)
    if not out:
        raise UsageError("--h-over-d: give at least one value")
    return out


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="python -m solvers", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    t = sub.add_parser("tables", help="run an ensemble (resumable) and write Tables III-IV and figures")
    t.add_argument("--preset", choices=sorted(PRESETS), default="smoke")
    t.add_argument("--n-particles", type=int)
    t.add_argument("--h-over-d", help="comma list, inf allowed (paper: %s)" % PAPER_H)
    t.add_argument("--seeds", type=int, help="number of configurations (seeds 0..S-1)")
    t.add_argument("--method")
    t.add_argument("--rtol", type=float)
    t.add_argument("--atol", type=float)
    t.add_argument("--dt", type=float, help="step size for fixed-step methods (abm4)")
    t.add_argument("--t-max", type=float, help="T_k in tau (paper: 3920)")
    t.add_argument("--out", type=Path, help="results store and report directory (default runs/<preset>)")
    t.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    t.add_argument("--scheduler", help="address of a dask.distributed scheduler to send the drops to")
    t.add_argument("--max-nfev", type=int, default=None, metavar="N",
                   help="evaluation budget per drop for adaptive methods: a drop that needs more fails with "
                        "reason max_nfev (default: none)")
    t.add_argument("--precision", choices=["float64", "mixed"], default="float64",
                   help="kernel arithmetic (mixed: float32 pair arithmetic on float-float coordinates)")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--snapshot-seeds", type=int, default=None, metavar="K",
                   help="store the positions at T - 100 tau, T, split and confirmation for seeds below K "
                        "(default 30; 0: none; ~0.1 MB per drop at N = 700)")
    t.add_argument("--sensitivity", action=argparse.BooleanOptionalAction, default=None,
                   help="also run the one-parameter detector variants (paper preset: on)")
    r = sub.add_parser("report", help="write Tables III-IV and figures from an existing store")
    r.add_argument("--out", type=Path, required=True, help="the results store directory")
    r.add_argument("--readme", type=Path, help="also rewrite the generated results block of this README")
    pic = sub.add_parser("pictures", help="draw broken drops of a store around T from their stored positions")
    pic.add_argument("--out", type=Path, required=True, help="the results store directory")
    pic.add_argument("--count", type=int, default=4, help="how many drops (spread over h/D)")
    pic.add_argument("--fragments", type=int, default=2, help="only drops that broke into at least this many")
    pic.add_argument("--key", action="append", help="draw this drop (its record's key); repeatable")
    pic.add_argument("--name", default="breakup_snapshots.png", help="file name of the picture in --out")
    return p


def _settings(args) -> dict:
    s = dict(PRESETS[args.preset])
    for name in ("n_particles", "h_over_d", "seeds", "method", "rtol", "atol", "dt", "t_max", "sensitivity"):
        v = getattr(args, name)
        if v is not None:
            s[name] = v
    from .integrators import SOLVERS

    if s["method"] not in SOLVERS:
        raise UsageError(f"--method must be one of {', '.join(SOLVERS)}; got {s['method']!r}")
    if not SOLVERS[s["method"]].adaptive:
        if args.rtol is not None or args.atol is not None:
            raise UsageError(f"--method {s['method']} is fixed-step: give --dt, not --rtol/--atol")
        s["rtol"] = s["atol"] = None
        if s["dt"] is None:
            raise UsageError(f"--method {s['method']} is fixed-step and needs --dt")
    elif args.dt is not None:
        raise UsageError(f"--method {s['method']} is adaptive: give --rtol/--atol, not --dt")
    for name in ("rtol", "atol", "dt", "t_max"):
        v = s[name]
        if v is not None and not (math.isfinite(v) and v > 0):
            raise UsageError(f"--{name.replace('_', '-')} must be a positive finite number, got {v!r}")
    for name in ("n_particles", "seeds"):
        if s[name] < 1:
            raise UsageError(f"--{name.replace('_', '-')} must be a positive integer, got {s[name]!r}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be a positive integer, got {args.workers!r}")
    s["h_values"] = _h_list(s["h_over_d"]) if isinstance(s["h_over_d"], str) else list(s["h_over_d"])
    return s


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = "python -m solvers " + " ".join(shlex.quote(a) for a in argv)
    try:
        args = build_parser().parse_args(argv)
        from .store import Store
        from .tables import write_report

        if args.command == "report":
            if not args.out.is_dir():
                raise UsageError(f"--out: {args.out} is not a results store directory")
            write_report(Store(args.out), args.out, command, readme=args.readme)
            print(f"tables and figures written to {args.out}")
            return 0
        if args.command == "pictures":
            from .pictures import draw, pick

            if not args.out.is_dir():
                raise UsageError(f"--out: {args.out} is not a results store directory")
            if args.count < 1:
                raise UsageError(f"--count must be a positive integer, got {args.count}")
            store = Store(args.out)
            records = store.records()
            if args.key:
                by_key = {r["key"]: r for r in records}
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
        from .ensemble import DaskExecutor, LocalExecutor, make_specs, run_ensemble

        out = args.out or Path("runs") / args.preset
        specs = make_specs(s["n_particles"], s["h_values"], s["seeds"], s["method"], s["rtol"], s["atol"],
                           s["dt"], s["t_max"], sensitivity=s["sensitivity"], precision=args.precision,
                           max_nfev=args.max_nfev,
                           **({} if args.snapshot_seeds is None else {"snapshot_seeds": args.snapshot_seeds}))
        executor = DaskExecutor(args.scheduler) if args.scheduler else LocalExecutor(args.workers)
        store = Store(out)
        print(f"{len(specs)} drops -> {out} ({s['method']}, N = {s['n_particles']}, h/D = {s['h_over_d']}, "
              f"{s['seeds']} seeds, T_k = {s['t_max']:g} tau)", file=sys.stderr)
        counts = run_ensemble(specs, store, executor, progress=not args.no_progress)
        print(f"ran {counts['ran']} drops ({counts['already']} already in the store); "
              f"{counts['broke']} broke, {counts['failed']} failed", file=sys.stderr)
        store.export_csv()
        write_report(store, out, command)
        print(f"tables and figures written to {out}")
        return 0
    except UsageError as exc:
        print(f"python -m solvers: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as exc:
        print(f"python -m solvers: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print("\ninterrupted: every finished drop is in the store; run the same command again to resume",
              file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    except Exception as exc:  # e.g. a worker process killed by the system: no traceback for the user
        print(f"python -m solvers: failed: {exc.__class__.__name__}: {exc} (finished drops are kept in the "
              "store; run the same command again to resume)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    import signal

    signal.signal(signal.SIGTERM, _on_sigterm)  # here, not in main(): main() is also called in-process
    sys.exit(main())
