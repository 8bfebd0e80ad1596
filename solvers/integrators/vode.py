"""SciPy's VODE (Adams, functional iteration) as an OdeSolver: one internal step per call.

Error norms differ from ode113's, and that matters for N-body problems:
VODE (like LSODA, also ODEPACK) accepts a step when the weighted RMS norm
sqrt(mean((e_i / (rtol |y_i| + atol))^2)) <= 1, so one component among 3N
may err by up to sqrt(3N) times its tolerance (about 46x at N = 700).

Driven through scipy.integrate.ode in VODE's one-step mode (ITASK = 2), as
SciPy's _ivp/lsoda.py drives LSODA, so the one driver loop checks every step.
The steps are those of VODE's normal mode: it steps past an output time and
interpolates there, and so does this.  The dense output is DVINDY's: the
Nordsieck history at the step's end, order NQU and step HU of the step just
taken (DVODE defers rescaling the history to the next step), summed by
Horner's rule in DVINDY's order, so samples equal, bit for bit, the values
VODE returns in normal mode.  Two details keep the start the same too: VODE
is called once on the initial state first (it would spin on a non-finite
start), and its first step size is estimated, as in normal mode, from the
distance to the first output time (`first_output`; DVHIN looks at TOUT - T0).
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.integrate import DenseOutput, OdeSolver, ode

from .base import MAX_STEPS, SOLVER_FAILURE, STEP_COLLAPSE, StepFailure

_VODE_FLAGS = {
    -1: (MAX_STEPS, "excess work done on this call"),
    -2: (SOLVER_FAILURE, "excess accuracy requested (tolerances too small)"),
    -3: (SOLVER_FAILURE, "illegal input detected"),
    -4: (STEP_COLLAPSE, "repeated error test failures (step size collapsed)"),
    -5: (STEP_COLLAPSE, "repeated convergence failures"),
    -6: (STEP_COLLAPSE, "error weight became zero"),
}
# DVODE's RWORK and IWORK, 0-based: HU, TN; NQU, NST, NETF; the Nordsieck history YH(N, NQ + 1)
HU, TN, YH = 10, 12, 20
NQU, NST, NETF = 13, 10, 20
VODE_CHUNK = 5000  # VODE's MXSTEP; one step per call never reaches it


class VodeAdams(OdeSolver):
    """VODE's Adams method (orders 1-12), functional iteration, weighted RMS error norm."""

    USES_FIRST_OUTPUT = True  # the driver passes the first sample time (see the module docstring)

    def __init__(self, fun, t0, y0, t_bound, rtol=1e-3, atol=1e-6, max_step=np.inf, first_step=None,
                 first_output=None, vectorized=False, **extraneous):
        super().__init__(fun, t0, y0, t_bound, vectorized, support_complex=False)
        if not max_step > 0:  # as SciPy's own solvers refuse them; VODE would read 0 or less as "no limit"
            raise ValueError(f"max_step must be positive, got {max_step!r}")
        if first_step is not None and not first_step > 0:
            raise ValueError(f"first_step must be positive, got {first_step!r}")
        self._fun = fun  # the caller's function: its evaluations are the ones counted
        self._fun(t0, self.y)  # VODE would spin on a non-finite start: the driver checks this evaluation
        self._ode = ode(fun)
        self._ode.set_integrator("vode", method="adams", with_jacobian=False, rtol=rtol, atol=atol,
                                 nsteps=VODE_CHUNK, max_step=0.0 if not np.isfinite(max_step) else max_step,
                                 first_step=0.0 if first_step is None else first_step)
        self._ode.set_initial_value(self.y, t0)
        self._tout = t_bound if first_output is None else min(float(first_output), t_bound)
        self.nfailed = 0
        self.failure_detail: StepFailure | None = None

    def _step_impl(self):
        t_prev = self.t
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # VODE's own warnings become our message below
            y = self._ode.integrate(self._tout, step=True)
        self._tout = self.t_bound  # only the first call's TOUT matters (its initial step size)
        work = self._ode._integrator
        self.nfailed = int(work.iwork[NETF])
        if not self._ode.successful():
            flag = self._ode.get_return_code()
            reason, what = _VODE_FLAGS.get(flag, (SOLVER_FAILURE, f"istate {flag}"))
            t = float(self._ode.t)
            message = f"vode-adams: {what} at t = {t:.6g}"
            self.failure_detail = StepFailure(reason, message, t, np.array(y, copy=True))
            return False, message
        n, order = self.n, int(work.iwork[NQU])
        self._dense = (float(work.rwork[TN]), float(work.rwork[HU]),
                       work.rwork[YH:YH + n * (order + 1)].reshape(order + 1, n).copy())
        self.t, self.y = float(self._ode.t), np.array(y, copy=True)
        if self.direction * (self.t - self.t_bound) > 0:  # stepped past the end (either way in time): as in
            # normal mode, the end state is interpolated
            self.t, self.y = self.t_bound, NordsieckDense(t_prev, self.t_bound, *self._dense)(self.t_bound)
        return True, None

    def _dense_output_impl(self):
        tn, hu, yh = self._dense
        return NordsieckDense(self.t_old, self.t, tn, hu, yh)


class NordsieckDense(DenseOutput):
    """VODE's interpolant (DVINDY, K = 0): sum_j YH_j s^j, s = (t - TN) / HU, by Horner's rule."""

    def __init__(self, t_old, t, tn, hu, yh):
        super().__init__(t_old, t)
        self.tn, self.hu, self.yh = tn, hu, yh

    def _call_impl(self, t):
        if np.ndim(t) != 0:
            return np.stack([self._call_impl(float(s)) for s in np.atleast_1d(t)], axis=1)
        s = (t - self.tn) / self.hu
        out = self.yh[-1] * 1.0
        for j in range(len(self.yh) - 2, -1, -1):
            out = self.yh[j] + s * out
        return out
