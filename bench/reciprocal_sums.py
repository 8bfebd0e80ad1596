"""The reciprocal wall sum against the ordered one, and free space's tiles against its sum, in one run (issue 42):
cost per evaluation and the difference.

For each N and precision, on the initial ball of seed 0 at h/D = 1: the ordered sum (every ordered pair,
cpu.wall_sum) and the reciprocal one (each unordered pair once: cpu.wall_sum_reciprocal in float64, the float32
tiles of cpu_tiles.wall_sum_reciprocal_tiles in mixed) timed in alternating
rounds on one Numba thread (the protocol's workers run one thread each) and on all, the best of each, and their
ratio; and the largest difference of the two velocities over the largest velocity.  In free space, mixed
precision: free_space_sum (the ordered sums) against the tiles (cpu_tiles.free_sum_tiles), the same way.  And one
candidate that is no sums setting: the mixed tiles' plan (two passes per row, tile partials) run in float64, to
say whether it would beat the one-pass float64 reciprocal sum (FLOAT64_TILES).  Run it on an idle machine:

    python bench/reciprocal_sums.py [--n 700,1400,2800,7100]

Writes results/reciprocal_sums.{json,md}.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import solvers  # noqa: F401  (first: fixes the JIT target)
import numba
import numpy as np

from solvers.mobility import FREE_SPACE, WALL, PointForces, make_kernel
from solvers.provenance import markdown_footer, write_json
from solvers.scene import ball_points

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results"
ROUNDS = 15  # alternating rounds; each round times both sums over enough calls for ~0.1 s


def interleaved(a, b, rounds: int = ROUNDS) -> tuple[float, float]:
    """Best time per call of a and of b, timed in alternating rounds (a drift of the machine hits both)."""
    a(), b()
    t0 = time.perf_counter()
    a()
    calls = max(1, int(0.1 / max(time.perf_counter() - t0, 1e-6)))
    best = [float("inf"), float("inf")]
    for _ in range(rounds):
        for i, f in enumerate((a, b)):
            t = time.perf_counter()
            for _ in range(calls):
                f()
            best[i] = min(best[i], (time.perf_counter() - t) / calls)
    return best[0], best[1]


FLOAT64_TILES = "float64 tiles (candidate)"  # not a drop setting: has_tile_sum keeps the tiles to mixed precision


def float64_tiles(n: int):
    """wall_sum_reciprocal_tiles called on float64 coordinates (no low parts), as a kernel(pos, out): the candidate
    row.  In float64 its rsqrt fast-math flags leave a square root and a division (AVX2 has no packed double
    rsqrt), so only the plan differs from cpu.wall_sum_reciprocal."""
    from solvers.mobility.cpu_tiles import TILE, TILE_CHUNKS, tile_plan, wall_sum_reciprocal_tiles

    k = make_kernel(n, WALL, PointForces(), "float64", sums="reciprocal")
    plan, col = tile_plan(n), np.empty((TILE_CHUNKS, 3, TILE))
    buf, part = np.empty((TILE_CHUNKS, 5, TILE)), np.empty((TILE_CHUNKS, 3, n))

    def call(pos, out):
        x, xl, y, yl, z, zl, zabs = k.layout(pos.reshape(n, 3))
        wall_sum_reciprocal_tiles(x, xl, y, yl, z, zl, zabs, k.one, k.scale, plan, col, buf, part, out)
        return out

    return call


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", default="700,1400,2800,7100", help="comma list of N (default: 700,1400,2800,7100)")
    args = ap.parse_args(argv)
    command = " ".join(["python bench/reciprocal_sums.py", *sys.argv[1:]])
    rows = []
    threads_all = numba.get_num_threads()
    for n in (int(v) for v in args.n.split(",")):
        p = ball_points(n, 0) + np.array([0.0, 0.0, 1.0])
        for geometry, precision, new in (("wall", "float64", "reciprocal"), ("wall", "mixed", "reciprocal"),
                                         ("free", "mixed", "tiles"), ("wall", "float64", FLOAT64_TILES)):
            where = WALL if geometry == "wall" else FREE_SPACE
            ordered = make_kernel(n, where, PointForces(), precision, sums="ordered")
            reciprocal = float64_tiles(n) if new == FLOAT64_TILES else make_kernel(n, where, PointForces(), precision,
                                                                                   sums=new)
            uo, ur = ordered(p, np.empty_like(p)), reciprocal(p, np.empty_like(p))
            diff = float(np.abs(ur - uo).max() / np.abs(uo).max())
            for threads in sorted({1, threads_all}):
                numba.set_num_threads(threads)
                oa, ob = np.empty_like(p), np.empty_like(p)
                to, tr = interleaved(lambda: ordered(p, oa), lambda: reciprocal(p, ob))
                rows.append({"n": n, "geometry": geometry, "precision": precision, "sums": new, "threads": threads,
                             "ordered_ms": 1e3 * to, "reciprocal_ms": 1e3 * tr, "ratio": to / tr,
                             "max_rel_difference": diff})
                print(f"N {n} {geometry} {precision} {threads} thread(s): ordered {1e3 * to:.3f} ms, {new} "
                      f"{1e3 * tr:.3f} ms, ratio {to / tr:.2f}, difference {diff:.1e}", file=sys.stderr)
            numba.set_num_threads(threads_all)
    write_json(OUT / "reciprocal_sums.json", {"rows": rows}, command)
    lines = ["# The reciprocal wall sum against the ordered one, and free space's tiles", "",
             "Point forces, the initial ball of seed 0 at h/D = 1; beside the wall the ordered and reciprocal sums, "
             "in free space (mixed precision) free_space_sum and the tiles (`--sums tiles`); the two timed in "
             f"alternating rounds ({ROUNDS}), the best of each; ratio: the ordered sum's time over the other's "
             "(above 1: the new sum is faster). max_rel_difference: the largest difference of the two velocities "
             "over the largest velocity (another summation order or float32 sums: rounding only).", "",
             "| N | geometry | precision | sums | threads | ordered ms | new sum ms | ratio | max_rel_difference |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['n']} | {r['geometry']} | {r['precision']} | {r['sums']} | {r['threads']} | {r['ordered_ms']:.3f} | "
              f"{r['reciprocal_ms']:.3f} | {r['ratio']:.2f} | {r['max_rel_difference']:.1e} |" for r in rows]
    (OUT / "reciprocal_sums.md").write_text("\n".join(lines) + "\n\n" + markdown_footer(command))
    print(f"written {OUT / 'reciprocal_sums.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
