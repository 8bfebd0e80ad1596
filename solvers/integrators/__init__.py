"""One registry, one interface: `integrate(rhs, y0, t_span, method, **options) -> Result`.

Every method runs every right-hand side rhs(t, y) (free space, wall, any N).
Options:
  rtol, atol    adaptive methods (defaults: the paper's 1e-3 and 1e-6)
  dt            fixed-step methods (required; refused by adaptive ones)
  t_eval        sample times (sorted, inside t_span), by dense output or exact stepping
  observer      observer(t, y) called at each sample; a truthy return stops the run (status 1)
  max_steps     accepted steps allowed before the run is stopped (status -1, reason max_steps)
  max_nfev      adaptive methods: right-hand-side evaluations allowed (status -1, reason max_nfev),
                checked after each step (vode-adams: at each sample time); a budget for methods
                whose cost can explode (LSODA's finite-difference Jacobian after a switch to BDF
                costs 3N + 1 evaluations)
  max_step, first_step   adaptive methods only
  keep_samples  False: samples go to the observer only, Result.y holds just the last one
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..validation import InputError, InputTypeError, positive_finite, positive_int
from .abm4 import run_abm4
from .base import Result, Sampler, run_odesolver
from .ode113 import ODE113
from .scipy_peers import run_dop853, run_lsoda, run_vode_adams


def _run_ode113(rhs, y0, t0, t1, sampler, rtol, atol, max_steps, options, max_step=np.inf, first_step=None,
                max_nfev=None):
    return run_odesolver("ode113", ODE113, rhs, y0, t0, t1, sampler, max_steps, options, max_nfev, rtol=rtol,
                         atol=atol,
                         max_step=max_step, first_step=first_step)


@dataclass(frozen=True)
class Method:
    name: str
    run: Callable
    adaptive: bool
    norm: str  # how a step's error is measured
    summary: str


SOLVERS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("ode113", _run_ode113, True, "max",
               "variable-step, variable-order Adams-Bashforth-Moulton PECE (orders 1-12), MATLAB ode113's method"),
        Method("vode-adams", run_vode_adams, True, "rms", "SciPy VODE, Adams (orders 1-12), functional iteration"),
        Method("lsoda", run_lsoda, True, "rms", "SciPy LSODA: Adams with automatic switch to BDF"),
        Method("abm4", run_abm4, False, "none", "fixed-step AB4-AM4 PECE, RK4 starter"),
        Method("dop853", run_dop853, True, "rms", "SciPy DOP853 explicit Runge-Kutta 8(5,3), the reference"),
    )
}

PAPER_RTOL, PAPER_ATOL = 1e-3, 1e-6


def method(name: str) -> Method:
    if not isinstance(name, str) or name not in SOLVERS:
        raise InputError(f"method must be one of {', '.join(SOLVERS)}; got {name!r}")
    return SOLVERS[name]


def integrate(rhs, y0, t_span, method: str = "ode113", *, t_eval=None, observer=None, rtol=None,
              atol=None, dt=None, max_steps: int = 1_000_000, max_step=None, first_step=None,
              keep_samples: bool = True, max_nfev: int | None = None) -> Result:
    """Integrate dy/dt = rhs(t, y) from t_span[0] to t_span[1] with a registered method."""
    m = globals()["method"](method)
    y0 = np.asarray(y0, dtype=float)
    if y0.ndim != 1 or y0.size == 0 or not np.all(np.isfinite(y0)):
        raise InputError(f"y0 must be a finite non-empty 1-D array, got shape {y0.shape}")
    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise InputTypeError(f"t_span must be a pair of numbers (t0, t1), got {t_span!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise InputError(f"t_span must be finite with t1 > t0, got {t_span!r}")
    max_steps = positive_int(max_steps, "max_steps")
    max_nfev = None if max_nfev is None else positive_int(max_nfev, "max_nfev")
    if t_eval is not None:
        t_eval = np.asarray(t_eval, dtype=float)
        if t_eval.ndim != 1 or np.any(np.diff(t_eval) < 0) or (t_eval.size and (t_eval[0] < t0 or t_eval[-1] > t1)):
            raise InputError("t_eval must be a sorted 1-D array inside t_span")
    sampler = Sampler(t_eval, observer, keep=keep_samples)
    if m.adaptive:
        if dt is not None:
            raise InputTypeError(f"{m.name} is adaptive: it takes rtol/atol, not dt")
        rtol = PAPER_RTOL if rtol is None else positive_finite(rtol, "rtol")
        atol = PAPER_ATOL if atol is None else positive_finite(atol, "atol")
        max_step = np.inf if max_step is None else positive_finite(max_step, "max_step")
        first_step = None if first_step is None else positive_finite(first_step, "first_step")
        options = {"rtol": rtol, "atol": atol}
        return m.run(rhs, y0, t0, t1, sampler, rtol, atol, max_steps, options, max_step=max_step,
                     first_step=first_step, max_nfev=max_nfev)
    if dt is None:
        raise InputError(f"{m.name} is a fixed-step method and needs dt (the step size); none was given")
    if any(v is not None for v in (rtol, atol, max_step, first_step, max_nfev)):
        raise InputTypeError(f"{m.name} is fixed-step: it takes dt, not rtol/atol/max_step/first_step/max_nfev "
                        "(its cost is fixed by dt)")
    dt = positive_finite(dt, "dt")
    return m.run(rhs, y0, t0, t1, sampler, dt, max_steps, {"dt": dt})


__all__ = ["SOLVERS", "Method", "Result", "integrate", "method", "ODE113", "PAPER_RTOL", "PAPER_ATOL"]
