"""A roofline for this machine: each pair kernel's time per pair against the bound its own instruction mix
sets on this CPU, all measured here (issue 33).

1. Operations per pair, counted in the compiled code: each sum (free, wall; float64, mixed; point forces and
   RPY spheres) is compiled afresh with the project's JIT policy and its assembly's pair loop (the block with
   the most packed square roots) is counted by class: FMA, multiply, add/subtract, divide, square root.
   Pairs per pass of that block follow from its square roots (free space: one per pair; the wall: two).
2. This core's throughput of each class, float32 and float64, by Numba microbenchmarks: independent chains
   over an L1-resident array, so that issue, not latency or memory, limits them.
3. The bound per pair: the largest of (flops / FMA-peak flops, divides / divide throughput, square roots /
   square-root throughput), the classes sharing ports counted apart (optimistic: a true bound).  Each
   kernel's measured time per pair (one thread, best of repeated calls at N = 700) over that bound is its
   fraction of the roofline.

Run on an idle machine: python bench/roofline.py.  Writes results/roofline.{json,md}, the CPU named.
"""
from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import solvers  # noqa: F401  (first: fixes the JIT target)
import numba
import numpy as np

from solvers import _jit
from solvers.mobility import FREE_SPACE, WALL, FiniteSize, PointForces, cpu, make_kernel, radius_for
from common import best_of
from solvers.provenance import cpu_model, markdown_footer, write_json
from solvers.scene import ball_points

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results"
N = 700
CLASSES = {"fma": r"^vf(n)?m(add|sub)\w*p[sd]", "mul": r"^vmulp[sd]", "add": r"^v(add|sub)p[sd]",
           "div": r"^vdivp[sd]", "sqrt": r"^vsqrtp[sd]", "cvt": r"^vcvt"}
FLOPS = {"fma": 2, "mul": 1, "add": 1, "div": 1, "sqrt": 1}  # conversions are not flops


def _lanes(line: str) -> int:
    """Lanes of a packed AVX instruction from its widest register and its element type."""
    width = 256 if "ymm" in line else 512 if "zmm" in line else 128
    return width // (64 if re.search(r"p[d]\b|pd\s", line.split()[0] + " ") else 32)


def pair_loop_counts(asm: str, sqrt_per_pair: int) -> dict:
    """Operations per pair by class, from the basic block of the assembly with the most packed square roots."""
    blocks = _blocks(asm)
    best = max(blocks, key=lambda b: sum(1 for ln in b if re.match(CLASSES["sqrt"], ln)))
    lanes_of = {k: 0 for k in CLASSES}
    for ln in best:
        for k, pat in CLASSES.items():
            if re.match(pat, ln):
                lanes_of[k] += _lanes(ln)
    pairs = lanes_of["sqrt"] / sqrt_per_pair
    if not pairs:
        return {}
    per_pair = {k: v / pairs for k, v in lanes_of.items()}
    per_pair["flops"] = sum(FLOPS[k] * v for k, v in per_pair.items() if k in FLOPS)
    # the width the float32 square roots run at: 8 lanes (ymm) is the full AVX2 width; 4 (xmm) means the
    # loop was vectorized at the float64 parts' width and the float32 arithmetic runs at half of it
    ps = [ln for ln in best if re.match(r"^vsqrtps", ln)]
    per_pair["float32_lanes"] = max((_lanes(ln) for ln in ps), default=0)
    return per_pair


def _blocks(asm: str) -> list[list[str]]:
    """The assembly's basic blocks, each a list of its instructions (lower case, labels and directives out)."""
    blocks, current = [], []
    for raw in asm.splitlines():
        line = raw.strip().lower()
        if re.match(r"^\.?l\w*:", line) or line.endswith(":"):
            blocks.append(current)
            current = []
        elif line and not line.startswith((".", "#")):
            current.append(line)
    blocks.append(current)
    return blocks


TILE_CLASSES = {**CLASSES, "rsqrt": r"^vrsqrtps"}
_STORE = r"^vmovup[sd]\s+%[xyz]mm\d+, .*\("  # a vector register stored to memory


def tile_pass_counts(asm: str, buf_rows: int) -> dict:
    """Operations per pair of a cpu_tiles tile function, whose rows run in two passes: the inverse distances
    (the block with the most rsqrt; it stores buf_rows vectors of buffer per vector of pairs) and the rest of
    the pair (the other block with the most arithmetic; it adds 3 vectors into the column partials per
    vector of pairs).  Each pass's pairs come from its stores; rsqrt counts as one flop (it issues on the FMA
    side, not the divider)."""
    blocks = _blocks(asm)
    count = (lambda b, pat: sum(_lanes(ln) for ln in b if re.match(pat, ln)))
    first = max(blocks, key=lambda b: count(b, TILE_CLASSES["rsqrt"]))
    arith = (lambda b: sum(count(b, TILE_CLASSES[k]) for k in ("fma", "mul", "add")))
    second = max((b for b in blocks if b is not first), key=arith)
    per_pair = {k: 0.0 for k in TILE_CLASSES}
    for block, rows in ((first, buf_rows), (second, 3)):
        pairs = count(block, _STORE) / rows
        if not pairs:
            return {}
        for k, pat in TILE_CLASSES.items():
            per_pair[k] += count(block, pat) / pairs
    per_pair["flops"] = sum(FLOPS.get(k, 1 if k == "rsqrt" else 0) * v for k, v in per_pair.items())
    per_pair["float32_lanes"] = max((_lanes(ln) for ln in first if re.match(TILE_CLASSES["rsqrt"], ln)), default=0)
    return per_pair


def tile_asm(name: str, pos: np.ndarray, precision_kernel) -> str:
    """A cpu_tiles tile function compiled afresh (no cache) with its own fast-math flags, run on one tile of
    the kernel's own coordinates, and its assembly."""
    from solvers.mobility import cpu_tiles

    src = getattr(cpu_tiles, name)
    fresh = _jit.kernel(fastmath=cpu_tiles.RSQRT_FASTMATH, cache=False)(src.py_func)
    x, xl, y, yl, z, zl, zabs = precision_kernel.layout(pos)
    one, n, t = precision_kernel.one, pos.shape[0], cpu_tiles.TILE
    col, pc = np.zeros((3, t), dtype=type(one)), np.zeros((3, n))
    b1 = min(n, 2 * t)
    if name == "_wall_tile":
        fresh(0, t, t, b1, x, xl, y, yl, z, zl, zabs, one, col, np.zeros((5, t), dtype=type(one)), pc)
    else:
        fresh(0, t, t, b1, x, xl, y, yl, z, zl, one, col, np.zeros((4, t), dtype=type(one)), pc)
    return fresh.inspect_asm(fresh.signatures[0])


def compiled_asm(name: str, pos: np.ndarray, kernel) -> str:
    """Compile the CPU sum `name` afresh (no cache) with the project's policy, run it with the arguments the
    kernel passes, and return its assembly."""
    src = getattr(cpu, name)
    fresh = _jit.kernel(parallel=True, cache=False)(src.py_func)
    captured = {}
    setattr(cpu, name, lambda *args: (captured.setdefault("args", args), fresh(*args)))
    try:
        kernel(pos, np.empty_like(pos))
    finally:
        setattr(cpu, name, src)
    return fresh.inspect_asm(fresh.signatures[0])


# --- the machine's throughput, per class and type -------------------------------------------------------

@numba.njit(fastmath={"contract"}, error_model="numpy", cache=False)  # no zero-division branch
def _fma_chain(x, b, c, reps):
    for _ in range(reps):
        for i in range(x.shape[0]):
            v = x[i]
            v = v * b + c
            v = v * b + c
            v = v * b + c
            v = v * b + c
            v = v * b + c
            v = v * b + c
            v = v * b + c
            v = v * b + c
            x[i] = v
    return x


@numba.njit(fastmath={"contract"}, error_model="numpy", cache=False)  # no zero-division branch
def _sqrt_chain(x, c, reps):
    for _ in range(reps):
        for i in range(x.shape[0]):
            v = x[i]
            v = np.sqrt(v + c)
            v = np.sqrt(v + c)
            v = np.sqrt(v + c)
            v = np.sqrt(v + c)
            x[i] = v
    return x


@numba.njit(fastmath={"contract"}, error_model="numpy", cache=False)  # no zero-division branch
def _div_chain(x, c, reps):
    for _ in range(reps):
        for i in range(x.shape[0]):
            v = x[i]
            v = c / (v + c)
            v = c / (v + c)
            v = c / (v + c)
            v = c / (v + c)
            x[i] = v
    return x


def _rate(fn, ops_per_element: int, dtype, *consts) -> float:
    """Operations per second of one core: best of several timed calls on an L1-resident array."""
    x = np.full(512, 0.5, dtype=dtype)
    cs = tuple(dtype(c) for c in consts)
    reps = 2000
    fn(x, *cs, 1)
    best = float("inf")
    for _ in range(7):
        t = time.perf_counter()
        fn(x, *cs, reps)
        best = min(best, time.perf_counter() - t)
    return ops_per_element * x.size * reps / best


def machine_peaks() -> dict:
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        out = {}
        for name, dtype in (("float32", np.float32), ("float64", np.float64)):
            out[name] = {"fma_flops": 2 * _rate(_fma_chain, 8, dtype, 0.999, 0.0001),
                         "sqrt": _rate(_sqrt_chain, 4, dtype, 0.25), "div": _rate(_div_chain, 4, dtype, 0.5)}
        return out
    finally:
        numba.set_num_threads(threads)




def main(argv=None) -> int:
    command = " ".join(["python bench/roofline.py", *sys.argv[1:]])
    peaks = machine_peaks()
    rows = []
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for model_name, model in (("point", PointForces()), ("spheres I", FiniteSize(radius_for("I", N)))):
            sums_rows = (("wall reciprocal", WALL, "wall_sum_reciprocal", 2, N * (N - 1) / 2, "reciprocal"),
                         ("free tiles", FREE_SPACE, None, None, N * (N - 1) / 2, "tiles")) \
                if model_name == "point" else ()  # issue 42: each unordered pair once, both terms
            for geo_name, geo, fn, per_pair_sqrt, pairs, sums in (
                    ("free", FREE_SPACE, "free_space_sum", 1, N * (N - 1) / 2, "ordered"),
                    ("wall", WALL, "wall_sum", 2, N * N, "ordered"), *sums_rows):
                pos = ball_points(N, 0) + [0.0, 0.0, 1.77]
                for precision in ("float64", "mixed"):
                    if sums == "tiles" and precision == "float64":
                        continue  # the tiles are mixed precision only (mobility.has_tile_sum)
                    k = make_kernel(N, geo, model, precision, sums=sums)
                    if precision == "mixed" and sums != "ordered":
                        # cpu_tiles': two passes per row and rsqrt, each pass counted over its own pairs
                        tile = "_wall_tile" if geo.has_wall else "_free_tile"
                        counts = tile_pass_counts(tile_asm(tile, pos, k), 5 if geo.has_wall else 4)
                    else:
                        counts = pair_loop_counts(compiled_asm(fn, pos, k), per_pair_sqrt)
                    out = np.empty_like(pos)
                    seconds = best_of(lambda: k(pos, out))
                    typ = "float32" if precision == "mixed" else "float64"
                    pk = peaks[typ]
                    bound = max(counts.get("flops", 0) / pk["fma_flops"], counts.get("div", 0) / pk["div"],
                                counts.get("sqrt", 0) / pk["sqrt"])
                    rows.append({"model": model_name, "geometry": geo_name, "precision": precision,
                                 **{f"per_pair_{c}": counts.get(c, 0.0 if c == "rsqrt" else float("nan"))
                                    for c in (*TILE_CLASSES, "flops")},
                                 "float32_lanes": counts.get("float32_lanes", 0),
                                 "ns_per_pair": 1e9 * seconds / pairs, "bound_ns_per_pair": 1e9 * bound,
                                 "fraction_of_bound": bound / (seconds / pairs)})
    finally:
        numba.set_num_threads(threads)
    machine = cpu_model()
    write_json(OUT / "roofline.json", {"cpu": machine, "peaks_per_core": peaks, "rows": rows, "n": N}, command)
    lines = [f"# Roofline: the pair kernels against this core's own limits ({machine})", "",
             "Per core, one thread. Peaks measured here (bench/roofline.py): independent chains on an L1-resident "
             "array. Operations per pair counted in each kernel's compiled pair loop (packed instructions times "
             "their lanes, over the pairs one pass of the loop computes). Bound: the slowest class alone "
             "(flops at the FMA peak, divides, square roots), an optimistic bound. Time per pair: best of "
             f"repeated calls at N = {N} (h/D = 1.77 for the wall), pairs N(N-1)/2 in free space (each pair "
             "once), N^2 beside the wall, N(N-1)/2 for the reciprocal wall sum (each pair once, both terms: its per-pair "
             "counts are for two terms). The mixed reciprocal and free tiles sums (cpu_tiles) run each row in two "
             "passes, the inverse distances by rsqrt and one Newton step, then the rest: each pass is counted over "
             "its own pairs and the two added; an rsqrt counts as one flop.", "",
             "| type | FMA peak Gflop/s | sqrt G/s | div G/s |", "|---|---|---|---|"]
    for t, pk in peaks.items():
        lines.append(f"| {t} | {pk['fma_flops'] / 1e9:.1f} | {pk['sqrt'] / 1e9:.2f} | {pk['div'] / 1e9:.2f} |")
    lines += ["", "| model | geometry | precision | flops/pair | FMA | mul | add | div | sqrt | rsqrt | cvt | float32 lanes | "
              "ns/pair | bound ns/pair | fraction of bound |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['model']} | {r['geometry']} | {r['precision']} | {r['per_pair_flops']:.1f} | "
                     f"{r['per_pair_fma']:.1f} | {r['per_pair_mul']:.1f} | {r['per_pair_add']:.1f} | "
                     f"{r['per_pair_div']:.2f} | {r['per_pair_sqrt']:.2f} | {r['per_pair_rsqrt']:.2f} | "
                     f"{r['per_pair_cvt']:.1f} | "
                     f"{r['float32_lanes'] or ''} | {r['ns_per_pair']:.3f} | "
                     f"{r['bound_ns_per_pair']:.3f} | {r['fraction_of_bound']:.2f} |")
    (OUT / "roofline.md").write_text("\n".join(lines) + "\n" + markdown_footer(command))
    print(f"written {OUT / 'roofline.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
