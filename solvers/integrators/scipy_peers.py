"""SciPy's own codes behind our interface: VODE (Adams), LSODA, DOP853.

Error norms differ from ode113's, and that matters for N-body problems:
- VODE and LSODA (ODEPACK) accept a step when the weighted RMS norm
  sqrt(mean((e_i / (rtol |y_i| + atol))^2)) <= 1, so one component among 3N
  may err by up to sqrt(3N) times its tolerance (about 46x at N = 700).
- DOP853 (Hairer) also uses an RMS norm; it is used at tight tolerance as the
  reference solution, where the norm hardly matters.
"""
from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.integrate import DOP853, LSODA, ode

from .base import (MAX_NFEV, MAX_STEPS, NONFINITE, OBSERVER, SOLVER_FAILURE, STALLED, STEP_COLLAPSE, CountingRHS,
                   failure, finish, over_budget, run_odesolver, state_problem)

VODE_CHUNK = 5000  # internal steps per call; a chunk that leaves t (almost) unchanged is a stall


def run_lsoda(rhs, y0, t0, t1, sampler, rtol, atol, max_steps, options, max_step=np.inf, first_step=None,
              max_nfev=None):
    """LSODA (ODEPACK, via scipy.integrate.LSODA): Adams, switching to BDF if it finds stiffness. RMS norm."""
    return run_odesolver("lsoda", LSODA, rhs, y0, t0, t1, sampler, max_steps, options, max_nfev, rtol=rtol,
                         atol=atol,
                         max_step=max_step, first_step=first_step)


def run_dop853(rhs, y0, t0, t1, sampler, rtol, atol, max_steps, options, max_step=np.inf, first_step=None,
              max_nfev=None):
    """DOP853 (Hairer's explicit Runge-Kutta 8(5,3)): the tight-tolerance reference. RMS norm."""
    return run_odesolver("dop853", DOP853, rhs, y0, t0, t1, sampler, max_steps, options, max_nfev, rtol=rtol,
                         atol=atol, max_step=max_step, first_step=first_step)


_VODE_FLAGS = {
    -1: (MAX_STEPS, "excess work done on this call"),
    -2: (SOLVER_FAILURE, "excess accuracy requested (tolerances too small)"),
    -3: (SOLVER_FAILURE, "illegal input detected"),
    -4: (STEP_COLLAPSE, "repeated error test failures (step size collapsed)"),
    -5: (STEP_COLLAPSE, "repeated convergence failures"),
    -6: (STEP_COLLAPSE, "error weight became zero"),
}


def run_vode_adams(rhs, y0, t0, t1, sampler, rtol, atol, max_steps, options, max_step=np.inf,
                   first_step=None, max_nfev=None):
    """VODE's Adams method (scipy.integrate.ode('vode', method='adams')), functional iteration.

    Weighted RMS error norm (see the module docstring).  VODE is driven to each
    sample time in its normal mode (it steps past and interpolates), so states
    are checked at the samples and at t_end, not at every internal step.
    """
    started = time.perf_counter()
    counted = CountingRHS(rhs)
    y0 = np.array(y0, dtype=float)
    if sampler.pending_until(t0).size and sampler.record(t0, y0):
        return finish("vode-adams", sampler, t0, y0, counted, 0, 0, started, options, 1, OBSERVER)
    counted(t0, y0)  # one evaluation up front: VODE would spin on a non-finite start
    if counted.nonfinite is not None:
        return failure("vode-adams", sampler, t0, y0, counted, 0, 0, started, options, NONFINITE,
                       f"vode-adams: the right-hand side is not finite at the initial state (t = {t0:.6g})")
    solver = ode(counted)
    solver.set_integrator("vode", method="adams", with_jacobian=False, rtol=rtol, atol=atol,
                          nsteps=VODE_CHUNK, max_step=0.0 if not np.isfinite(max_step) else max_step,
                          first_step=0.0 if first_step is None else first_step)
    solver.set_initial_value(y0, t0)
    steps_before_restarts = 0
    targets = list(sampler.times[sampler.i:][sampler.times[sampler.i:] > t0])
    if not targets or targets[-1] < t1:
        targets.append(t1)

    def nsteps():
        return steps_before_restarts + int(solver._integrator.iwork[10])  # NST: steps since (re)start

    def nfailed():
        return int(solver._integrator.iwork[20]) if len(solver._integrator.iwork) > 20 else 0  # NETF

    t = t0
    for target in targets:
        while True:
            t_start = t
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # VODE's own warnings become our message below
                y = solver.integrate(target)
            t = float(solver.t)
            flag = solver.get_return_code()
            if solver.successful() or flag != -1 or counted.nonfinite is not None:
                break
            # a chunk of VODE_CHUNK steps ran out before the sample time
            if t - t_start <= 1e-9 * (t1 - t0):
                return failure("vode-adams", sampler, t, y, counted, nsteps(), nfailed(), started, options,
                               STALLED, f"vode-adams: stalled at t = {t:.6g}: {VODE_CHUNK} steps "
                               f"advanced t by {t - t_start:.3g}")
            if nsteps() >= max_steps:
                return failure("vode-adams", sampler, t, y, counted, nsteps(), nfailed(), started, options,
                               MAX_STEPS, f"vode-adams: {nsteps()} steps reached max_steps at t = {t:.6g}")
            spent = over_budget("vode-adams", counted, max_nfev, t, nsteps())
            if spent is not None:
                return failure("vode-adams", sampler, t, y, counted, nsteps(), nfailed(), started, options,
                               MAX_NFEV, spent)
            steps_before_restarts = nsteps()
            solver.set_initial_value(y, t)
        if not solver.successful():
            reason, what = _VODE_FLAGS.get(flag, (SOLVER_FAILURE, f"istate {flag}"))
            return failure("vode-adams", sampler, t, y, counted, nsteps(), nfailed(), started, options,
                           reason, f"vode-adams: {what} at t = {t:.6g}")
        spent = over_budget("vode-adams", counted, max_nfev, t, nsteps()) if t < t1 else None
        if spent is not None:
            return failure("vode-adams", sampler, t, y, counted, nsteps(), nfailed(), started, options, MAX_NFEV,
                           spent)
        bad = state_problem(counted, y, t)
        if bad is not None:
            reason, msg, particle = bad
            return finish("vode-adams", sampler, t, y, counted, nsteps(), nfailed(), started, options, -1,
                          reason, f"vode-adams: {msg}", failure_time=t, particle=particle)
        if sampler.pending_until(t).size and sampler.record(t, y):
            return finish("vode-adams", sampler, t, y, counted, nsteps(), nfailed(), started, options, 1,
                          OBSERVER)
    return finish("vode-adams", sampler, t, y, counted, nsteps(), nfailed(), started, options)
