"""Fixed-step fourth-order Adams-Bashforth-Moulton PECE, as an OdeSolver with Hermite dense output.

Predictor AB4:  y* = y_n + h/24 (55 f_n - 59 f_{n-1} + 37 f_{n-2} - 9 f_{n-3})
Corrector AM4:  y_{n+1} = y_n + h/24 (9 f(y*) + 19 f_n - 5 f_{n-1} + f_{n-2})
Starter: three classical RK4 steps (also order 4, so the global order is 4).
Two evaluations per step.  Milne's device, |y_{n+1} - y*| * 19/270, is the
local error estimate used only to recognise a blow-up: past the PECE
stability limit the estimate grows geometrically, and the run stops once it
exceeds BLOWUP_FRACTION of the state's size, before it overflows.

The step points are t0 + k dt exactly (not accumulated sums); the last step is
shortened only if t1 - t0 is not a multiple of dt, and then, the history being
no longer equally spaced, it is taken with RK4.  Between step points the dense
output is the cubic Hermite interpolant of the two ends (values and slopes).

The stepping stays in Python: per step it is a handful of fused array
updates of size 3N beside two O(N^2) kernel calls, and a profile shows it
well under 1% of the time at N = 700, so compiling it would not pay.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import DenseOutput, OdeSolver

from .base import NONFINITE, UNSTABLE, StepFailure

AB4 = np.array([55.0, -59.0, 37.0, -9.0]) / 24.0  # f_n, f_{n-1}, f_{n-2}, f_{n-3}
AM4 = np.array([9.0, 19.0, -5.0, 1.0]) / 24.0  # f_{n+1}*, f_n, f_{n-1}, f_{n-2}
MILNE = 19.0 / 270.0
BLOWUP_FRACTION = 0.1
STARTER_STEPS = 3  # RK4 steps before the four-value history is full


def _rk4(rhs, t, y, h, f0):
    k2 = rhs(t + 0.5 * h, y + 0.5 * h * f0)
    k3 = rhs(t + 0.5 * h, y + 0.5 * h * k2)
    k4 = rhs(t + h, y + h * k3)
    return y + (h / 6.0) * (f0 + 2.0 * k2 + 2.0 * k3 + k4)


class ABM4(OdeSolver):
    """AB4-AM4 PECE at a fixed step dt (no error control); `worst` is the largest Milne estimate seen."""

    def __init__(self, fun, t0, y0, t_bound, dt, vectorized=False, **extraneous):
        super().__init__(fun, t0, y0, t_bound, vectorized, support_complex=False)
        self.dt = float(dt)
        if not (math.isfinite(self.dt) and self.dt > 0):  # as SciPy's solvers refuse a bad max_step
            raise ValueError(f"dt must be a positive finite step, got {dt!r}")
        self.t0 = float(t0)
        self.n_steps_total = self.steps_needed(t0, t_bound, self.dt)
        self.steps_done = 0
        self.hist = np.empty((4, self.n))  # f_n, f_{n-1}, f_{n-2}, f_{n-3}
        self._fun = fun  # the caller's function, not OdeSolver's wrapper: its evaluations are the ones counted
        self._nonfinite = False  # any evaluation of this step not finite
        self.hist[0] = self._eval(t0, self.y)
        self.nfailed = 0
        self.worst = 0.0  # a fixed step has no error control, so say how big the error estimate got
        self.failure_detail: StepFailure | None = None
        self._last = None  # (t, y, f) at the start of the last step, for the dense output

    @staticmethod
    def steps_needed(t0: float, t1: float, dt: float) -> int:
        return int(np.ceil(abs(t1 - t0) / dt - 1e-12))

    def _eval(self, t, y):
        f = self._fun(t, y)
        if not math.isfinite(float(np.sum(f))):
            self._nonfinite = True
        return f

    def _fail(self, reason, message, t, y, particle=None, diagnose=True):
        self.failure_detail = StepFailure(reason, message, t, y, particle, diagnose, step_counted=True)
        return False, message

    def _step_impl(self):
        rhs, hist, dt, t, y = self._eval, self.hist, self.dt, self.t, self.y
        k = self.steps_done
        # backwards in time too, as any OdeSolver: forwards these are the same numbers as before, bit for bit
        h = self.direction * min(dt, abs(self.t_bound - t))
        t_new = self.t_bound if k == self.n_steps_total - 1 else self.t0 + self.direction * ((k + 1) * dt)
        if k < STARTER_STEPS or abs(h) != dt:
            y_new = _rk4(rhs, t, y, t_new - t, hist[0])
            f_new = rhs(t_new, y_new)
            if self._nonfinite:
                return self._fail(NONFINITE, f"abm4: RK4 starter step to t = {t_new:.6g} failed", t_new, y_new)
        else:
            y_pred = y + h * (AB4 @ hist)
            f_pred = rhs(t_new, y_pred)
            y_new = y + h * (AM4[0] * f_pred + AM4[1:] @ hist[:3])
            f_new = rhs(t_new, y_new)
            if self._nonfinite:
                return self._fail(NONFINITE, f"abm4: step to t = {t_new:.6g} failed", t_new, y_new)
            scale = max(1.0, float(np.max(np.abs(y_new))))
            est = MILNE * float(np.max(np.abs(y_new - y_pred)))
            self.worst = max(self.worst, est)
            if not est <= BLOWUP_FRACTION * scale:  # also catches NaN
                return self._fail(UNSTABLE, f"abm4: blew up at t = {t_new:.6g} with dt = {dt:g}: local error "
                                            f"estimate {est:.3g} exceeds {BLOWUP_FRACTION:g} of the state size "
                                            f"{scale:.3g} (past the AB4-AM4 PECE stability limit?)", t_new, y_new,
                                  int(np.argmax(np.abs(y_new - y_pred))) // 3, diagnose=False)
        self._last = (t, y, hist[0].copy())
        hist[1:] = hist[:-1]
        hist[0] = f_new
        self.steps_done = k + 1
        self.t, self.y = t_new, y_new
        return True, None

    def _dense_output_impl(self):
        t, y, f = self._last
        return HermiteDense(t, y, f, self.t, self.y, self.hist[0])

    def summary(self) -> str:
        return f"largest local error estimate (Milne) {self.worst:.3g} per step"


class HermiteDense(DenseOutput):
    """Cubic Hermite interpolation between two step points from their values and slopes."""

    def __init__(self, ta, ya, fa, tb, yb, fb):
        super().__init__(ta, tb)
        self.ya, self.fa, self.yb, self.fb = ya, fa, yb, fb

    def _call_impl(self, t):
        if np.ndim(t) != 0:
            return np.stack([self._call_impl(float(s)) for s in np.atleast_1d(t)], axis=1)
        h = self.t - self.t_old
        s = (t - self.t_old) / h
        h00 = (1 + 2 * s) * (1 - s) ** 2
        h10 = s * (1 - s) ** 2
        h01 = s * s * (3 - 2 * s)
        h11 = s * s * (s - 1)
        return h00 * self.ya + h10 * h * self.fa + h01 * self.yb + h11 * h * self.fb
