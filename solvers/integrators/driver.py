"""The one loop that drives every method: an OdeSolver stepped one step at a time, as solve_ivp does.

Each accepted step is checked (stall, non-finite state, wall crossing), the
samples due are taken (by the solver's dense output between steps), the
observer may stop the run, and the evaluation budget and the step limit are
checked.  Every way a run ends goes through one RunContext, so a result needs
only its status, reason and message; the context knows the rest.
"""
from __future__ import annotations

import time

import numpy as np

from .base import (FINISHED, MAX_NFEV, MAX_STEPS, NONFINITE, OBSERVER, SOLVER_FAILURE, STALL_STEPS, STALLED,
                   STEP_COLLAPSE, CountingRHS, Result, Sampler, state_problem)
from .control import Control


class RunContext:
    """One run's bookkeeping: its name, sampler, counted right-hand side, clock, options and step counts."""

    def __init__(self, name: str, rhs, sampler: Sampler, control: Control):
        self.started = time.perf_counter()
        self.name = name
        self.sampler = sampler
        self.counted = CountingRHS(rhs)
        self.options = control.options()
        self.nsteps = 0
        self.nfailed = 0

    def finish(self, t, y, status=0, reason=FINISHED, message=None, failure_time=None, particle=None) -> Result:
        ts, ys = self.sampler.arrays(len(y))
        if message is None:
            message = {FINISHED: f"reached t = {t:.6g}", OBSERVER: f"stopped by the observer at t = {t:.6g}"}[reason]
        return Result(method=self.name, t=ts, y=ys, t_final=float(t), y_final=np.array(y, copy=True),
                      nfev=self.counted.calls, nsteps=self.nsteps, nfailed=self.nfailed, status=status,
                      reason=reason, message=message, wall_time=time.perf_counter() - self.started,
                      failure_time=failure_time, failure_particle=particle, options=dict(self.options))

    def failure(self, t, y, reason, message) -> Result:
        """End with status -1, adding what the model can tell about the cause."""
        particle = None
        why = self.counted.explain(y)
        if why is not None:
            new_reason, text, particle = why
            reason = new_reason or reason
            message = f"{message}; {text}"
        at = float(t) if why is None or self.counted.nonfinite is None else self.counted.nonfinite[0]
        return self.finish(t, y, -1, reason, message, failure_time=at, particle=particle)

    def over_budget(self, max_nfev, t: float) -> str | None:
        """The max_nfev failure message once the evaluations exceed the budget, else None."""
        calls = self.counted.calls
        if max_nfev is None or calls <= max_nfev:
            return None
        return (f"{self.name}: {calls} right-hand-side evaluations exceed max_nfev = {max_nfev} at t = {t:.6g} "
                f"({calls / max(self.nsteps, 1):.1f} per step)")


def _reason_of(message: str) -> str:
    """A failure reason read from an OdeSolver's message (SciPy's own solvers give only text)."""
    text = str(message)
    if "non-finite" in text:
        return NONFINITE
    return STEP_COLLAPSE if "step size" in text.lower() else SOLVER_FAILURE


def drive(name: str, cls, rhs, y0, t0: float, t1: float, sampler: Sampler, control: Control,
          max_steps: int) -> Result:
    """Integrate with the OdeSolver class `cls` under `control`; never raises for a failed integration."""
    ctx = RunContext(name, rhs, sampler, control)
    y0 = np.array(y0, dtype=float)
    steps_needed = getattr(cls, "steps_needed", None)  # a fixed step knows its cost before it starts
    needed = steps_needed(t0, t1, control.dt) if steps_needed is not None else 0
    if needed > max_steps:
        return ctx.finish(t0, y0, -1, MAX_STEPS, f"{name}: dt = {control.dt:g} needs {needed} steps, more than "
                                                 f"max_steps = {max_steps}", failure_time=t0)
    if sampler.pending_until(t0).size and sampler.record(t0, y0):
        return ctx.finish(t0, y0, 1, OBSERVER)
    extra = {"first_output": sampler.first_after(t0)} if getattr(cls, "USES_FIRST_OUTPUT", False) else {}
    solver = cls(ctx.counted, t0, y0, t1, **control.solver_options(), **extra)
    if ctx.counted.nonfinite is not None:  # SciPy's first-step choice would loop forever on it
        return ctx.failure(t0, y0, NONFINITE,
                           f"{name}: the right-hand side is not finite at the initial state (t = {t0:.6g})")
    stuck = 0
    while solver.status == "running":
        t_before = solver.t
        message = solver.step()
        ctx.nfailed = getattr(solver, "nfailed", 0)
        if solver.status == "failed":
            why = getattr(solver, "failure_detail", None)
            if why is None:
                return ctx.failure(solver.t, solver.y, _reason_of(message), f"{name}: {message} (at t = {solver.t:.6g})")
            ctx.nsteps += why.step_counted
            if why.diagnose:
                return ctx.failure(why.t, why.y, why.reason, why.message)
            return ctx.finish(why.t, why.y, -1, why.reason, why.message, failure_time=why.t, particle=why.particle)
        ctx.nsteps += 1
        t, y = solver.t, solver.y
        stuck = stuck + 1 if t == t_before else 0
        if stuck >= STALL_STEPS:
            return ctx.failure(t, y, STALLED, f"{name}: stalled at t = {t:.6g}: {stuck} steps without advancing "
                                              f"(max |y| = {float(np.max(np.abs(y))):.3g})")
        bad = state_problem(ctx.counted, y, t)
        if bad is not None:
            reason, msg, particle = bad
            return ctx.finish(t, y, -1, reason, f"{name}: {msg}", failure_time=float(t), particle=particle)
        due = sampler.pending_until(t)
        if due.size:
            dense = solver.dense_output() if np.any(due != t) else None
            for ts in due:
                if sampler.record(ts, y if ts == t else dense(ts)):
                    return ctx.finish(ts, sampler.y[-1], 1, OBSERVER)
        spent = ctx.over_budget(control.max_nfev, t) if solver.status == "running" else None
        if spent is not None:
            return ctx.failure(t, y, MAX_NFEV, spent)
        if ctx.nsteps >= max_steps and solver.status == "running":
            return ctx.failure(t, y, MAX_STEPS, f"{name}: {ctx.nsteps} steps reached max_steps at t = {t:.6g} "
                                                f"without reaching t_end = {t1:.6g}")
    summary = getattr(solver, "summary", None)  # what a method has to say about a finished run
    return ctx.finish(solver.t, solver.y,
                      message=None if summary is None else f"reached t = {solver.t:.6g}; {summary()}")

