"""How long the tests take on this machine: the developer loop (pytest -m "not slow") and, with --full, the
whole suite CI runs.  Run on an idle machine; writes results/test_time.md and .json and the block in docs/development.md.

    python bench/time_tests.py [--full]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from solvers.provenance import markdown_footer, provenance, write_json  # noqa: E402
from solvers.report.markdown import update_readme  # noqa: E402

MARKERS = ("<!-- test-time:begin (written by python bench/time_tests.py) -->", "<!-- test-time:end -->")
RUNS = {"not slow": ["-m", "not slow"], "all": []}


def timed(args: list[str]) -> dict:
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args], cwd=ROOT,
                         capture_output=True, text=True)
    seconds = time.perf_counter() - start
    last = [line for line in out.stdout.strip().splitlines() if line.strip()][-1]
    return {"seconds": seconds, "returncode": out.returncode, "summary": last.strip("= ")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--full", action="store_true", help="also time the whole suite (several minutes)")
    args = ap.parse_args(argv)
    command = "python bench/time_tests.py" + (" --full" if args.full else "")
    rows = {name: timed(a) for name, a in RUNS.items() if args.full or name == "not slow"}
    cpu = provenance(command)["machine"]["cpu"]
    parts = [f"`pytest -m \"not slow\"` {rows['not slow']['seconds']:.0f} s ({rows['not slow']['summary']})"]
    if "all" in rows:
        parts.append(f"`pytest` (everything, what CI runs) {rows['all']['seconds'] / 60:.1f} min ({rows['all']['summary']})")
    block = (f"Measured on {cpu}, 2 cores, idle, by `{command}`: " + "; ".join(parts)
             + ". The slow tests (`@pytest.mark.slow`) are the end-to-end subprocess runs (kill and resume, the "
             "study, Dask, the CUDA simulator, concurrency) and the assembly checks.")
    write_json(ROOT / "results" / "test_time.json", {"runs": rows}, command)
    (ROOT / "results" / "test_time.md").write_text("# How long the tests take\n\n" + block + "\n"
                                                    + markdown_footer(command))
    update_readme(ROOT / "docs" / "development.md", block, *MARKERS)
    print(block)
    return 0 if all(r["returncode"] == 0 for r in rows.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
