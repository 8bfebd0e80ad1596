"""Finite size (issue 30): do RPY spheres, at the paper's two radius rules, move the statistics toward the
experiments?

Cells are (size rule, N, h/D): the paper's models I and II (mobility.SIZE_RULES) at N = 700 and 2800, at
h/D = inf and 1.77 (the experiments' nearest distance with orientations), the paper's protocol otherwise
(ode113 at rtol 1e-3 / atol 1e-6, mixed precision, T_k = 3920 tau, the detector unchanged, no detector
variants).  Seeds are those of the point-force stores they pair with: results/ensemble_300 (N = 700,
seeds 0..299) and results/large_n (N = 2800, seeds 0..49).  One store per (size, N) under
results/finite_size/; the plan runs model I at N = 700 first, then model II at N = 700, then N = 2800, each
in rounds of seeds over both distances, so a run cut short leaves whole rounds.

The margins are the ones every study here uses, declared before any cell of this study ran
(solvers/report/equivalence.py): "not distinguishable from point forces within the margin" is claimed only
where a two one-sided test passes them.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ._jit import STORE_TARGET
from .integrators.control import Tolerance
from .protocol import PAPER_T_MAX

TARGET = STORE_TARGET  # as every study: any drop can be rerun bit for bit on an AVX2 host
ROOT = Path("results") / "finite_size"
SIZES = ("I", "II")  # the paper's radius rules, model I first
H_VALUES = (float("inf"), 1.77)
SEEDS = {700: 300, 2800: 50}  # per N, as the point-force stores they pair with
POINT_STORES = {700: Path("results") / "ensemble_300", 2800: Path("results") / "large_n" / "N2800"}
ROUND = 25  # seeds per round
PRECISION = "mixed"
CONTROL = Tolerance()  # the paper's rtol 1e-3 / atol 1e-6


@dataclass(frozen=True)
class Phase:
    """One store: a size rule at one N, over H_VALUES."""

    size: str
    n_particles: int

    @property
    def name(self) -> str:
        return f"{self.size}_N{self.n_particles}"

    def store(self, root: Path = ROOT) -> Path:
        return Path(root) / self.name


# the order the issue asks: model I at N = 700, model II at N = 700, then N = 2800
PHASES = (Phase("I", 700), Phase("II", 700), Phase("I", 2800), Phase("II", 2800))


def phase_named(name: str) -> Phase:
    for p in PHASES:
        if p.name == name:
            return p
    from .validation import InputError

    raise InputError(f"unknown finite-size phase {name!r}; known: {', '.join(p.name for p in PHASES)}")


def specs(phase: Phase, seeds: int | None = None, t_max: float = PAPER_T_MAX) -> list:
    from .ensemble import make_specs

    seeds = SEEDS[phase.n_particles] if seeds is None else seeds
    return make_specs(phase.n_particles, list(H_VALUES), seeds, "ode113", CONTROL, t_max, precision=PRECISION,
                      snapshot_seeds=0, size=phase.size)


def plan(phases=PHASES, seeds: int | None = None, root: Path = ROOT, **kw) -> list:
    """(store, spec) pairs: phase after phase, each in rounds of ROUND seeds over both distances."""
    out = []
    for ph in phases:
        path = ph.store(root)
        ss = specs(ph, seeds, **kw)
        top = max(s.scene.seed for s in ss) + 1
        out += [(path, s) for lo in range(0, top, ROUND) for s in ss if lo <= s.scene.seed < lo + ROUND]
    return out


def run(phases, executor, seeds: int | None = None, root: Path = ROOT, progress: bool = True, **kw) -> dict:
    """Run or extend each phase's store; resumable (finished drops are kept); returns {phase name: counts}."""
    from .ensemble import run_plan

    counts = run_plan(plan(phases, seeds, root, **kw), executor, progress)
    return {ph.name: counts[str(ph.store(root))] for ph in phases}
