"""The one interface every integrator meets: a Result, and the loop that samples and checks.

Statuses follow solve_ivp: 0 reached t_end, 1 stopped by the observer, -1 failed.
`reason` names what happened in one word; `message` says it for a person,
with the time and, where there is one, the particle.
"""
from __future__ import annotations

import math
import time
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


def failure(method, sampler, t, y, rhs, nsteps, nfailed, started, options, reason, message):
    """End a run with status -1, adding what the model can tell about the cause."""
    particle = None
    why = rhs.explain(y)
    if why is not None:
        new_reason, text, particle = why
        reason = new_reason or reason
        message = f"{message}; {text}"
    return finish(method, sampler, t, y, rhs, nsteps, nfailed, started, options, -1, reason, message,
                  failure_time=float(t) if why is None or rhs.nonfinite is None else rhs.nonfinite[0],
                  particle=particle)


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


def finish(method, sampler, t, y, rhs, nsteps, nfailed, started, options, status=0, reason=FINISHED,
           message=None, failure_time=None, particle=None) -> Result:
    ts, ys = sampler.arrays(len(y))
    if message is None:
        message = {FINISHED: f"reached t = {t:.6g}", OBSERVER: f"stopped by the observer at t = {t:.6g}"}[reason]
    return Result(method=method, t=ts, y=ys, t_final=float(t), y_final=np.array(y, copy=True),
                  nfev=rhs.calls, nsteps=nsteps, nfailed=nfailed, status=status, reason=reason,
                  message=message, wall_time=time.perf_counter() - started, failure_time=failure_time,
                  failure_particle=particle, options=dict(options))


def over_budget(name: str, counted: CountingRHS, max_nfev, t: float, nsteps: int) -> str | None:
    """The max_nfev failure message once the evaluations exceed the budget, else None."""
    if max_nfev is None or counted.calls <= max_nfev:
        return None
    return (f"{name}: {counted.calls} right-hand-side evaluations exceed max_nfev = {max_nfev} at t = {t:.6g} "
            f"({counted.calls / max(nsteps, 1):.1f} per step)")


def run_odesolver(name, cls, rhs, y0, t0, t1, sampler, max_steps, options, max_nfev=None,
                  **solver_options) -> Result:
    """Drive any scipy OdeSolver step by step: sample by dense output, check every accepted step.

    max_nfev: a budget of right-hand-side evaluations, checked after each step (so one step's
    evaluations, e.g. a finite-difference Jacobian, may overshoot it).
    """
    started = time.perf_counter()
    counted = CountingRHS(rhs)
    y0 = np.array(y0, dtype=float)
    if sampler.pending_until(t0).size and sampler.record(t0, y0):
        return finish(name, sampler, t0, y0, counted, 0, 0, started, options, 1, OBSERVER)
    solver = cls(counted, t0, y0, t1, **solver_options)
    if counted.nonfinite is not None:  # SciPy's first-step choice would loop forever on it
        return failure(name, sampler, t0, y0, counted, 0, 0, started, options, NONFINITE,
                       f"{name}: the right-hand side is not finite at the initial state (t = {t0:.6g})")
    nsteps = 0
    stuck = 0
    while solver.status == "running":
        t_before = solver.t
        message = solver.step()
        nfailed = getattr(solver, "nfailed", 0)
        if solver.status == "failed":
            reason = STEP_COLLAPSE if "step size" in str(message).lower() else SOLVER_FAILURE
            if "non-finite" in str(message):
                reason = NONFINITE
            return failure(name, sampler, solver.t, solver.y, counted, nsteps, nfailed, started, options,
                           reason, f"{name}: {message} (at t = {solver.t:.6g})")
        nsteps += 1
        t, y = solver.t, solver.y
        stuck = stuck + 1 if t == t_before else 0
        if stuck >= STALL_STEPS:
            return failure(name, sampler, t, y, counted, nsteps, nfailed, started, options, STALLED,
                           f"{name}: stalled at t = {t:.6g}: {stuck} steps without advancing "
                           f"(max |y| = {float(np.max(np.abs(y))):.3g})")
        bad = state_problem(counted, y, t)
        if bad is not None:
            reason, msg, particle = bad
            return finish(name, sampler, t, y, counted, nsteps, nfailed, started, options, -1, reason,
                          f"{name}: {msg}", failure_time=float(t), particle=particle)
        due = sampler.pending_until(t)
        if due.size:
            dense = solver.dense_output() if np.any(due != t) else None
            for ts in due:
                if sampler.record(ts, y if ts == t else dense(ts)):
                    return finish(name, sampler, ts, sampler.y[-1], counted, nsteps, nfailed, started,
                                  options, 1, OBSERVER)
        spent = over_budget(name, counted, max_nfev, t, nsteps) if solver.status == "running" else None
        if spent is not None:
            return failure(name, sampler, t, y, counted, nsteps, nfailed, started, options, MAX_NFEV, spent)
        if nsteps >= max_steps and solver.status == "running":
            return failure(name, sampler, t, y, counted, nsteps, nfailed, started, options, MAX_STEPS,
                           f"{name}: {nsteps} steps reached max_steps at t = {t:.6g} without reaching "
                           f"t_end = {t1:.6g}")
    return finish(name, sampler, solver.t, solver.y, counted, nsteps, getattr(solver, "nfailed", 0),
                  started, options)
