"""Cost per velocity evaluation of RPY spheres against point forces, in one run (issue 30).

For each N, geometry and precision: the best of repeated evaluations of the point kernel and of the sphere
kernel (the paper's model I radius at that N; the cost does not depend on the radius) on the same initial
ball, back to back, and their ratio.  Run it on an idle machine: python bench/finite_size_cost.py.
Writes results/finite_size/kernel_cost.{json,md}.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import solvers  # noqa: F401  (first: fixes the JIT target)
import numpy as np

from solvers.mobility import FREE_SPACE, WALL, FiniteSize, PointForces, make_kernel, radius_for
from common import best_of
from solvers.provenance import markdown_footer, write_json
from solvers.scene import ball_points

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "finite_size"




def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", default="700,2800", help="comma list of N (default: 700,2800)")
    args = ap.parse_args(argv)
    command = " ".join(["python bench/finite_size_cost.py", *sys.argv[1:]])
    rows = []
    for n in (int(v) for v in args.n.split(",")):
        for name, geo, h in (("free", FREE_SPACE, 0.0), ("wall", WALL, 1.77)):
            p = ball_points(n, 0) + [0.0, 0.0, h]
            out = np.empty_like(p)
            for precision in ("float64", "mixed"):
                point = make_kernel(n, geo, PointForces(), precision)
                sphere = make_kernel(n, geo, FiniteSize(radius_for("I", n)), precision)
                tp = best_of(lambda: point(p, out))
                ts = best_of(lambda: sphere(p, out))
                rows.append({"n": n, "geometry": name, "precision": precision, "point_ms": 1e3 * tp,
                             "sphere_ms": 1e3 * ts, "ratio": ts / tp})
    write_json(OUT / "kernel_cost.json", {"rows": rows}, command)
    lines = ["# Cost per evaluation: RPY spheres against point forces", "",
             "Best of repeated evaluations on the initial ball (seed 0), point and sphere kernels back to back "
             "in one run; the ratio is what a drop pays per evaluation for finite size.", "",
             "| N | geometry | precision | point ms | spheres ms | ratio |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['n']} | {r['geometry']} | {r['precision']} | {r['point_ms']:.3f} | {r['sphere_ms']:.3f} | "
              f"{r['ratio']:.2f} |" for r in rows]
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "kernel_cost.md").write_text("\n".join(lines) + "\n" + markdown_footer(command))
    print(f"written {OUT / 'kernel_cost.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
