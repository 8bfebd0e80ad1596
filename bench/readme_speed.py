"""Write the README's speed block from the measured results (no timing of its own).

    python bench/readme_speed.py [--readme docs/performance.md]

Reads results/kernel_benchmark.json (pytest bench/test_kernels.py),
results/profile.json (pytest bench/test_profile.py) and the report.json of the
timed protocol runs (python -m solvers tables --preset paper ...), and replaces
the block between the speed markers of the README.  Each line names the file
it comes from; each file carries its own command, commit, machine and versions.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"
BEGIN, END = "<!-- speed:begin (written by python bench/readme_speed.py) -->", "<!-- speed:end -->"
SITTING = "timing/zen3_2026-12-23"  # issue 42: old and new defaults back to back, one machine, idle, in this order
# the same two new defaults a day later, after the detector levers (no default changed), on the same host type, idle
AFTER = "timing/zen3_2026-12-24"
PROTOCOL_RUNS = {  # store: (what it is, the command that ran its drops)
    f"{SITTING}/paper": (
        "the `paper` preset, new default (float64, the reciprocal wall sum: `PAPER_PRESET_CELL`; h/D = 1.77 "
        "added: 360 drops), without the detector variants; the sitting's first run",
        "python -m solvers tables --preset paper --no-sensitivity --workers 2 --out results/" + SITTING + "/paper"),
    f"{SITTING}/fast": (
        "the `fast` preset, new default (`FAST_CELL` ode113_rtol2e-3_float64_reciprocal, `--model auto`: full "
        "images); second",
        "python -m solvers tables --preset fast --workers 2 --out results/" + SITTING + "/fast"),
    f"{SITTING}/paper_ordered": (
        "the `paper` preset's old default (the ordered wall sum); third",
        "python -m solvers tables --preset paper --no-sensitivity --sums ordered --workers 2 --out results/"
        + SITTING + "/paper_ordered"),
    f"{SITTING}/fast_then": (
        "the `fast` preset's old default (ode113 rtol 1e-3 in mixed precision, the ordered sum, the `FAST_CELL` "
        "of issue 33); fourth",
        "python -m solvers tables --preset fast --precision mixed --rtol 1e-3 --atol 1e-6 --workers 2 --out results/"
        + SITTING + "/fast_then"),
    f"{AFTER}/paper": (
        "the `paper` preset's default again, after issue 42's detector levers (the same drops' outcomes, less "
        "detector time per snapshot); a later sitting's first run",
        "python -m solvers tables --preset paper --no-sensitivity --workers 2 --out results/" + AFTER + "/paper"),
    f"{AFTER}/fast": (
        "the `fast` preset's default again, after the detector levers; that sitting's second",
        "python -m solvers tables --preset fast --workers 2 --out results/" + AFTER + "/fast"),
    "protocol_mixed": (
        "the paper's protocol with h/D = 1.77 added (360 drops) plus the 11 detector variants, mixed precision, "
        "on a machine shared with the test suite for part of the run",
        "python -m solvers tables --preset paper --precision mixed --workers 2 --out results/protocol_mixed"),
    "timing/paper_protocol_mixed": (
        "the paper's protocol, mixed precision",
        "python -m solvers tables --preset paper --no-sensitivity --precision mixed --workers 2 "
        "--out results/timing/paper_protocol_mixed"),
    "paper_mixed": (
        "the paper's protocol plus the 8 detector variants (each drop run 60 tau past break-up), mixed precision",
        "python -m solvers tables --preset paper --precision mixed --workers 2 --out results/paper_mixed"),
    "paper": (
        "the paper's protocol plus the detector variants, float64, the first kernels, on a machine shared with "
        "other jobs",
        "python -m solvers tables --preset paper --out results/paper"),
}


# one machine, one after the other, idle: each preset under its new and its old default
BACK_TO_BACK = (f"{SITTING}/paper", f"{SITTING}/fast", f"{SITTING}/paper_ordered", f"{SITTING}/fast_then")
NEW_OVER_OLD = ((f"{SITTING}/paper", f"{SITTING}/paper_ordered", "paper"), (f"{SITTING}/fast", f"{SITTING}/fast_then", "fast"))
ONE_DROP_RUN = f"{SITTING}/n7100"  # free space has one sum: the old and the new default are the same drop
ONE_DROP_COMMAND = ("python -m solvers tables --n-particles 7100 --h-over-d inf --seeds 1 --precision mixed "
                    "--no-sensitivity --workers 1 --allow-large --out results/" + SITTING + "/n7100")
# issue 42's free-space tiles: the same drop in the ordered and the tiles sums, back to back, idle, one sitting
TILES_SITTING = "timing/zen3_2026-12-23_tiles"
TILES_RUNS = {  # store: (what it is, the command)
    f"{TILES_SITTING}/n7100": ("the ordered sums (free_space_sum); first", ONE_DROP_COMMAND.replace(SITTING, TILES_SITTING)),
    f"{TILES_SITTING}/n7100_tiles": ("the tiles (`--sums tiles`, free_sum_tiles); second",
                                     ONE_DROP_COMMAND.replace(SITTING + "/n7100", TILES_SITTING + "/n7100_tiles")
                                     + " --sums tiles"),
}


GOAL = {"paper": 600.0, "fast": 300.0}  # issue 33: on 2 AVX2 cores
GOAL_SECONDS = {f"{SITTING}/paper": GOAL["paper"], f"{SITTING}/paper_ordered": GOAL["paper"],
                f"{SITTING}/fast": GOAL["fast"], f"{SITTING}/fast_then": GOAL["fast"],
                f"{AFTER}/paper": GOAL["paper"], f"{AFTER}/fast": GOAL["fast"]}
AFTER_OVER_BEFORE = ((f"{AFTER}/paper", f"{SITTING}/paper", "paper"), (f"{AFTER}/fast", f"{SITTING}/fast", "fast"))


def _floor_lines(by_store: dict, kb) -> list[str]:
    """Each back-to-back run against its goal and two floors that ignore everything but the velocity sums:
    its evaluations (per h/D, free or wall, from the store's records) at the kernel time measured here (2
    threads at N = 700, standing for the 2 one-thread workers), and at the roofline's bound (one core's,
    results/roofline.json, the 2 cores in parallel)."""
    roof = _load(RESULTS / "roofline.json")
    kernel = {(r["impl"], r["scene"]): r["seconds_min"] for r in (kb or {}).get("rows", []) if r["n"] == 700}
    bound = {(r["geometry"], r["precision"]): r["bound_ns_per_pair"] * 1e-9
             for r in (roof or {}).get("rows", []) if r["model"] == "point" and "bound_ns_per_pair" in r}
    # the reciprocal wall sum's speed-up over the ordered one, measured in one run (bench/reciprocal_sums.py) at
    # N = 700 on 2 threads, as the kernel benchmark's rows are
    recip = {r["precision"]: r["ratio"] for r in (_load(RESULTS / "reciprocal_sums.json") or {}).get("rows", [])
             if r["n"] == 700 and r["threads"] == 2 and r.get("geometry", "wall") == "wall"
             and r.get("sums", "reciprocal") == "reciprocal"}
    out = []
    for store, rep in by_store.items():
        run = run_summary(RESULTS / store)
        prec = rep.get("settings", {}).get("precision") or run["precision"]
        n = run["n_particles"]
        nfev_free, nfev_wall = run["nfev_free"], run["nfev_wall"]
        impl = "ours-mixed" if prec == "mixed" else "ours"
        reciprocal = "reciprocal" in run.get("sums", ())
        sec = rep["elapsed_seconds_first_start_to_last_end"]
        words = f"- `{store}`: {sec / 60:.1f} min against the goal of {GOAL_SECONDS[store] / 60:.0f} min"
        if (impl, "free") in kernel and (impl, "wall") in kernel and (not reciprocal or prec in recip):
            wall = kernel[(impl, "wall")] / (recip[prec] if reciprocal else 1.0)
            measured = nfev_free * kernel[(impl, "free")] + nfev_wall * wall
            words += (f"; its evaluations at this kernel's measured time alone take {measured / 60:.1f} min"
                      + (f" (the wall sum's time over {recip[prec]:.2f}, the reciprocal sum's measured speed-up)"
                         if reciprocal else ""))
        wall_geometry, wall_pairs = ("wall reciprocal", n * (n - 1) / 2) if reciprocal else ("wall", n * n)
        if ("free", prec) in bound and (wall_geometry, prec) in bound:
            at_bound = (nfev_free * n * (n - 1) / 2 * bound[("free", prec)]
                        + nfev_wall * wall_pairs * bound[(wall_geometry, prec)]) / 2
            words += f", at the roofline's bound {at_bound / 60:.1f} min ({prec} pairs, 2 cores)"
        out.append(words + ".")
    return out


def _after_words(after: dict, before: dict, name: str) -> str:
    """A preset's default timed again against its earlier sitting: both times, their ratio, the evaluations
    (the same drops rerun the same trajectories only if these agree), and the goal's status."""
    a, b = (r["elapsed_seconds_first_start_to_last_end"] for r in (after, before))
    same = after.get("nfev_sum") == before.get("nfev_sum")
    return (f"`{name}` {a / 60:.1f} min against {b / 60:.1f} min before, {b / a:.2f}x faster, "
            f"{'the same' if same else 'other'} velocity evaluations ({after.get('nfev_sum', 0):,}); against the goal of "
            f"{GOAL[name] / 60:.0f} min: {'met' if a <= GOAL[name] else 'not met'}")


def _drops_cpu(store: Path, rep) -> str:
    """The CPU the drops ran on, as their records name it; a report rewritten later on another host names
    that host in its provenance, which is not the machine the timing belongs to."""
    run = run_summary(store)
    named = run["cpus"]
    if named and not run["cpu_unrecorded"]:
        return ", ".join(named)
    report_cpu = rep["provenance"]["machine"].get("cpu", "?")
    return (f"CPU not recorded in the drops ({', '.join(named)} in some); the report's host: {report_cpu}"
            if named else f"CPU not recorded in the drops; the report's host: {report_cpu}")


SUMMARY = "timing.json"  # a timing run's drops, summarized before they were removed (see summarize)


def run_summary(store: Path) -> dict:
    """What this block needs of a run's drops: their CPUs, N, precision and evaluations free and by the wall;
    from the store's records, or from the timing.json they were summarized into (timing runs keep no drops)."""
    if (store / SUMMARY).exists():
        return json.loads((store / SUMMARY).read_text())
    import pandas as pd

    from solvers.ensemble.store import Store

    stored = Store(store).stored()
    df = Store(store).frame()
    cpus = [r.get("cpu") for r in stored]
    nfev = pd.to_numeric(df["nfev"], errors="coerce").fillna(0)
    free = df["h_over_d"].astype(float) == float("inf")
    prec = df["precision"].dropna().iloc[0] if "precision" in df and df["precision"].notna().any() else "float64"
    wall_sums = df.loc[~free, "sums"].dropna() if "sums" in df else pd.Series(dtype=object)
    return {"drops": len(df), "cpus": sorted({c for c in cpus if c}), "cpu_unrecorded": None in cpus,
            "n_particles": int(df["n_particles"].iloc[0]), "precision": prec,
            "sums": sorted(set(wall_sums)) or ["ordered"],  # the wall sum's order (free space has one)
            "nfev_free": int(nfev[free].sum()), "nfev_wall": int(nfev[~free].sum())}


def summarize(store: Path) -> Path:
    """Keep only a timing run's report: write its drops' summary beside report.json (python
    bench/readme_speed.py --summarize results/timing/<run>); compact or remove the drops afterwards."""
    from solvers.provenance import provenance

    summary = {**run_summary(store), "provenance": provenance(
        f"python bench/readme_speed.py --summarize {store.relative_to(ROOT) if store.is_relative_to(ROOT) else store}")}
    (store / SUMMARY).write_text(json.dumps(summary, indent=1) + "\n")
    return store / SUMMARY


def _load(path: Path):
    return json.loads(path.read_text()) if path.exists() else None


def _source(data, path) -> str:
    p = data["provenance"]
    return f"`{path.relative_to(ROOT)}` (`{p['command']}`, commit {p['git_commit']}, {p['date_utc'][:10]})"


def block() -> str:
    lines = []
    kb_path = RESULTS / "kernel_benchmark.json"
    kb = _load(kb_path)
    if kb:
        rows = {(r["impl"], r["scene"]): r for r in kb["rows"] if r["n"] == 700}
        m = kb["provenance"]["machine"]
        lines += [f"Kernel, one velocity evaluation at N = 700, {m['numba_threads']} threads ({m.get('vector_tuning', '')}); "
                  f"from {_source(kb, kb_path)}:", "",
                  "| scene | ours float64 [ms] | ours mixed [ms] | pystokes [ms] | float64 vs pystokes | mixed vs pystokes |",
                  "|---|---|---|---|---|---|"]
        missing = [f"{impl} {scene}" for scene in ("wall", "free") for impl in ("ours", "ours-mixed", "pystokes")
                   if (impl, scene) not in rows]
        if missing:  # a partial benchmark file: say so, never drop rows in silence
            raise SystemExit(f"readme_speed: {kb_path} lacks the N = 700 rows {', '.join(missing)}; "
                             "rerun pytest bench/test_kernels.py in full")
        for scene in ("wall", "free"):
            o, x, p = rows.get(("ours", scene)), rows.get(("ours-mixed", scene)), rows.get(("pystokes", scene))
            if o and x and p:
                lines.append(f"| {scene} | {1e3 * o['seconds_min']:.3f} | {1e3 * x['seconds_min']:.3f} | "
                             f"{1e3 * p['seconds_min']:.3f} | {o['speedup_vs_pystokes']:.1f}x | "
                             f"{x['speedup_vs_pystokes']:.1f}x |")
        lines.append("")
    runs = []
    for store, (what, command) in PROTOCOL_RUNS.items():
        path = RESULTS / store / "report.json"
        rep = _load(path)
        if rep and rep.get("elapsed_seconds_first_start_to_last_end"):
            runs.append((what, command, rep, path))
    if runs:
        lines += ["Whole protocol, 330 drops unless said (N = 700, ode113 at rtol 1e-3, 11 wall distances x 30 seeds, "
                  "2 worker processes of 1 thread each); the last item of each source is the CPU the drops ran on, as their "
                  "records name it:", "",
                  "| run | wall time, first drop start to last drop end | velocity evaluations | command | source |",
                  "|---|---|---|---|---|"]
        for what, command, rep, path in runs:
            sec = rep["elapsed_seconds_first_start_to_last_end"]
            nfev = f"{rep['nfev_sum']:,}" if rep.get("nfev_sum") else "n/a"
            cpu = _drops_cpu(path.parent, rep)
            lines.append(f"| {what} | {int(sec // 60)} min {sec % 60:.0f} s | {nfev} | `{command}` | "
                         f"{_source(rep, path)}; {cpu} |")
        by_store = {store: _load(RESULTS / store / "report.json") for store in BACK_TO_BACK}
        if all(by_store.values()):
            sec = {k: by_store[k]["elapsed_seconds_first_start_to_last_end"] for k in BACK_TO_BACK}
            lines += ["", "Run back to back on one machine, idle: " + "; ".join(
                f"`{name}`'s old default over its new, {sec[old] / sec[new]:.2f}x the wall time "
                f"({sec[new] / 60:.1f} min against the goal of {GOAL[name] / 60:.0f} min: "
                f"{'met' if sec[new] <= GOAL[name] else 'not met'})" for new, old, name in NEW_OVER_OLD) + "."]
            lines += ["", *_floor_lines(by_store, kb)]
        after = {store: _load(RESULTS / store / "report.json") for store, _, _ in AFTER_OVER_BEFORE}
        if all(after.values()) and all(by_store.values()):
            lines += ["", "After the detector levers, the same defaults in a later idle sitting on the same host type: " +
                      "; ".join(_after_words(after[new], by_store[before], name) for new, before, name in AFTER_OVER_BEFORE)
                      + ".", "", *_floor_lines(after, kb)]
        lines.append("")
    one = _load(RESULTS / ONE_DROP_RUN / "report.json")
    if one and one.get("elapsed_seconds_first_start_to_last_end"):
        sec = one["elapsed_seconds_first_start_to_last_end"]
        lines += [f"One drop at N = 7100 (the experiments' particle count), h/D = inf, mixed precision, one worker "
                  f"on {one['provenance']['machine'].get('numba_threads', '?')} Numba threads, machine idle: "
                  f"{int(sec // 60)} min {sec % 60:.0f} s, {one.get('nfev_sum', 0):,} velocity evaluations "
                  f"(`{ONE_DROP_COMMAND}`; {_source(one, RESULTS / ONE_DROP_RUN / 'report.json')}; "
                  f"{one['provenance']['machine'].get('cpu', '?')}).", ""]
    tiles = [(store, what, cmd, _load(RESULTS / store / "report.json")) for store, (what, cmd) in TILES_RUNS.items()]
    if all(rep and rep.get("elapsed_seconds_first_start_to_last_end") for *_, rep in tiles):
        lines += ["The same N = 7100 drop in free space, mixed precision, in the ordered sums and in the tiles, back "
                  "to back on one idle machine:", ""]
        for store, what, cmd, rep in tiles:
            sec = rep["elapsed_seconds_first_start_to_last_end"]
            lines.append(f"- {what}: {int(sec // 60)} min {sec % 60:.0f} s, {rep.get('nfev_sum', 0):,} velocity "
                         f"evaluations (`{cmd}`; {_source(rep, RESULTS / store / 'report.json')}; "
                         f"{rep['provenance']['machine'].get('cpu', '?')}).")
        (_, _, _, a), (_, _, _, b) = tiles
        per = [r["elapsed_seconds_first_start_to_last_end"] / max(1, r.get("nfev_sum", 1)) for r in (a, b)]
        lines += [f"- Per evaluation, the ordered sums' time over the tiles': {per[0] / per[1]:.2f} (the two drops "
                  "part by chaos, so their evaluation counts differ).", ""]
    prof_path = RESULTS / "profile.json"
    prof = _load(prof_path)
    if prof:
        lines += [f"Where one drop's time goes (cProfile, one process on one Numba thread as an ensemble worker, "
                  f"seed 0 in each preset's setting), from {_source(prof, prof_path)}:", "",
                  "| preset | scene | variants | broke | kernel | integrator + rest | detector | kernel [ms/eval] "
                  "| detector [ms/snapshot] |", "|---|---|---|---|---|---|---|---|---|"]
        for r in prof["rows"]:
            pct = (lambda k: f"{100 * r[k] / r['total_s']:.0f}%")
            lines.append(f"| {r['preset']} | {r['scene']} | {r['variants']} | {r['broke']} | {pct('kernel_s')} | "
                         f"{pct('integrator_and_rest_s')} | {pct('detector_s')} | "
                         f"{1e3 * r['kernel_s'] / r['nfev']:.3f} | {1e3 * r['detector_s'] / r['snapshots']:.3f} |")
        lines += ["", *_detector_goal_lines(prof["rows"])]
    return "\n".join(lines)


DETECTOR_GOAL = 0.05  # issue 33: the detector, variants included, under 5 % of a drop


def _detector_goal_lines(profile_rows) -> list[str]:
    """The detector goal against the profile, and the floor of its design from results/detector_cost.json."""
    with_variants = [r for r in profile_rows if r["variants"]]
    if not with_variants:
        return []
    worst = max(with_variants, key=lambda r: r["detector_s"] / r["total_s"])
    share = worst["detector_s"] / worst["total_s"]
    line = (f"- The detector with its variants, against the goal of {100 * DETECTOR_GOAL:.0f} % of a drop: at most "
            f"{100 * share:.0f} % in the profile (`{worst['preset']}`, {worst['scene']}), "
            f"{'met' if share <= DETECTOR_GOAL else 'not met'}.")
    cost_path = RESULTS / "detector_cost.json"
    cost = _load(cost_path)
    rows = {r["n"]: r for r in (cost or {}).get("rows", [])}
    r = rows.get(700)
    if r and "neighbours_s" in r:
        line += (f" Per snapshot at N = 700 the bank costs {1e3 * r['bank_s']:.2f} ms, of which the neighbour "
                 f"search it cannot skip in this design (nearest-neighbour scale, close pairs, labels) is "
                 f"{1e3 * r['neighbours_s']:.2f} ms, and one wall kernel evaluation {1e3 * r['kernel_s']:.2f} ms "
                 f"({_source(cost, cost_path)}).")
    return [line]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--readme", type=Path, default=ROOT / "docs" / "performance.md")
    ap.add_argument("--summarize", type=Path, nargs="+", metavar="STORE",
                    help="write timing.json (the drops' CPUs and evaluations) beside each timing run's report.json")
    args = ap.parse_args(argv)
    if args.summarize:
        for store in args.summarize:
            print(f"wrote {summarize(store.resolve())}")
        return 0
    from solvers.report.markdown import update_readme

    update_readme(args.readme, block(), BEGIN, END)
    print(f"speed block written to {args.readme}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
