"""Fixed-step fourth-order Adams-Bashforth-Moulton PECE.

Predictor AB4:  y* = y_n + h/24 (55 f_n - 59 f_{n-1} + 37 f_{n-2} - 9 f_{n-3})
Corrector AM4:  y_{n+1} = y_n + h/24 (9 f(y*) + 19 f_n - 5 f_{n-1} + f_{n-2})
Starter: three classical RK4 steps (also order 4, so the global order is 4).
Two evaluations per step.  Milne's device, |y_{n+1} - y*| * 19/270, is the
local error estimate used only to recognise a blow-up: past the PECE
stability limit the estimate grows geometrically, and the run stops once it
exceeds BLOWUP_FRACTION of the state's size, before it overflows.

The stepping loop stays in Python: per step it is a handful of fused array
updates of size 3N beside two O(N^2) kernel calls, and a profile shows it
well under 1% of the time at N = 700, so compiling it would not pay.
"""
from __future__ import annotations

import time

import numpy as np

from .base import MAX_STEPS, NONFINITE, UNSTABLE, CountingRHS, Result, failure, finish, state_problem

AB4 = np.array([55.0, -59.0, 37.0, -9.0]) / 24.0  # f_n, f_{n-1}, f_{n-2}, f_{n-3}
AM4 = np.array([9.0, 19.0, -5.0, 1.0]) / 24.0  # f_{n+1}*, f_n, f_{n-1}, f_{n-2}
MILNE = 19.0 / 270.0
BLOWUP_FRACTION = 0.1


def _rk4(rhs, t, y, h, f0):
    k2 = rhs(t + 0.5 * h, y + 0.5 * h * f0)
    k3 = rhs(t + 0.5 * h, y + 0.5 * h * k2)
    k4 = rhs(t + h, y + h * k3)
    return y + (h / 6.0) * (f0 + 2.0 * k2 + 2.0 * k3 + k4)


def run_abm4(rhs, y0, t0, t1, sampler, dt, max_steps, options) -> Result:
    started = time.perf_counter()
    counted = CountingRHS(rhs)
    name = "abm4"
    y = np.array(y0, dtype=float)
    n_steps_total = int(np.ceil((t1 - t0) / dt - 1e-12))
    if n_steps_total > max_steps:
        return finish(name, sampler, t0, y, counted, 0, 0, started, options, -1, MAX_STEPS,
                      f"abm4: dt = {dt:g} needs {n_steps_total} steps, more than max_steps = {max_steps}",
                      failure_time=t0)
    # the last step is shortened only if t1 - t0 is not a multiple of dt: then the
    # history is no longer equally spaced, so that step is taken with RK4
    hist = np.empty((4, y.size))  # f_n, f_{n-1}, f_{n-2}, f_{n-3}
    hist[0] = counted(t0, y)
    if counted.nonfinite is not None:
        return failure(name, sampler, t0, y, counted, 0, 0, started, options, NONFINITE,
                       f"abm4: the right-hand side is not finite at the initial state (t = {t0:.6g})")
    t = t0
    nsteps = 0
    worst = 0.0  # largest Milne estimate seen: a fixed step has no error control, so say how big it got
    if sampler.pending_until(t0).size and sampler.record(t0, y):
        return finish(name, sampler, t0, y, counted, 0, 0, started, options, 1, "observer")
    while nsteps < n_steps_total:
        h = min(dt, t1 - t)
        t_new = t1 if nsteps == n_steps_total - 1 else t0 + (nsteps + 1) * dt
        if nsteps < 3 or h != dt:
            y_new = _rk4(counted, t, y, t_new - t, hist[0])
            f_new = counted(t_new, y_new)
            if counted.nonfinite is not None:
                return failure(name, sampler, t_new, y_new, counted, nsteps + 1, 0, started, options,
                               NONFINITE, f"abm4: RK4 starter step to t = {t_new:.6g} failed")
        else:
            y_pred = y + h * (AB4 @ hist)
            f_pred = counted(t_new, y_pred)
            y_new = y + h * (AM4[0] * f_pred + AM4[1:] @ hist[:3])
            f_new = counted(t_new, y_new)
            if counted.nonfinite is not None:
                return failure(name, sampler, t_new, y_new, counted, nsteps + 1, 0, started, options,
                               NONFINITE, f"abm4: step to t = {t_new:.6g} failed")
            scale = max(1.0, float(np.max(np.abs(y_new))))
            est = MILNE * float(np.max(np.abs(y_new - y_pred)))
            worst = max(worst, est)
            if not est <= BLOWUP_FRACTION * scale:  # also catches NaN
                return finish(name, sampler, t_new, y_new, counted, nsteps + 1, 0, started, options, -1,
                              UNSTABLE,
                              f"abm4: blew up at t = {t_new:.6g} with dt = {dt:g}: local error estimate "
                              f"{est:.3g} exceeds {BLOWUP_FRACTION:g} of the state size {scale:.3g} "
                              f"(past the AB4-AM4 PECE stability limit?)", failure_time=t_new,
                              particle=int(np.argmax(np.abs(y_new - y_pred))) // 3)
        hist[1:] = hist[:-1]
        hist[0] = f_new
        nsteps += 1
        bad = state_problem(counted, y_new, t_new)
        if bad is not None:
            reason, msg, particle = bad
            return finish(name, sampler, t_new, y_new, counted, nsteps, 0, started, options, -1, reason,
                          f"abm4: {msg}", failure_time=t_new, particle=particle)
        due = sampler.pending_until(t_new)
        for ts in due:
            # exact stepping: samples at step points; between them, cubic Hermite from the two ends
            ys = y_new if ts == t_new else _hermite(t, y, hist[1], t_new, y_new, f_new, ts)
            if sampler.record(ts, ys):
                return finish(name, sampler, ts, ys, counted, nsteps, 0, started, options, 1, "observer")
        t, y = t_new, y_new
    return finish(name, sampler, t, y, counted, nsteps, 0, started, options,
                  message=f"reached t = {t:.6g}; largest local error estimate (Milne) {worst:.3g} per step")


def _hermite(ta, ya, fa, tb, yb, fb, t):
    h = tb - ta
    s = (t - ta) / h
    h00 = (1 + 2 * s) * (1 - s) ** 2
    h10 = s * (1 - s) ** 2
    h01 = s * s * (3 - 2 * s)
    h11 = s * s * (s - 1)
    return h00 * ya + h10 * h * fa + h01 * yb + h11 * h * fb
