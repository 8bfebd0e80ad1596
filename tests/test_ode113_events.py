"""Issue 32.15: ODE113's events, as SciPy tests its own solvers' (direction, terminal, an event zero at t0),
against event times found on the exact solution."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from solvers import ODE113


def rational(t, y):
    """y = (t / (t + 10), 10 t / (t + 10)^2) solves this from t = 5 (SciPy's fun_rational)."""
    return [y[1] / t, y[1] * (y[0] + 2 * y[1] - 1) / (t * (y[0] - 1))]


def exact(t):
    return np.array([t / (t + 10), 10 * t / (t + 10) ** 2])


def e_rise(t, y):  # y0 - y1^0.7: changes sign once on [5, 15]
    return y[0] - y[1] ** 0.7


def e_fall(t, y):
    return y[1] ** 0.6 - y[0]


def true_root(event, a=5.0, b=15.0):
    return brentq(lambda t: event(t, exact(t)), a, b, xtol=1e-14)


Y0 = exact(5.0)
TOL = {"rtol": 1e-8, "atol": 1e-11}


@pytest.mark.parametrize("direction", [0, 1, -1])
def test_an_event_is_found_where_the_exact_solution_crosses(direction):
    e = lambda t, y: e_rise(t, y)  # noqa: E731
    e.direction = direction
    r = solve_ivp(rational, (5, 15), Y0, method=ODE113, events=e, **TOL)
    assert r.status == 0
    root = true_root(e_rise)
    sign_at_root = np.sign(e_rise(root + 1e-6, exact(root + 1e-6)) - e_rise(root - 1e-6, exact(root - 1e-6)))
    expected = [root] if direction in (0, sign_at_root) else []
    assert np.allclose(r.t_events[0], expected, rtol=0, atol=1e-6)
    for t, y in zip(r.t_events[0], r.y_events[0]):
        assert np.allclose(y, exact(t), rtol=1e-6, atol=1e-9)


def test_a_terminal_event_stops_the_run_at_its_root():
    e = lambda t, y: e_fall(t, y)  # noqa: E731
    e.terminal = True
    r = solve_ivp(rational, (5, 15), Y0, method=ODE113, events=[e_rise, e], **TOL)
    assert r.status == 1
    assert abs(r.t[-1] - true_root(e_fall)) < 1e-6 and abs(r.t_events[1][0] - r.t[-1]) < 1e-12


def kepler(t, y):
    r3 = np.hypot(y[0], y[1]) ** 3
    return [y[2], y[3], -y[0] / r3, -y[1] / r3]


@pytest.mark.parametrize("method", [ODE113, "RK45", "DOP853"])
def test_an_event_that_is_zero_at_t0_is_reported_there(method):
    """A Kepler orbit (e = 0.5, a = 1) from periapsis: y = 0 at t = 0 and at t = pi (apoapsis)."""
    e = 0.5
    y0 = [1 - e, 0.0, 0.0, np.sqrt((1 + e) / (1 - e))]
    r = solve_ivp(kepler, (0, 1.9 * np.pi), y0, method=method, events=lambda t, y: y[1], rtol=1e-8, atol=1e-10)
    assert r.status == 0
    assert np.allclose(r.t_events[0], [0.0, np.pi], atol=1e-6)


def test_the_interpolant_is_exact_at_both_ends_of_every_step():
    s = ODE113(rational, 5.0, Y0, 15.0, **TOL)
    for _ in range(20):
        y_old = s.y.copy()
        s.step()
        d = s.dense_output()
        assert np.array_equal(d(s.t_old), y_old) and np.array_equal(d(s.t), s.y)
