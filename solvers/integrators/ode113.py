"""An ode113-equivalent: variable-step, variable-order Adams-Bashforth-Moulton PECE.

The method of Shampine & Gordon (*Computer Solution of Ordinary Differential
Equations*, 1975; SLATEC DDEABM/DSTEPS; MATLAB's ode113): modified divided
differences phi_i, orders 1 to 12, a predictor of order k and a corrector
of order k+1 applied once (local extrapolation), error estimates at orders
k-2..k+1 driving the order choice, a start that doubles h and raises k
until the estimates object.

Error control as in MATLAB's ode113, per component in the max norm:
a step is accepted when  max_i |e_i| / max(|y_i|, atol/rtol) <= rtol,
i.e. |e_i| <= max(rtol |y_i|, atol) for every i, with |y_i| taken at the
start of the step.  (SciPy's VODE and LSODA use a weighted RMS norm instead,
which lets single components err by up to sqrt(n) times more.)

Written as a `scipy.integrate.OdeSolver`, so `solve_ivp(..., method=ODE113)`
drives it too.  Options are checked as SciPy checks its own (max_step and
first_step positive, first_step inside the interval, extraneous options such
as jac= warned about and ignored); rtol is floored at 100 eps as MATLAB does.
One default differs from MATLAB: MaxStep there is 0.1 |tf - t0|, here inf
(as in SciPy), which changes step counts on short problems; pass
max_step=0.1 * abs(tf - t0) for MATLAB's.  Complex y is not supported, and
the interpolant is anchored at a step's right end (MATLAB's ntrp113), so it
is least accurate at the step's left end.  The g coefficients are recomputed from their recurrence
whenever h or k change rather than updated incrementally: O(k^2) scalar work
per step, nothing beside the two right-hand-side evaluations of size N.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.integrate import DenseOutput, OdeSolver

MAX_ORDER = 12
RTOL_FLOOR = 100 * np.finfo(float).eps  # MATLAB's floor on RelTol
SAFETY_LOW, SAFETY_HIGH = 0.5, 0.9  # bounds of the step-reduction factor after an accepted step
START_SAFETY = 0.25  # first step: h ~ 0.25 sqrt(rtol) / |y'/w|


def _adams_moulton_gamma_star(m: int) -> np.ndarray:
    """|gamma*_j|, j = 0..m: coefficients of the implicit Adams backward-difference series.

    From -t/log(1-t) = sum gamma*_j t^j:  gamma*_j = -sum_{i=1}^{j} gamma*_{j-i} / (i+1).
    """
    gs = np.zeros(m + 1)
    gs[0] = 1.0
    for j in range(1, m + 1):
        gs[j] = -sum(gs[j - i] / (i + 1) for i in range(1, j + 1))
    return np.abs(gs)


GSTAR = _adams_moulton_gamma_star(MAX_ORDER + 1)  # GSTAR[k]: error constant at order k
TWO = 2.0 ** np.arange(MAX_ORDER + 3)


class ODE113(OdeSolver):
    """Variable-order Adams-Bashforth-Moulton PECE with max-norm error control (MATLAB ode113).

    Options: rtol (default 1e-3), atol (1e-6, scalar or array), max_step (inf),
    first_step (None: chosen from y'(t0)).  Counters: nfev, nsteps, nfailed;
    `order` is the order of the last accepted step.
    """

    evaluate_corrected = True  # PECE: the slope at the accepted y enters the history (ODE113PEC: not)
    # The step-size rule between "double" and "reduce" (issue 42's controller lever): Shampine & Gordon's, as
    # MATLAB's, keeps h, so the Adams coefficients stay those of a constant step; a subclass with ramp = True
    # raises h to the step whose estimate meets the target, at most doubling it (bench/evaluation_levers.py
    # counted it: no saving, so no method is registered with it).
    ramp = False

    def __init__(self, fun, t0, y0, t_bound, rtol=1e-3, atol=1e-6, max_step=np.inf,
                 first_step=None, vectorized=False, max_order=MAX_ORDER, **extraneous):
        if extraneous:  # as SciPy's explicit solvers do with jac= and the like: warn and ignore
            warnings.warn(f"The following arguments have no effect for ODE113: {', '.join(sorted(extraneous))}.",
                          stacklevel=3)
        super().__init__(fun, t0, y0, t_bound, vectorized, support_complex=False)
        n = self.n
        if np.ndim(rtol) != 0:  # MATLAB's RelTol is one number; a per-component rtol is refused, not broadcast
            raise ValueError(f"rtol must be a scalar (ode113's RelTol is one number), got an array of shape "
                             f"{np.shape(rtol)}; give per-component tolerances as atol")
        self.rtol = float(rtol)
        if np.ndim(atol) not in (0, 1) or (np.ndim(atol) == 1 and np.size(atol) != n):
            raise ValueError(f"atol must be a scalar or a vector of length {n} (one per component), got shape "
                             f"{np.shape(atol)}")
        if self.rtol < RTOL_FLOOR:  # MATLAB raises RelTol to 100 eps: below it the steps only chase rounding
            warnings.warn(f"rtol = {self.rtol:g} is below 100 * eps; using {RTOL_FLOOR:g}", stacklevel=3)
            self.rtol = RTOL_FLOOR
        self.atol = np.broadcast_to(np.asarray(atol, dtype=float), (n,)).copy()
        if not (self.rtol > 0 and np.all(self.atol > 0)):
            raise ValueError("rtol and atol must be positive")
        self.threshold = self.atol / self.rtol
        if not (isinstance(max_order, (int, np.integer)) and 1 <= max_order <= MAX_ORDER):
            raise ValueError(f"max_order must be an integer from 1 to {MAX_ORDER}, got {max_order!r}")
        self.max_order = int(max_order)  # MATLAB's is MAX_ORDER; lower ones are issue 42's order-limit lever
        self.max_step = float(max_step)
        if not self.max_step > 0:
            raise ValueError(f"max_step must be positive, got {max_step!r}")
        if first_step is not None:
            first_step = float(first_step)
            if not first_step > 0:
                raise ValueError(f"first_step must be positive, got {first_step!r}")
            if first_step > abs(t_bound - t0):
                raise ValueError(f"first_step = {first_step!r} exceeds the interval |t_bound - t0| = "
                                 f"{abs(t_bound - t0)!r}")
        self.nsteps = 0
        self.nfailed = 0
        # 1-based coefficient arrays (index 0 unused) keep the formulas readable
        k2 = MAX_ORDER + 3
        self.phi = np.zeros((k2, n))
        self.psi = np.zeros(k2)
        self.alpha = np.zeros(k2)
        self.beta = np.zeros(k2)
        self.sig = np.zeros(k2)
        self.g = np.zeros(k2)
        self.p = np.empty(n)
        self.yp = self.fun(self.t, self.y)
        self.phi[1] = self.yp
        self.k = 1
        self.klast = 0
        self.order = 0
        self.hlast = 0.0
        self.ns = 0
        self.phase1 = True
        if first_step is None:
            absh = min(self.max_step, abs(t_bound - t0))
            rh = np.max(np.abs(self.yp) / np.maximum(np.abs(self.y), self.threshold), initial=0.0) / (
                START_SAFETY * np.sqrt(self.rtol))
            if absh * rh > 1.0:
                absh = 1.0 / rh
        else:
            absh = min(float(first_step), self.max_step)
        self.absh = max(absh, self._hmin(self.t))

    @staticmethod
    def _hmin(t: float) -> float:
        return 16.0 * np.spacing(abs(t)) if t != 0 else 16.0 * np.finfo(float).tiny

    # -- coefficients ---------------------------------------------------------
    def _coefficients(self, h: float, k: int) -> None:
        """psi, alpha, beta, sig and g for the step of size h at order k."""
        if h != self.hlast:
            self.ns = 0
        if self.ns <= self.klast:
            self.ns += 1
        ns = self.ns
        if k < ns:  # constant h for more than k steps: nothing changes
            return
        psi, alpha, beta, sig, g = self.psi, self.alpha, self.beta, self.sig, self.g
        beta[ns] = 1.0
        alpha[ns] = 1.0 / ns
        sig[ns + 1] = 1.0
        new_psi = h * ns
        for i in range(ns + 1, k + 1):
            old_psi = psi[i - 1]
            psi[i - 1] = new_psi
            new_psi = old_psi + h
            beta[i] = beta[i - 1] * psi[i - 1] / old_psi
            alpha[i] = h / new_psi
            sig[i + 1] = i * alpha[i] * sig[i]
        psi[k] = new_psi
        for i in range(1, ns):  # constant-step values below ns
            beta[i] = 1.0
            alpha[i] = 1.0 / i
            sig[i + 1] = 1.0
        sig[1] = 1.0
        # g_i = c_{i,1} with c_{1,q} = 1/q and c_{i,q} = c_{i-1,q} - alpha_{i-1} c_{i-1,q+1}
        c = 1.0 / np.arange(1, k + 2)
        g[1] = 1.0
        for i in range(2, k + 2):
            c[: k + 2 - i] -= alpha[i - 1] * c[1 : k + 3 - i]
            g[i] = c[0]

    # -- one step -------------------------------------------------------------
    def _step_impl(self):
        t, y, phi = self.t, self.y, self.phi
        tdir = self.direction
        hmin = self._hmin(t)
        if self.max_step < hmin:  # no step is both allowed and resolvable at this t: fail, never loop
            return False, (f"max_step = {self.max_step:.3g} is below the smallest step resolvable at t = {t:.6g} "
                           f"(hmin = {hmin:.3g})")
        absh = min(self.max_step, max(hmin, self.absh))
        h = tdir * absh
        final = False
        if 1.1 * absh >= abs(self.t_bound - t):  # stretch onto the end point
            h = self.t_bound - t
            absh = abs(h)
            final = True
        invwt = 1.0 / np.maximum(np.abs(y), self.threshold)
        rtol = self.rtol
        failed = 0
        k = self.k
        while True:
            self._coefficients(h, k)
            g, beta, sig = self.g, self.beta, self.sig
            ns = self.ns
            if k > ns:
                phi[ns + 1 : k + 1] *= beta[ns + 1 : k + 1, None]
            # predict: p = y + h sum g_i phi*_i; phi_i <- sum_{j >= i} phi*_j
            phi[k + 2] = phi[k + 1]
            phi[k + 1] = 0.0
            np.dot(g[1 : k + 1], phi[1 : k + 1], out=self.p)
            for i in range(k - 1, 0, -1):  # the same sums, in the same order, as a cumsum over the
                phi[i] += phi[i + 1]  # reversed rows, without its 50 us strided pass
            p = y + h * self.p
            t_new = self.t_bound if final else t + h
            yp = self.fun(t_new, p)
            phikp1 = yp - phi[1]
            temp3 = np.max(np.abs(phikp1) * invwt, initial=0.0)
            err = absh * (g[k] - g[k + 1]) * temp3
            erk = absh * sig[k + 1] * GSTAR[k] * temp3
            erkm1 = absh * sig[k] * GSTAR[k - 1] * np.max(np.abs(phi[k] + phikp1) * invwt, initial=0.0) if k >= 2 else 0.0
            erkm2 = absh * sig[k - 1] * GSTAR[k - 2] * np.max(np.abs(phi[k - 1] + phikp1) * invwt, initial=0.0) if k >= 3 else 0.0
            if not np.isfinite(err):
                # MATLAB's test `err > rtol` would accept a NaN; we stop instead
                self._restore(k, h)
                return False, f"non-finite error estimate in the step from t = {t:.6g} to {t_new:.6g}"
            knew = k
            if k == 2 and erkm1 <= 0.5 * erk:
                knew = 1
            if k > 2 and max(erkm1, erkm2) <= erk:
                knew = k - 1
            if err <= rtol:
                break
            # failed step: restore, shrink, maybe drop to order 1
            self.nfailed += 1
            if absh <= hmin:
                self._restore(k, h)
                return False, (f"step size collapsed to {absh:.3g} at t = {t:.6g} "
                               f"(tolerance not met; smallest step {hmin:.3g})")
            self._restore(k, h)
            self.phase1 = False
            failed += 1
            reduce = 0.5
            if failed == 3:
                knew = 1
            elif failed > 3:
                reduce = min(0.5, np.sqrt(0.5 * rtol / erk))
            absh = max(reduce * absh, hmin)
            h = tdir * absh
            k = knew
            final = False
        # accepted: correct and evaluate
        self.nsteps += 1
        self.klast = k
        self.hlast = h
        self.y_old = y
        y_new = p + (h * g[k + 1]) * phikp1
        if self.evaluate_corrected:
            yp = self.fun(t_new, y_new)
            phi[k + 1] = yp - phi[1]
        else:  # PEC: the slope at the predicted point stands for the step's end
            phi[k + 1] = phikp1
        phi[k + 2] = phi[k + 1] - phi[k + 2]
        phi[1 : k + 1] += phi[k + 1]
        self.t = t_new
        self.y = y_new
        self.yp = yp
        self.order = k
        if knew == k - 1 or k == self.max_order:
            self.phase1 = False
        if self.phase1:
            k += 1
        elif knew == k - 1:
            k -= 1
            erk = erkm1
        elif k + 1 <= self.ns:
            erkp1 = absh * GSTAR[k + 1] * np.max(np.abs(phi[k + 2]) * invwt, initial=0.0)
            if k == 1:
                if erkp1 < 0.5 * erk:
                    k += 1
                    erk = erkp1
            elif erkm1 <= min(erk, erkp1):
                k -= 1
                erk = erkm1
            elif k < self.max_order and erkp1 < erk:
                k += 1
                erk = erkp1
        self.k = k
        # next step size
        if self.phase1 or 0.5 * rtol >= erk * TWO[k + 1]:
            absh = 2.0 * absh
        elif 0.5 * rtol < erk:
            reduce = (0.5 * rtol / erk) ** (1.0 / (k + 1))
            absh = absh * max(SAFETY_LOW, min(SAFETY_HIGH, reduce))
        elif self.ramp and erk > 0:
            absh = absh * min(2.0, (0.5 * rtol / erk) ** (1.0 / (k + 1)))
        self.absh = absh
        return True, None

    def _restore(self, k: int, h: float) -> None:
        """Undo the prediction of a rejected step: phi*_i -> phi_i, psi back one step."""
        phi, beta, psi = self.phi, self.beta, self.psi
        for i in range(1, k + 1):
            phi[i] = (phi[i] - phi[i + 1]) / beta[i]
        phi[k + 1] = phi[k + 2]
        for i in range(2, k + 1):
            psi[i - 1] = psi[i] - h

    def _dense_output_impl(self):
        k = self.klast
        return AdamsDenseOutput(self.t_old, self.t, self.y, self.phi[1 : k + 2].copy(),
                                self.psi[1 : k + 2].copy(), k, self.y_old)


class ODE113PEC(ODE113):
    """ode113's method in PEC mode: the slope at the predicted point is kept as the step's slope, so a step
    costs one right-hand-side evaluation instead of two.  The corrector's value is still the step's result
    and the error estimate is unchanged; what is given up is the corrector's stability (the history is that
    of an explicit method of order k+1) and the consistency of the slopes with the accepted y.  Issue 42's
    fewer-evaluations lever, judged by its statistical cell like any setting."""

    evaluate_corrected = False


class AdamsDenseOutput(DenseOutput):
    """Interpolant of the last step from the modified divided differences (SG's INTRP).

    The polynomial through the step's right end returns y there exactly; at the left end it misses the
    stored y_old by the interpolation error (6.7e-9 at rtol 1e-8 on a Kepler orbit), so there y_old itself
    is returned: an event function that is zero at a step's start (solve_ivp's events at t0) then sees
    exactly zero, as with SciPy's own solvers."""

    def __init__(self, t_old, t, y, phi, psi, order, y_old=None):
        super().__init__(t_old, t)
        self.y_old = None if y_old is None else np.array(y_old, copy=True)
        self.y = y.copy()
        self.phi = phi  # rows: phi_1 .. phi_{k+1} at t
        self.psi = psi
        self.ki = order + 1

    def _eval(self, tq: float) -> np.ndarray:
        if tq == self.t_old and self.y_old is not None:
            return self.y_old.copy()
        hi = tq - self.t
        ki = self.ki
        w = 1.0 / np.arange(1, ki + 1)
        g = np.empty(ki)
        g[0] = 1.0
        term = 0.0
        for j in range(1, ki):
            psij = self.psi[j - 1]
            gamma = (hi + term) / psij
            eta = hi / psij
            w[: ki - j] = gamma * w[: ki - j] - eta * w[1 : ki - j + 1]
            g[j] = w[0]
            term = psij
        return self.y + hi * (g @ self.phi[:ki])

    def _call_impl(self, t):
        t = np.asarray(t)
        if t.ndim == 0:
            return self._eval(float(t))
        return np.stack([self._eval(float(tq)) for tq in t], axis=1)
