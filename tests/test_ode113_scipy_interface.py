"""ODE113 at SciPy's interface: the option checks of SciPy's own solvers (cases adapted from
scipy/integrate/_ivp/tests/test_ivp.py, rewritten for ODE113), issue 15."""
from __future__ import annotations


import numpy as np
import pytest
from scipy.integrate import solve_ivp

from solvers import ODE113
from solvers.integrators.ode113 import RTOL_FLOOR


def decay(t, y):
    return -0.5 * y


@pytest.mark.parametrize("max_step", [-1.0, 0.0])
def test_max_step_must_be_positive(max_step):
    with pytest.raises(ValueError, match="max_step must be positive"):
        solve_ivp(decay, (0.0, 1.0), [1.0], method=ODE113, max_step=max_step)


def test_a_max_step_below_the_time_resolution_fails_instead_of_hanging():
    """As test_ivp's test_max_step: from t = 5 a step of 1e-20 cannot move t (it used to loop with t fixed)."""
    solver = ODE113(decay, 5.0, [1.0], 6.0, max_step=1e-20)
    message = solver.step()
    assert solver.status == "failed" and "max_step" in message
    with pytest.raises(RuntimeError):
        solver.step()
    sol = solve_ivp(decay, (5.0, 6.0), [1.0], method=ODE113, max_step=1e-20)
    assert sol.status == -1 and "max_step" in sol.message


@pytest.mark.parametrize("first_step, match", [(0.0, "positive"), (-0.1, "positive"), (5.0, "exceeds")])
def test_first_step_must_be_positive_and_inside_the_interval(first_step, match):
    with pytest.raises(ValueError, match=match):
        solve_ivp(decay, (0.0, 1.0), [1.0], method=ODE113, first_step=first_step)


def test_an_empty_state_integrates():
    sol = solve_ivp(lambda t, y: np.zeros(0), (0.0, 10.0), np.zeros(0), method=ODE113, dense_output=True)
    assert sol.success and sol.y.shape[0] == 0
    assert sol.sol(5.0).shape == (0,)


def test_jac_is_warned_about_and_ignored():
    with pytest.warns(UserWarning, match="no effect for ODE113: jac"):
        a = solve_ivp(decay, (0.0, 2.0), [1.0], method=ODE113, jac=lambda t, y: -0.5)
    b = solve_ivp(decay, (0.0, 2.0), [1.0], method=ODE113)
    assert np.array_equal(a.y, b.y)


def test_rtol_is_floored_at_100_eps_as_matlab_does():
    with pytest.warns(UserWarning, match="below 100"):
        tiny = solve_ivp(decay, (0.0, 2.0), [1.0], method=ODE113, rtol=1e-17, atol=1e-20)
    floor = solve_ivp(decay, (0.0, 2.0), [1.0], method=ODE113, rtol=RTOL_FLOOR, atol=1e-20)
    assert tiny.nfev == floor.nfev and np.array_equal(tiny.y, floor.y)




def oscillator(t, y):
    return np.array([y[1], -y[0]])


@pytest.mark.parametrize("max_order", [0, 13, 2.5])
def test_max_order_must_be_an_integer_within_the_methods_orders(max_order):
    with pytest.raises(ValueError, match="max_order"):
        ODE113(decay, 0.0, [1.0], 1.0, max_order=max_order)


def test_a_max_order_caps_the_order_and_keeps_the_tolerance():
    """Issue 42's order-limit lever: the order never passes the limit, the answer still meets rtol."""
    def orders(**kw):
        s = ODE113(oscillator, 0.0, np.array([1.0, 0.0]), 20.0, rtol=1e-8, atol=1e-10, **kw)
        seen = []
        while s.status == "running":
            s.step()
            seen.append(s.order)
        return max(seen), s.y
    top, _ = orders()
    assert top > 4  # without a limit this problem climbs past it, so the limit below is tested
    top, y = orders(max_order=4)
    assert top == 4
    assert np.allclose(y, [np.cos(20.0), -np.sin(20.0)], rtol=0, atol=1e-5)


def test_the_ramp_controller_changes_the_steps_and_keeps_the_tolerance():
    class Ramp(ODE113):
        ramp = True
    a = solve_ivp(oscillator, (0.0, 20.0), [1.0, 0.0], method=ODE113, rtol=1e-6, atol=1e-9)
    b = solve_ivp(oscillator, (0.0, 20.0), [1.0, 0.0], method=Ramp, rtol=1e-6, atol=1e-9)
    assert a.nfev != b.nfev
    for sol in (a, b):
        assert np.allclose(sol.y[:, -1], [np.cos(20.0), -np.sin(20.0)], rtol=0, atol=1e-4)
