"""What every integrator shares: a Result, the counted right-hand side, the sampler, the failure reasons.

Statuses follow solve_ivp: 0 reached t_end, 1 stopped by the observer, -1 failed.
`reason` names what happened in one word; `message` says it for a person,
with the time and, where there is one, the particle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# reasons
FINISHED = "finished"
OBSERVER = "observer"
STEP_COLLAPSE = "step_size_collapse"
NONFINITE = "nonfinite"
WALL = "wall_crossing"
UNSTABLE = "unstable"
MAX_STEPS = "max_steps"
SOLVER_FAILURE = "solver_failure"
STALLED = "stalled"
MAX_NFEV = "max_nfev"
STALL_STEPS = 50  # accepted steps in a row that leave t unchanged


@dataclass
class Result:
    """What integrate returns.  t and y hold the t_eval samples only (empty without t_eval, unlike
    solve_ivp's every step); the state where the run stopped is t_final, y_final."""

    method: str
    t: np.ndarray  # sample times reached, (m,)
    y: np.ndarray  # samples, (n, m) as in solve_ivp
    t_final: float
    y_final: np.ndarray
    nfev: int
    nsteps: int
    nfailed: int
    status: int
    reason: str
    message: str
    wall_time: float
    failure_time: float | None = None
    failure_particle: int | None = None
    options: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status >= 0


@dataclass
class StepFailure:
    """Why a solver's step failed, where a method knows more than its message (see driver.drive).

    diagnose: ask the model what it can tell about the state (CountingRHS.explain);
    step_counted: the failed step counts among the steps taken.
    """

    reason: str
    message: str
    t: float
    y: np.ndarray
    particle: int | None = None
    diagnose: bool = True
    step_counted: bool = False


class CountingRHS:
    """Counts every right-hand-side evaluation, whoever makes it, and notes the first non-finite one.

    The check is one O(n) sum per call, nothing beside an O(N^2) kernel.
    """

    def __init__(self, rhs):
        self.rhs = rhs
        self.calls = 0
        self.check_state = getattr(rhs, "check_state", None)
        self.diagnose = getattr(rhs, "diagnose", None)
        self._into = getattr(rhs, "into", None)
        self.nonfinite = None  # (t, component) of the first non-finite evaluation

    def _watch(self, t, out):
        if self.nonfinite is None and not math.isfinite(float(np.sum(out))):
            bad = np.flatnonzero(~np.isfinite(out))
            self.nonfinite = (float(t), int(bad[0]) if bad.size else -1)
        return out

    def __call__(self, t, y):
        self.calls += 1
        return self._watch(t, self.rhs(t, y))

    def into(self, t, y, out):
        self.calls += 1
        if self._into is not None:
            return self._watch(t, self._into(t, y, out))
        out[:] = self.rhs(t, y)
        return self._watch(t, out)

    def explain(self, y):
        """Why a failed run failed, as far as the model can tell: (reason, text, particle) or None."""
        reason, texts, particle = None, [], None
        if self.nonfinite is not None:
            t, comp = self.nonfinite
            where = f": particle {comp // 3}, component {'xyz'[comp % 3]}" if comp >= 0 else ""
            reason, particle = NONFINITE, (comp // 3 if comp >= 0 else None)
            texts.append(f"right-hand side non-finite at t = {t:.6g}{where}")
        if self.diagnose is not None and np.all(np.isfinite(y)):
            found = self.diagnose(y)
            if found is not None:
                near, text = found
                particle = near if particle is None else particle
                texts.append(text)
        return (reason, "; ".join(texts), particle) if texts else None


def state_problem(rhs: CountingRHS, y: np.ndarray, t: float):
    """(reason, message, particle) if y cannot be continued from, else None."""
    if not np.all(np.isfinite(y)):
        comp = int(np.flatnonzero(~np.isfinite(y))[0])
        return NONFINITE, f"non-finite state at t = {t:.6g}: particle {comp // 3}, component {'xyz'[comp % 3]}", comp // 3
    if rhs.check_state is not None:
        bad = rhs.check_state(y)
        if bad is not None:
            particle, what = bad
            return WALL, f"{what} at t = {t:.6g}", particle
    return None


class Sampler:
    """Collects samples at requested times and asks the observer whether to go on."""

    def __init__(self, t_eval, observer, keep: bool = True):
        self.keep = keep
        self.times = np.asarray(t_eval, dtype=float) if t_eval is not None else np.empty(0)
        self.observer = observer
        self.i = 0
        self.t: list[float] = []
        self.y: list[np.ndarray] = []
        self.stopped = False

    def pending_until(self, t: float) -> np.ndarray:
        j = np.searchsorted(self.times, t, side="right")
        return self.times[self.i : j]

    def first_after(self, t: float) -> float | None:
        """The first pending sample time after t, or None."""
        ahead = self.times[self.i:][self.times[self.i:] > t]
        return float(ahead[0]) if ahead.size else None

    def record(self, ts: float, ys: np.ndarray) -> bool:
        """Store one sample; True if the observer asks to stop."""
        self.i += 1
        ys = np.array(ys, dtype=float, copy=True)
        if self.keep or not self.t:
            self.t.append(float(ts))
            self.y.append(ys)
        else:
            self.t[-1], self.y[-1] = float(ts), ys
        if self.observer is not None and self.observer(float(ts), ys):
            self.stopped = True
        return self.stopped

    def arrays(self, n: int):
        if not self.t:
            return np.empty(0), np.empty((n, 0))
        return np.array(self.t), np.stack(self.y, axis=1)
