"""The checks an integrator must pass: SciPy's OdeSolver contract (after SciPy's own ivp tests: a known
solution to its tolerance, dense output, events, backwards in time, bad options refused), its order of accuracy
on a smooth problem, and, recorded but never failed, where it fails: a stiff problem, a drop beside the wall,
a close pair (the cases of bench/test_stability.py).

A method is reached as the registry gives it (`get_method`): its OdeSolver class driven by SciPy's solve_ivp
for the contract, and by the suite's own loop (`integrate`) for the drops, as a drop would run it.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..integrators import FixedStep, get_method, integrate
from ..rhs import DropRHS
from ..scene import Scene
from .checks import Check, Finding


class OverBudget(Exception):
    """A contract problem took more evaluations than any working method needs: the method loops or crawls."""


BUDGET = 200_000  # right-hand-side evaluations per contract problem (ode113 takes under 1,000)


class budgeted:
    """fun, counted (a solver's own nfev may not count what it calls) and stopped with OverBudget after BUDGET
    calls, so that a method that never ends fails its check."""

    def __init__(self, fun):
        self.fun, self.calls = fun, 0

    def __call__(self, t, y):
        self.calls += 1
        if self.calls > BUDGET:
            raise OverBudget(f"over {BUDGET} evaluations without finishing (t = {t:.6g})")
        return self.fun(t, y)


def _oscillator(t, y):
    return np.array([y[1], -y[0], -0.5 * y[2]])


def _exact(t):
    t = np.asarray(t, float)
    return np.array([np.cos(t), -np.sin(t), np.exp(-0.5 * t)])


Y0 = [1.0, 0.0, 1.0]


def _options(name: str, level: float) -> dict:
    """solve_ivp's options at one accuracy level: rtol (atol 1e-3 rtol) or, for a fixed step, dt = level."""
    m = get_method(name)
    if m.control is FixedStep:
        return FixedStep(level).solver_options()
    return {"rtol": level, "atol": level * 1e-3}


def _levels(name: str) -> tuple:
    return (0.1, 0.05, 0.025, 0.0125) if get_method(name).control is FixedStep else (1e-4, 1e-6, 1e-8)


def scaled_error(y, y_true, rtol, atol) -> np.ndarray:
    """SciPy's test_ivp measure (compute_error): the RMS over components of the error in units of
    atol + rtol |y_true|, at each time."""
    e = (np.asarray(y) - y_true) / (atol + rtol * np.abs(y_true))
    return np.sqrt(np.sum(e ** 2, axis=0) / e.shape[0])


def _rational(t, y):
    """SciPy's test_ivp fun_rational, with the solution _rational_solution."""
    return np.array([y[1] / t, y[1] * (y[0] + 2 * y[1] - 1) / (t * (y[0] - 1))])


def _rational_solution(t):
    t = np.asarray(t, float)
    return np.vstack((t / (t + 10), 10 * t / (t + 10) ** 2))


def known_solution(name: str) -> Finding:
    """SciPy's test_integration on its rational problem, forwards (5 -> 9) and backwards (5 -> 1), at rtol 1e-3,
    atol 1e-6: the scaled error at the steps and of the dense output below 5, and the interpolant at the step
    times equal to the steps within 1e-15.  A fixed step is held to the same measure at dt 1e-3 (a step fine
    enough for that accuracy: the check is of the contract, the order check of the method)."""
    fixed = get_method(name).control is FixedStep
    opts = FixedStep(1e-3).solver_options() if fixed else {"rtol": 1e-3, "atol": 1e-6}
    worst, interp = 0.0, 0.0
    for span in ((5.0, 9.0), (5.0, 1.0)):
        sol = solve_ivp(budgeted(_rational), span, [1 / 3, 2 / 9], method=get_method(name).solver,
                        dense_output=True, **opts)
        if not sol.success:
            return Finding(False, "did not finish", sol.message)
        tc = np.linspace(*span)
        worst = max(worst, scaled_error(sol.y, _rational_solution(sol.t), 1e-3, 1e-6).max() / 5.0,
                    scaled_error(sol.sol(tc), _rational_solution(tc), 1e-3, 1e-6).max() / 5.0)
        interp = max(interp, np.abs(sol.sol(sol.t) - sol.y).max())
    ok = worst < 1.0 and interp <= 1e-15 + 1e-15 * np.abs(sol.y).max()
    return Finding(ok, f"worst error / bound = {worst:.3g}; interpolant at the steps off by {interp:.2g}")


def dense_output_at_step_ends(name: str) -> Finding:
    """The interpolant of every step returns the solver's own y at both of its ends (within 1e-9 relative)."""
    solver = get_method(name).solver(budgeted(_oscillator), 0.0, np.array(Y0), 10.0, **_options(name, _levels(name)[1]))
    worst, y_prev, steps = 0.0, solver.y.copy(), 0
    while solver.status == "running" and steps < 100_000:
        solver.step()
        steps += 1
        if solver.status == "failed":
            return Finding(False, f"failed after {steps} steps", str(solver.status))
        d = solver.dense_output()
        worst = max(worst, np.abs(d(solver.t) - solver.y).max(), np.abs(d(solver.t_old) - y_prev).max())
        y_prev = solver.y.copy()
    return Finding(worst <= 1e-9, f"max end-point mismatch {worst:.2g} over {steps} steps")


def events(name: str) -> Finding:
    """A terminal event where the exact solution crosses zero (cos t = 0 at pi/2): found within 10 tolerances."""
    def crossing(t, y):
        return y[0]

    crossing.terminal = True
    level = _levels(name)[1]
    sol = solve_ivp(budgeted(_oscillator), (0.0, 10.0), Y0, method=get_method(name).solver, events=crossing,
                    **_options(name, level))
    if sol.status != 1 or not len(sol.t_events[0]):
        return Finding(False, "no event", f"status {sol.status}: {sol.message}")
    err = abs(sol.t_events[0][0] - math.pi / 2)
    allowed = 10 * level if get_method(name).control is not FixedStep else 1e-3
    return Finding(err <= allowed, f"event at t = {sol.t_events[0][0]:.8f}, error {err:.2g} (allowed {allowed:.1g})")


def backwards(name: str) -> Finding:
    """y' = -y from t = 2 back to 0: y(0) = 1 from y(2) = e^-2."""
    level = _levels(name)[-1]
    sol = solve_ivp(budgeted(lambda t, y: -y), (2.0, 0.0), [math.exp(-2.0)], method=get_method(name).solver,
                    **_options(name, level))
    if not sol.success:
        return Finding(False, "did not finish", sol.message)
    err = abs(sol.y[0, -1] - 1.0)
    return Finding(err <= 1e-4, f"y(0) error {err:.2g} (allowed 1e-4)")


def bad_options_refused(name: str) -> Finding:
    """A negative first_step or max_step (a fixed step's dt: negative or zero) is refused with a ValueError, as
    SciPy's solvers refuse it."""
    m = get_method(name)
    fixed = m.control is FixedStep
    refused = []
    for bad in ({"dt": -0.1}, {"dt": 0.0}) if fixed else ({"max_step": -1.0}, {"first_step": -0.1}):
        try:
            m.solver(_oscillator, 0.0, np.array(Y0), 1.0, **{**_options(name, _levels(name)[0]), **bad})
        except ValueError:
            refused.append(True)
        except Exception:  # another error type still refuses, less helpfully
            refused.append(False)
        else:
            refused.append(False)
    return Finding(all(refused), f"{sum(refused)} of 2 bad options ({'dt' if fixed else 'max_step, first_step'}) "
                                 "refused with ValueError")


def order_of_accuracy(name: str) -> Finding:
    """The error's slope against the evaluations it took, on the oscillator: an order p method has
    error ~ nfev^-p; at least first order is required, and the figure is the order measured."""
    errs, costs = [], []
    levels = _levels(name) + (() if get_method(name).control is FixedStep else (1e-10,))
    for level in levels:
        fun = budgeted(_oscillator)
        sol = solve_ivp(fun, (0.0, 10.0), Y0, method=get_method(name).solver, **_options(name, level))
        errs.append(np.abs(sol.y[:, -1] - _exact(10.0)).max())
        costs.append(fun.calls)
    slope = -np.polyfit(np.log(costs), np.log(np.maximum(errs, 1e-300)), 1)[0]
    return Finding(bool(slope >= 1.0), f"order ~ {slope:.2f} (error ~ nfev^-p over {len(levels)} levels)")


def _recorded(res) -> Finding:
    return Finding(res.status >= 0, f"{res.reason}: nfev {res.nfev}, t reached {res.t_final:.3g}", res.message[:120])


def _paper_control(name: str, dt: float):
    m = get_method(name)
    return FixedStep(dt) if m.control is FixedStep else m.control_from()


def stiff(name: str) -> Finding:
    """y' = -1000 (y - cos t) to t = 1 at rtol 1e-3: explicit methods pay in evaluations (recorded)."""
    res = integrate(lambda t, y: -1000.0 * (y - np.cos(t)), [0.0], (0.0, 1.0), name, _paper_control(name, 1e-3),
                    max_steps=20_000)
    return _recorded(res)


def wall_approach(name: str) -> Finding:
    """A drop of N = 100 started at h/D 0.55, its lowest particles a hair from the wall, for 20 tau (recorded)."""
    sc = Scene(100, 0.55, seed=0)
    res = integrate(sc.rhs(), sc.y0(), (0.0, 20.0), name, _paper_control(name, 0.1), max_steps=20_000)
    return _recorded(res)


def close_pair(name: str) -> Finding:
    """Two particles of a free N = 100 drop 1e-6 D apart, for 0.5 tau in at most 2,000 steps (recorded)."""
    sc = Scene(100, math.inf, seed=0)
    p = sc.initial_positions()
    p[1] = p[0] + np.array([0.0, 1e-6, 0.0])
    res = integrate(DropRHS(100, False), p.ravel(), (0.0, 0.5), name, _paper_control(name, 0.1), max_steps=2_000)
    return _recorded(res)


METHOD_CHECKS = (
    Check("known_solution", "SciPy's test_integration: its rational problem both ways, dense output too",
          known_solution),
    Check("dense_output_ends", "SciPy's contract: each step's interpolant meets the step's ends",
          dense_output_at_step_ends),
    Check("events", "SciPy's contract: solve_ivp finds a terminal event at the exact root", events),
    Check("backwards", "SciPy's contract: integrates backwards in time", backwards),
    Check("bad_options", "SciPy's contract: a negative max_step / first_step (or dt) refused", bad_options_refused),
    Check("order", "order of accuracy on a smooth problem (at least 1)", order_of_accuracy),
    Check("stiff", "where it fails: a stiff linear problem", stiff, required=False),
    Check("wall_approach", "where it fails: a drop at h/D 0.55 beside the wall", wall_approach, required=False),
    Check("close_pair", "where it fails: a pair 1e-6 D apart", close_pair, required=False),
)
