"""One registry, one interface: `integrate(rhs, y0, t_span, method, control) -> Result`.

Every method is an OdeSolver (SciPy's class; ours where SciPy has none), driven
by one loop (driver.drive), and runs every right-hand side rhs(t, y) (free
space, wall, any N).  The registry maps names to solver classes, as solve_ivp's
METHODS does, and says which accuracy control each takes (control.py):

  control       a Tolerance (adaptive methods; default: the paper's rtol 1e-3, atol 1e-6) or a
                FixedStep (fixed-step methods; required), or loose keyword options instead:
                rtol, atol, max_nfev, max_step, first_step / dt, turned into one by Method.control_from
  t_eval        sample times (sorted, inside t_span), by dense output
  observer      observer(t, y) called at each sample; a truthy return stops the run (status 1)
  max_steps     accepted steps allowed before the run is stopped (status -1, reason max_steps)
  keep_samples  False: samples go to the observer only, Result.y holds just the last one
"""
from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, fields, replace

import numpy as np
from scipy.integrate import DOP853, LSODA, OdeSolver

from ..plugins import Provider, Registry
from ..protocol import PAPER_ATOL, PAPER_RTOL
from ..validation import InputError, InputTypeError, positive_int
from .abm4 import ABM4
from .base import Result, Sampler
from .control import Control, FixedStep, Tolerance, control_from
from .driver import drive
from .ode113 import ODE113, ODE113PEC
from .vode import VodeAdams


@dataclass(frozen=True)
class Method:
    name: str
    solver: type  # an OdeSolver subclass
    control: type  # the accuracy control it accepts: Tolerance or FixedStep
    norm: str  # how a step's error is measured
    summary: str
    provider: Provider | None = None  # None: a built-in; else who supplies the plugin, and its version

    @property
    def adaptive(self) -> bool:
        return self.control is Tolerance

    def control_from(self, flag=lambda option: option, **given) -> Control:
        """This method's control from loose options (None: not given); the one place the rule is enforced."""
        return control_from(self.name, self.control, flag, **given)

    def check(self, control) -> Control:
        if not isinstance(control, self.control):
            raise InputTypeError(f"{self.name} takes a {self.control.__name__} control, got {control!r}")
        return control


BUILTIN_METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("ode113", ODE113, Tolerance, "max",
               "variable-step, variable-order Adams-Bashforth-Moulton PECE (orders 1-12), MATLAB ode113's method"),
        Method("ode113-pec", ODE113PEC, Tolerance, "max",
               "ode113's method in PEC mode: one evaluation per step, the predicted point's slope kept"),
        Method("vode-adams", VodeAdams, Tolerance, "rms", "SciPy VODE, Adams (orders 1-12), functional iteration"),
        Method("lsoda", LSODA, Tolerance, "rms", "SciPy LSODA: Adams with automatic switch to BDF"),
        Method("abm4", ABM4, FixedStep, "none", "fixed-step AB4-AM4 PECE, RK4 starter"),
        Method("dop853", DOP853, Tolerance, "rms", "SciPy DOP853 explicit Runge-Kutta 8(5,3), the reference"),
    )
}
CONTROL_KINDS = {"tolerance": Tolerance, "fixed-step": FixedStep}  # a plugin's `control` attribute, spelled


def method_from_plugin(name: str, obj, provider: Provider) -> Method:
    """A plugin's Method: a Method as given (under its registered name), or an OdeSolver subclass whose class
    attributes `control` ("tolerance", the default, or "fixed-step") and `norm` say what Method says."""
    if isinstance(obj, Method):
        return replace(obj, name=name, provider=provider)
    if not (isinstance(obj, type) and issubclass(obj, OdeSolver)):
        raise TypeError(f"{obj!r} is neither an OdeSolver subclass nor a solvers.integrators.Method")
    kind = getattr(obj, "control", "tolerance")
    if kind not in CONTROL_KINDS:
        raise ValueError(f"{obj.__name__}.control must be one of {', '.join(CONTROL_KINDS)}, got {kind!r}")
    summary = (inspect.getdoc(obj) or obj.__name__).splitlines()[0]
    return Method(name, obj, CONTROL_KINDS[kind], str(getattr(obj, "norm", "unstated")), summary, provider)


# the built-ins, then the methods installed under the entry-point group, then any package.module:Class asked for
METHODS = Registry("suspension_drops.methods", BUILTIN_METHODS, method_from_plugin, "method")


def get_method(name: str) -> Method:
    if not isinstance(name, str):
        raise InputError(f"method must be one of {', '.join(METHODS)}; got {name!r}")
    return METHODS.lookup(name)


# what control_from builds a control from: the controls' own fields, so a new field is an option at once
LOOSE_OPTIONS = frozenset(f.name for kind in (Tolerance, FixedStep) for f in fields(kind))


def integrate(rhs, y0, t_span, method: str = "ode113", control: Control | None = None, *, t_eval=None,
              observer=None, max_steps: int = 1_000_000, keep_samples: bool = True, **loose) -> Result:
    """Integrate dy/dt = rhs(t, y) from t_span[0] to t_span[1] with a registered method.

    Loose options (the fields of Tolerance and FixedStep: rtol, atol, max_nfev, max_step, first_step, dt) build
    the method's control, as in solve_ivp.  Unlike solve_ivp,
    Result.t and Result.y hold only the t_eval samples: without t_eval they are empty (the run's end is in
    t_final and y_final), so a long run does not keep every step."""
    m = get_method(method)
    unknown = sorted(set(loose) - LOOSE_OPTIONS)
    if unknown:
        raise InputTypeError(f"integrate got unknown option(s) {', '.join(unknown)}; it takes "
                             f"{', '.join(sorted(LOOSE_OPTIONS))}, or a control")
    if control is None:
        control = m.control_from(**loose)
    elif loose:
        raise InputTypeError(f"give a control or loose options ({', '.join(sorted(loose))}), not both")
    m.check(control)
    try:
        y0 = np.asarray(y0, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"y0 must be a finite non-empty 1-D array of numbers, got {y0!r:.80}") from None
    if y0.ndim != 1 or y0.size == 0 or not np.all(np.isfinite(y0)):
        raise InputError(f"y0 must be a finite non-empty 1-D array, got shape {y0.shape}")
    try:
        t0, t1 = (float(v) for v in t_span)
    except (TypeError, ValueError):
        raise InputTypeError(f"t_span must be a pair of numbers (t0, t1), got {t_span!r}") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise InputError(f"t_span must be finite with t1 > t0, got {t_span!r}")
    max_steps = positive_int(max_steps, "max_steps")
    if t_eval is not None:
        t_eval = np.asarray(t_eval, dtype=float)
        if not np.all(np.isfinite(t_eval)):
            raise InputError("t_eval must hold finite times (it holds nan or inf)")
        if t_eval.ndim != 1 or np.any(np.diff(t_eval) < 0) or (t_eval.size and (t_eval[0] < t0 or t_eval[-1] > t1)):
            raise InputError("t_eval must be a sorted 1-D array inside t_span")
    return drive(m.name, m.solver, rhs, y0, t0, t1, Sampler(t_eval, observer, keep=keep_samples), control,
                 max_steps)


__all__ = ["Control", "METHODS", "Method", "Result", "integrate", "get_method", "ODE113", "ABM4", "VodeAdams", "Tolerance",
           "FixedStep", "PAPER_RTOL", "PAPER_ATOL"]
