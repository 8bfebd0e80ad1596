"""Bit-identity of a code change: stored drops rerun, and every method fingerprinted, before against after.

    python bench/rerun_identical.py --store results/ensemble_300 --store results/statistics/abm4_dt0.2_mixed \
        --per-store 2 [--fingerprint-out fp.json] [--fingerprint-against fp_before.json]

A refactor that leaves the arithmetic alone must leave every trajectory bit for
bit as it was.  Two checks, both on this machine (another CPU rounds differently:
the study's drops are rerun in their own arithmetic on any AVX2 host with
SUSPENSION_DROPS_TARGET=zen1-avx2 in the environment, solvers/_jit.py):

- stored drops: the --per-store cheapest drops of each store are rerun from
  their records' settings and written to a scratch store; every field of the
  new record and every stored position (npz) must equal the old one exactly,
  apart from the timing fields and the code version (VOLATILE);
- fingerprints: every registered method integrates a small wall scene with
  dense samples; the SHA-256 of the sample times, the samples, the final state
  and the counters, per method, is written (--fingerprint-out) or compared with
  one written by the code before the change (--fingerprint-against).

Writes results/evidence/refactor_identity.md and .json; exit status 1 if anything differs.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import shlex
import sys
import tempfile
from pathlib import Path

import solvers  # noqa: F401  (before NumPy: a store target in the environment must precede it)
import numpy as np

from solvers.ensemble.record import VOLATILE_FIELDS as VOLATILE  # the fields a rerun may change

RESULTS = Path(__file__).resolve().parent.parent / "results" / "evidence"  # development evidence, not science
# one small wall scene, every method, samples every 2 tau: a cheap trace of each method's arithmetic
FINGERPRINT_SCENE = {"n_particles": 40, "h_over_d": 1.5, "seed": 3, "t_max": 60.0}
FINGERPRINT_RUNS = (
    ("ode113", "float64", {"rtol": 1e-3, "atol": 1e-6}),
    ("ode113", "mixed", {"rtol": 1e-3, "atol": 1e-6}),
    ("vode-adams", "float64", {"rtol": 1e-3, "atol": 1e-6}),
    ("vode-adams", "mixed", {"rtol": 1e-2, "atol": 1e-5}),
    ("lsoda", "float64", {"rtol": 1e-3, "atol": 1e-6}),
    ("dop853", "float64", {"rtol": 1e-6, "atol": 1e-9}),
    ("abm4", "float64", {"dt": 0.25}),
    ("abm4", "mixed", {"dt": 0.5}),
)


def _cheapest(records: list[dict], k: int, made_in: str | None = None) -> list[dict]:
    """The k cheapest drops this process can remake: made in its arithmetic, or in one the record does not
    name; with made_in, only those made in that one."""
    from solvers.ensemble import DropRecord
    from solvers.provenance import can_remake

    typed = [(r, DropRecord.from_json(r)) for r in records]
    records = [r for r, t in typed if (can_remake(t) if made_in is None else t.arithmetic == made_in)]
    return sorted(records, key=lambda r: (r.get("nfev") or 0, r["key"]))[:k]


def rerun_store(root: Path, per_store: int, keys: tuple[str, ...] = (), made_in: tuple[str, ...] = ()) -> list[dict]:
    """Rerun the per_store cheapest drops of the store (of each arithmetic in made_in, where it names some),
    or, where keys are given, the drops whose key starts so."""
    from solvers.ensemble import DropRecord, DropSpec, Store, run_drop

    old = Store(root)
    if keys:
        chosen = [r for r in old.stored() if r["key"].startswith(tuple(keys))]
    else:
        chosen = [r for m in (made_in or (None,)) for r in _cheapest(old.stored(), per_store, m)]
    if keys and not chosen:
        raise SystemExit(f"no drop in {root} has a key starting with {', '.join(keys)}")
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        new = Store(scratch)
        for rec in chosen:
            typed = DropRecord.from_json(rec)
            spec = DropSpec.from_record(typed)
            if typed.snapshots_file is not None:
                spec = dataclasses.replace(spec, keep_snapshots=True)
            new.write(run_drop(spec))
            again = json.loads(new.path(rec["key"]).read_text())
            fields = sorted((set(rec) | set(again)) - set(VOLATILE))
            differ = [f for f in fields if rec.get(f, "<absent>") != again.get(f, "<absent>")]
            before, after = old.snapshots(typed), new.snapshots(DropRecord.from_json(again))
            if (before is None) != (after is None):
                differ.append("snapshots (present in one only)")
            elif before is not None:
                for label in sorted(set(before) | set(after)):
                    a, b = before.get(label), after.get(label)
                    if a is None or b is None or a[0] != b[0] or not np.array_equal(a[1], b[1]):
                        differ.append(f"snapshot {label}")
            rows.append({"store": str(root), "key": rec["key"], "method": rec["method"], "made_in": typed.arithmetic,
                         "nfev": rec.get("nfev"), "fields": len(fields), "differ": differ})
            print(f"{rec['key']}: {'identical' if not differ else 'DIFFERS in ' + ', '.join(differ)}", flush=True)
    return rows


def fingerprints() -> dict[str, dict]:
    from solvers.integrators import integrate
    from solvers.scene import Scene

    scene = Scene(**FINGERPRINT_SCENE)
    samples = np.arange(0.0, scene.t_max + 1.0, 2.0)
    out = {}
    for method, precision, control in FINGERPRINT_RUNS:
        res = integrate(scene.rhs(precision), scene.y0(), (0.0, scene.t_max), method, t_eval=samples, **control)
        h = hashlib.sha256()
        for a in (res.t, res.y, res.y_final):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        counters = {"nfev": res.nfev, "nsteps": res.nsteps, "nfailed": res.nfailed, "status": res.status,
                    "reason": res.reason, "message": res.message, "t_final": res.t_final}
        h.update(json.dumps(counters, sort_keys=True).encode())
        out[f"{method}/{precision}/{json.dumps(control, sort_keys=True)}"] = {"sha256": h.hexdigest(), **counters}
    return out


def _blas_threads() -> str:
    import os

    return os.environ.get("OPENBLAS_NUM_THREADS", "OpenBLAS's default, one per core")


def main(argv=None) -> int:
    from solvers.provenance import arithmetic, markdown_footer, write_json

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--store", type=Path, action="append", default=[], help="a store whose drops to rerun")
    p.add_argument("--per-store", type=int, default=2, help="drops rerun per store, the cheapest (default: 2)")
    p.add_argument("--key", action="append", default=[],
                   help="rerun the drops whose key starts with this (repeatable) instead of the cheapest")
    p.add_argument("--made-in", action="append", default=[],
                   help="only drops made in this arithmetic (as a record names it: 'unrecorded' for records older "
                        "than the field, the store target, 'native on <cpu>'); repeatable: --per-store of each")
    p.add_argument("--fingerprint-out", type=Path, help="write this code's fingerprints here")
    p.add_argument("--fingerprint-against", type=Path, help="fingerprints written by the code before the change")
    p.add_argument("--name", default="refactor_identity", help="results/evidence/<name>.md and .json")
    args = p.parse_args(argv)
    command = "python bench/rerun_identical.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    rows = [row for root in args.store
            for row in rerun_store(root, args.per_store, tuple(args.key), tuple(args.made_in))]
    prints = fingerprints()
    if args.fingerprint_out:
        args.fingerprint_out.write_text(json.dumps(prints, indent=1))
    compared = []
    if args.fingerprint_against:
        before = json.loads(args.fingerprint_against.read_text())
        for name in sorted(set(before) | set(prints)):
            a, b = before.get(name, {}), prints.get(name, {})
            compared.append({"run": name, "identical": a.get("sha256") == b.get("sha256") is not None,
                             "nfev_before": a.get("nfev"), "nfev_after": b.get("nfev")})
    bad = [r for r in rows if r["differ"]] + [c for c in compared if not c["identical"]]
    lines = ["# Bit-identity: stored drops rerun by this process, methods fingerprinted", "",
             f"{len(rows)} stored drops rerun, {sum(not r['differ'] for r in rows)} identical in every field "
             f"but {', '.join(VOLATILE)} and in every stored position.", "",
             f"This process computes in: {arithmetic()}.", "",
             f"OpenBLAS threads in this process: {_blas_threads()} (the stored drops name none: spawned workers took "
             "OpenBLAS's default, one per core, until WORKER_BLAS_THREADS).", "",
             "| store | drop | method | made in | nfev | fields compared | result |", "|---|---|---|---|---:|---:|---|"]
    lines += [f"| {r['store']} | {r['key']} | {r['method']} | {r.get('made_in', '')} | {r['nfev']} | {r['fields']} | "
              f"{'identical' if not r['differ'] else 'differs: ' + ', '.join(r['differ'])} |" for r in rows]
    if compared:
        lines += ["", f"Fingerprints (N = {FINGERPRINT_SCENE['n_particles']}, h/D = {FINGERPRINT_SCENE['h_over_d']}, "
                  f"t = 0..{FINGERPRINT_SCENE['t_max']:g}, samples every 2 tau) against {args.fingerprint_against.name}:",
                  "", "| run | nfev before | nfev after | result |", "|---|---:|---:|---|"]
        lines += [f"| {c['run']} | {c['nfev_before']} | {c['nfev_after']} | "
                  f"{'identical' if c['identical'] else 'DIFFERS'} |" for c in compared]
    lines += ["", markdown_footer(command)]
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{args.name}.md").write_text("\n".join(lines) + "\n")
    write_json(RESULTS / f"{args.name}.json", {"drops": rows, "fingerprints": compared}, command)
    print(f"{'all identical' if not bad else f'{len(bad)} DIFFER'}: results/{args.name}.md")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
