"""The integrators: tolerances met, orders, agreement with DOP853, exact solutions, failures."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from solvers import ODE113, METHODS, DropRHS, Scene, integrate
from solvers.integrators.ode113 import GSTAR

ADAPTIVE = [name for name, m in METHODS.items() if m.adaptive]
FIXED = [name for name, m in METHODS.items() if not m.adaptive]


def opts(name, tol):
    """Options for `name` at a tolerance-like accuracy level `tol`."""
    if METHODS[name].adaptive:
        return {"rtol": tol, "atol": tol * 1e-3}
    return {"dt": 4.0 * tol ** 0.25 * 0.05}


# --- ode113 on problems with known solutions ---------------------------------

def harmonic(t, y):
    return np.array([y[1], -y[0]])


def decay(t, y):
    return -np.array([1.0, 3.0]) * y


def gaussian(t, y):
    return -2.0 * t * y


KNOWN = {
    "harmonic": (harmonic, [1.0, 0.0], 10.0, lambda t: np.array([np.cos(t), -np.sin(t)])),
    "decay": (decay, [1.0, 2.0], 3.0, lambda t: np.array([np.exp(-t), 2.0 * np.exp(-3.0 * t)])),
    "gaussian": (gaussian, [1.0], 2.5, lambda t: np.array([np.exp(-t * t)])),
}


@pytest.mark.parametrize("problem", sorted(KNOWN))
@pytest.mark.parametrize("rtol", [1e-3, 1e-6, 1e-9])
def test_ode113_meets_tolerance(problem, rtol):
    fun, y0, t1, exact = KNOWN[problem]
    atol = rtol * 1e-3
    res = integrate(fun, y0, (0.0, t1), "ode113", rtol=rtol, atol=atol, t_eval=np.linspace(0, t1, 11))
    assert res.status == 0, res.message
    y_true = exact(res.t)
    e = (res.y - y_true) / (atol + rtol * np.abs(y_true))
    # global error over a few units of time, in units of the local tolerance
    assert np.abs(e).max() < 20
    # bounded cost: the order rises to what the tolerance needs
    assert res.nfev < {1e-3: 120, 1e-6: 300, 1e-9: 600}[rtol]


def test_ode113_through_solve_ivp_with_dense_output():
    sol = solve_ivp(harmonic, (0.0, 10.0), [1.0, 0.0], method=ODE113, rtol=1e-8, atol=1e-11,
                    dense_output=True)
    assert sol.status == 0
    tq = np.linspace(0.0, 10.0, 101)
    assert np.abs(sol.sol(tq)[0] - np.cos(tq)).max() < 1e-6


def test_ode113_dense_output_is_exact_for_polynomials():
    # y' = 3t^2 + 1: order <= 3 interpolants reproduce the cubic solution
    sol = solve_ivp(lambda t, y: np.array([3.0 * t * t + 1.0]), (0.0, 2.0), [0.0], method=ODE113,
                    rtol=1e-10, atol=1e-12, dense_output=True)
    tq = np.linspace(0.0, 2.0, 37)
    assert np.allclose(sol.sol(tq)[0], tq**3 + tq, rtol=0, atol=1e-9)


def test_ode113_error_constants():
    # implicit Adams error constants: 1/2, 1/12, 1/24, 19/720, 3/160
    assert np.allclose(GSTAR[1:6], [1 / 2, 1 / 12, 1 / 24, 19 / 720, 3 / 160])


def test_ode113_max_norm_controls_every_component():
    """One fast component among many slow ones: the max norm keeps its error at tolerance."""
    n = 1000
    rates = np.zeros(n)
    rates[0] = 5.0

    def fun(t, y):
        return -rates * y + 1e-3

    y0 = np.ones(n)
    rtol, atol = 1e-4, 1e-8
    res = integrate(fun, y0, (0.0, 2.0), "ode113", rtol=rtol, atol=atol)
    exact0 = 1e-3 / 5.0 + (1 - 1e-3 / 5.0) * np.exp(-10.0)
    assert abs(res.y_final[0] - exact0) / (atol + rtol * abs(exact0)) < 20


# --- abm4 ----------------------------------------------------------------------

def test_abm4_refuses_to_run_without_dt():
    with pytest.raises(ValueError, match="fixed-step method and needs dt"):
        integrate(decay, [1.0, 2.0], (0.0, 1.0), "abm4")
    with pytest.raises(TypeError, match="takes dt, not rtol"):
        integrate(decay, [1.0, 2.0], (0.0, 1.0), "abm4", dt=0.1, rtol=1e-3)
    with pytest.raises(TypeError, match="adaptive: it takes rtol/atol, not dt"):
        integrate(decay, [1.0, 2.0], (0.0, 1.0), "ode113", dt=0.1)


def test_abm4_convergence_order_is_four():
    dts = np.array([0.1, 0.05, 0.025, 0.0125])
    errs = []
    for dt in dts:
        res = integrate(harmonic, [1.0, 0.0], (0.0, 4.0), "abm4", dt=float(dt))
        errs.append(np.abs(res.y_final - [np.cos(4.0), -np.sin(4.0)]).max())
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 3.7 < slope < 4.3


def test_abm4_samples_between_steps():
    res = integrate(harmonic, [1.0, 0.0], (0.0, 1.0), "abm4", dt=0.01, t_eval=[0.0, 0.123, 0.5, 1.0])
    assert np.allclose(res.y[0], np.cos(res.t), atol=1e-7)


# --- all methods on a drop -----------------------------------------------------

@pytest.fixture(scope="module")
def drop_reference():
    scene = Scene(700, 1.0, seed=3)
    rhs = scene.rhs()
    ref = integrate(rhs, scene.y0(), (0.0, 2.0), "dop853", rtol=1e-12, atol=1e-14)
    assert ref.status == 0
    return scene, ref


@pytest.mark.parametrize("name", list(METHODS))
def test_every_method_agrees_with_dop853_on_a_drop(drop_reference, name):
    scene, ref = drop_reference
    tol = 1e-6
    res = integrate(scene.rhs(), scene.y0(), (0.0, 2.0), name, **({"rtol": tol, "atol": tol * 1e-3}
                    if METHODS[name].adaptive else {"dt": 0.01}))
    assert res.status == 0, res.message
    err = np.abs(res.y_final - ref.y_final).max()
    scale = np.abs(ref.y_final).max()
    if not METHODS[name].adaptive:
        assert err < 1e-6  # dt = 0.01 tau, fourth order
        return
    # global error after 2 tau in units of the local tolerance; RMS-norm codes may
    # let one component of 3N err sqrt(3N) times more than a max-norm code
    allowance = 10.0 * (1.0 if METHODS[name].norm == "max" else np.sqrt(scene.y0().size))
    assert err <= allowance * tol * scale


# --- exact solutions of the point-force dynamics -------------------------------

def _exact_cases():
    # one particle beside the wall: uniform motion along x at 15/(128 h)
    one = np.array([[0.3, -0.2, 0.8]])
    # a free-space pair: T0 is even, so both move with the same constant velocity
    pair = np.array([[0.0, 0.0, 0.0], [0.31, -0.22, 0.17]])
    # a regular ring in a plane normal to gravity: G . x = x / r for r normal to x,
    # and every particle sees the same ring: rigid translation along x
    k = np.arange(7)
    ring = np.stack([np.zeros(7), 0.4 * np.cos(2 * np.pi * k / 7), 0.4 * np.sin(2 * np.pi * k / 7)], axis=1)
    return {"one_beside_wall": (one, True), "free_pair": (pair, False), "free_ring": (ring, False)}


EXACT = _exact_cases()


@pytest.mark.parametrize("case", sorted(EXACT))
@pytest.mark.parametrize("name", list(METHODS))
def test_methods_keep_exact_uniform_motion(case, name):
    positions, wall = EXACT[case]
    rhs = DropRHS(len(positions), wall)
    v = rhs(0.0, positions.ravel())
    t1 = 20.0
    res = integrate(rhs, positions.ravel(), (0.0, t1), name, **opts(name, 1e-6))
    assert res.status == 0, res.message
    exact = positions.ravel() + v * t1
    assert np.abs(res.y_final - exact).max() <= 1e-9 * max(1.0, np.abs(exact).max())
    if case == "one_beside_wall":
        assert v[0] == pytest.approx(15.0 / (128.0 * 0.8), rel=1e-14)


# --- failures are results ------------------------------------------------------

class Sinking(DropRHS):
    """A drop pushed towards the wall: the model's check must stop it at the wall."""

    def into(self, t, y, out):
        super().into(t, y, out)
        out[2::3] -= 1.0
        return out


@pytest.mark.parametrize("name", list(METHODS))
def test_wall_crossing_is_reported_with_particle(name):
    p = np.array([[0.0, 0.0, 2.0], [0.3, 0.0, 0.5], [0.0, 0.4, 1.5]])
    res = integrate(Sinking(3, True), p.ravel(), (0.0, 3.0), name, t_eval=np.linspace(0, 3, 61),
                    **opts(name, 1e-4))
    # the wall term grows like 1/z: adaptive codes shrink the step as the particle
    # arrives; whichever way the run ends, it names the particle and the time
    assert res.status == -1
    assert res.reason in {"wall_crossing", "step_size_collapse", "stalled", "max_steps", "nonfinite"}
    assert res.failure_particle == 1
    assert "particle 1" in res.message and "wall" in res.message
    assert 0.4 <= res.failure_time <= 0.6


@pytest.mark.parametrize("name", list(METHODS))
def test_nan_is_reported(name):
    def fun(t, y):
        return np.full_like(y, np.nan) if t > 0.5 else -y

    res = integrate(fun, [1.0, 1.0], (0.0, 2.0), name, t_eval=np.linspace(0, 2, 41), **opts(name, 1e-4))
    assert res.status == -1 and res.reason == "nonfinite"
    assert "non-finite" in res.message
    assert 0.5 < res.failure_time <= 1.0
    # the samples before the failure are kept (a step may have straddled t = 0.5)
    assert np.all(np.isfinite(res.y)) and res.t.size >= 6


@pytest.mark.parametrize("name", list(METHODS))
def test_coincident_particles_at_the_start_fail_at_once(name):
    p = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.5, 0.0, 1.0]])  # particles 0 and 1 coincide
    res = integrate(DropRHS(3, True), p.ravel(), (0.0, 1.0), name, **opts(name, 1e-4))
    assert res.status == -1 and res.reason == "nonfinite"
    assert "not finite at the initial state" in res.message or "non-finite" in res.message
    assert res.failure_time < 0.05  # at the start (LSODA reports its first internal point)


@pytest.mark.parametrize("name", ADAPTIVE)
def test_singular_blowup_is_reported(name):
    # y' = y^2, y(0) = 1 blows up at t = 1
    res = integrate(lambda t, y: y * y, [1.0], (0.0, 2.0), name, rtol=1e-6, atol=1e-9, max_steps=100_000)
    assert res.status == -1
    assert res.reason in {"step_size_collapse", "stalled", "max_steps", "nonfinite"}
    assert res.failure_time == pytest.approx(1.0, abs=0.01)
    assert "t = " in res.message


def test_abm4_past_its_stability_limit_blows_up_with_a_status():
    # AB4-AM4 PECE on y' = -lam y is stable up to h lam ~ 1.3; dt lam = 5 is well past it
    res = integrate(lambda t, y: -50.0 * y, [1.0, -1.0], (0.0, 5.0), "abm4", dt=0.1)
    assert res.status == -1 and res.reason == "unstable"
    assert "blew up" in res.message and "dt = 0.1" in res.message
    stable = integrate(lambda t, y: -50.0 * y, [1.0, -1.0], (0.0, 5.0), "abm4", dt=0.01)
    assert stable.status == 0


def test_ode113_step_size_collapse():
    res = integrate(lambda t, y: y * y, [1.0], (0.0, 2.0), "ode113")
    assert res.reason == "step_size_collapse" and "step size collapsed" in res.message


def test_max_steps_is_a_status():
    res = integrate(harmonic, [1.0, 0.0], (0.0, 100.0), "ode113", rtol=1e-10, atol=1e-12, max_steps=50)
    assert res.status == -1 and res.reason == "max_steps" and "max_steps" in res.message


def test_observer_stops_the_run():
    seen = []

    def observer(t, y):
        seen.append(t)
        return t >= 0.3

    res = integrate(decay, [1.0, 2.0], (0.0, 1.0), "ode113", t_eval=np.linspace(0, 1, 11), observer=observer)
    assert res.status == 1 and res.reason == "observer"
    assert res.t_final == pytest.approx(0.3) and len(seen) == 4


def test_unknown_method_lists_the_valid_ones():
    # the built-ins first, then any installed plugin's name
    with pytest.raises(ValueError, match=r"method must be one of ode113, ode113-pec, vode-adams, lsoda, abm4, "
                                         r"dop853(, [\w-]+)* \(or package.module:Class\); got 'rk45'"):
        integrate(decay, [1.0, 2.0], (0.0, 1.0), "rk45")


@pytest.mark.parametrize("bad", [{"rtol": 0.0}, {"rtol": -1e-3}, {"atol": np.inf}, {"rtol": np.nan}])
def test_bad_tolerances(bad):
    with pytest.raises(ValueError, match="must be a positive finite number"):
        integrate(decay, [1.0, 2.0], (0.0, 1.0), "ode113", **bad)


@pytest.mark.parametrize("name", [m for m in METHODS if METHODS[m].adaptive])
def test_evaluation_budget_stops_every_adaptive_method_with_its_reason(name):
    sc = Scene(60, 1.0, seed=1)
    # VODE is driven from sample to sample, so its budget is checked at the samples (and every VODE_CHUNK
    # internal steps); the others check after every step
    res = integrate(sc.rhs(), sc.y0(), (0.0, 200.0), name, rtol=1e-8, atol=1e-11, max_nfev=200,
                    t_eval=np.arange(0.0, 200.5, 1.0), keep_samples=False)
    assert res.status == -1 and res.reason == "max_nfev", res.message
    assert res.nfev > 200 and res.t_final < 200.0
    assert res.nfev < 200 + (200 if name == "vode-adams" else 20)  # never a whole run past the budget


def test_evaluation_budget_is_refused_by_fixed_step_methods():
    sc = Scene(10, 1.0, seed=1)
    with pytest.raises(TypeError, match="max_nfev"):
        integrate(sc.rhs(), sc.y0(), (0.0, 1.0), "abm4", dt=0.1, max_nfev=100)


def test_vode_one_step_mode_equals_vode_normal_mode_bit_for_bit():
    """VodeAdams reads VODE's work arrays (Nordsieck history, HU, NQU), which SciPy exposes only privately,
    as its own _ivp/lsoda.py does for LSODA.  If a SciPy release moves them, the samples stop equalling what
    VODE itself returns in normal mode, and this fails."""
    from scipy.integrate import ode

    sc = Scene(30, 1.5, seed=4, t_max=30.0)
    rhs = sc.rhs()
    samples = np.arange(2.0, 30.0 + 1e-9, 2.0)
    vode = ode(rhs)
    vode.set_integrator("vode", method="adams", with_jacobian=False, rtol=1e-3, atol=1e-6, nsteps=5000,
                        max_step=0.0, first_step=0.0)
    vode.set_initial_value(sc.y0(), 0.0)
    normal = np.stack([vode.integrate(t).copy() for t in samples], axis=1)
    res = integrate(rhs, sc.y0(), (0.0, 30.0), "vode-adams", t_eval=samples)
    assert res.status == 0 and res.t_final == 30.0
    assert np.array_equal(res.y, normal)
