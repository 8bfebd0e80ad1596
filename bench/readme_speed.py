"""Write the README's speed block from the measured results (no timing of its own).

    python bench/readme_speed.py [--readme README.md]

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
PROTOCOL_RUNS = {  # store: (what it is, the command that ran its drops)
    "protocol_mixed": (
        "the paper's protocol with h/D = 1.77 added (360 drops) plus the 11 detector variants, mixed precision, "
        "on the machine named in its source (shared with the test suite for part of the run)",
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
                  "2 worker processes of 1 thread each); the machine is the last item of each source:", "",
                  "| run | wall time, first drop start to last drop end | velocity evaluations | command | source |",
                  "|---|---|---|---|---|"]
        for what, command, rep, path in runs:
            sec = rep["elapsed_seconds_first_start_to_last_end"]
            nfev = f"{rep['nfev_sum']:,}" if rep.get("nfev_sum") else "n/a"
            cpu = rep["provenance"]["machine"].get("cpu", "?")
            lines.append(f"| {what} | {int(sec // 60)} min {sec % 60:.0f} s | {nfev} | `{command}` | "
                         f"{_source(rep, path)}; {cpu} |")
        lines.append("")
    prof_path = RESULTS / "profile.json"
    prof = _load(prof_path)
    if prof:
        lines += [f"Where one drop's time goes (cProfile, one process, 2 threads), from {_source(prof, prof_path)}:", "",
                  "| scene | precision | variants | kernel | integrator + rest | detector | kernel [ms/eval] |",
                  "|---|---|---|---|---|---|---|"]
        for r in prof["rows"]:
            pct = (lambda k: f"{100 * r[k] / r['total_s']:.0f}%")
            lines.append(f"| {r['scene']} | {r.get('precision', 'float64')} | {r['variants']} | {pct('kernel_s')} | "
                         f"{pct('integrator_and_rest_s')} | {pct('detector_s')} | "
                         f"{1e3 * r['kernel_s'] / r['nfev']:.3f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md")
    args = ap.parse_args(argv)
    from solvers.report.markdown import update_readme

    update_readme(args.readme, block(), BEGIN, END)
    print(f"speed block written to {args.readme}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
