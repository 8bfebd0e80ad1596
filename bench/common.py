"""Shared pieces of the benchmarks: scenes, reference solutions, writing results."""
from __future__ import annotations

import functools
import math
import time

from solvers import METHODS, FixedStep, Scene, Tolerance, integrate

SCENES = {"free": math.inf, "h1": 1.0}
REF_TOL = 1e-12


def scene(name: str, n: int = 700, seed: int = 0) -> Scene:
    return Scene(n, SCENES[name], seed=seed)


@functools.lru_cache(maxsize=None)
def reference(name: str, horizons: tuple, n: int = 700, seed: int = 0):
    """DOP853 at rtol 1e-12 (atol 1e-15): positions at the horizons, (n_horizons, 3N)."""
    sc = scene(name, n, seed)
    res = integrate(sc.rhs(), sc.y0(), (0.0, max(horizons)), "dop853", rtol=REF_TOL, atol=1e-15,
                    t_eval=list(horizons))
    assert res.status == 0, res.message
    return res.y.T.copy(), res


def control_at(method: str, level: float):
    """The benchmarks' accuracy level as a control: rtol = level, atol = 1e-3 level; or dt = level."""
    return Tolerance(level, level * 1e-3) if METHODS[method].adaptive else FixedStep(level)


def paper_control(method: str, dt: float):
    """The paper's tolerance for an adaptive method; the fixed step dt for a fixed-step one."""
    return Tolerance() if METHODS[method].adaptive else FixedStep(dt)


# Set by conftest from the command line: why this run is a partial selection (-k, -m, a node id, --lf...),
# or None.  A partial run must not overwrite a result file with a subset of its rows.
PARTIAL: str | None = None


def partial_selection(config) -> str | None:
    """The reason a benchmark run covers only part of its modules' tests, or None for a whole run."""
    opt = config.option
    if getattr(opt, "keyword", ""):
        return f"-k {opt.keyword!r}"
    if getattr(opt, "markexpr", ""):
        return f"-m {opt.markexpr!r}"
    if getattr(opt, "lf", False) or getattr(opt, "failedfirst", False):
        return "--lf/--ff"
    if getattr(opt, "deselect", None):
        return "--deselect"
    named = [a for a in config.args if "::" in a]
    return f"node id {named[0]}" if named else None


def publish(results_dir, stem: str, payload: dict, lines: list[str], command: str) -> None:
    """results/<stem>.json (payload + provenance) and results/<stem>.md (lines + provenance footer).

    Only from a whole run: a partial selection would replace a complete set of rows by a subset.
    """
    from solvers.provenance import markdown_footer, write_json

    if PARTIAL is not None:
        print(f"\nbench: results/{stem}.* not written: this run is a partial selection ({PARTIAL}); "
              "run the whole module to publish")
        return

    write_json(results_dir / f"{stem}.json", payload, command)
    (results_dir / f"{stem}.md").write_text("\n".join(lines) + "\n" + markdown_footer(command))


def best_of(fn, budget_s: float = 1.0, rounds_max: int = 300) -> float:
    """The best of repeated calls of fn: one call first (compilation, caches), then calls until budget_s has
    passed and at least 5 were timed (at most rounds_max).  The one timing rule of the bench scripts."""
    fn()
    times, start = [], time.perf_counter()
    while len(times) < rounds_max and (time.perf_counter() - start < budget_s or len(times) < 5):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(min(times))
