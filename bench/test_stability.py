"""Where methods fail: abm4 past its stability limit, loose tolerances, the wall, close pairs, singular configurations.

Each case is recorded with its status and reason (a failure is a result),
in results/stability.{json,md} and results/stability_abm4.png.

The abm4 limit is compared with an estimate: the AB4-AM4 PECE stability
boundary z* on the negative real axis (z* = -1.28, from the root condition
of its characteristic polynomial), over the spectral radius rho of the
drop's Jacobian (power iteration on finite differences of the right-hand
side) along the reference trajectory: dt* ~ |z*| / rho.  (On the imaginary
axis the method is weakly unstable for any step, so rotation-dominated
modes grow slowly rather than set a sharp limit.)
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from common import paper_control, publish, reference, scene
from solvers import METHODS, DropRHS, Scene, integrate
from solvers.integrators.abm4 import AB4, AM4

HORIZON = 50.0
ABM4_HORIZON = 100.0  # long enough for close pairs to form and the spectral radius to grow
ABM4_DTS = (0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2, 6.4)
PAIR_HORIZON, PAIR_MAX_STEPS = 0.5, 2_000
MAX_STEPS = 20_000  # per run: a method that needs more is recorded as max_steps, not waited for
LOOSE = (1e-1, 3e-1, 1.0)
NEAR_WALL = (0.55, 0.6, 0.65, 0.75)
PAIR_GAPS = (1e-2, 1e-4, 1e-6, 1e-8, 0.0)
ROWS: list = []


def pece_boundary(direction: complex) -> float:
    """|z| where AB4-AM4 PECE stops being root-stable along the ray z = s * direction."""
    def stable(z):
        # y_{n+1} = y_n + z [a0 (y_n + z sum b_j y_{n-j}) + sum_{j>=1} a_j y_{n+1-j}]: companion roots
        b, a = AB4, AM4
        c = np.zeros(5, complex)  # coefficients of y_{n+1}, y_n, y_{n-1}, y_{n-2}, y_{n-3}
        c[0] = 1.0
        c[1] = -(1.0 + z * a[0] + z * a[1])
        c[2] = -z * a[2]
        c[3] = -z * a[3]
        c[1:] += -z * z * a[0] * b
        return np.max(np.abs(np.roots(c))) <= 1.0 + 1e-9
    lo, hi = 0.0, 10.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid * direction) else (lo, mid)
    return lo


def spectral_radius(rhs, y, iters=40, seed=0):
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(y.size)
    v /= np.linalg.norm(v)
    f0 = rhs(0.0, y)
    eps = 1e-7
    lam = 0.0
    for _ in range(iters):
        w = (rhs(0.0, y + eps * v) - f0) / eps
        lam = np.linalg.norm(w)
        v = w / lam
    return float(lam)


def record(case, where, method, setting, res, **extra):
    ROWS.append({"case": case, "scene": where, "method": method, "setting": setting, "status": res.status,
                 "reason": res.reason, "message": res.message, "nfev": res.nfev, "t_final": res.t_final, **extra})


@pytest.mark.parametrize("where", ["free", "h1"])
def test_abm4_stability_limit(where):
    sc = scene(where)
    rhs = sc.rhs()
    _, ref = reference(where, (10.0, HORIZON))
    rho = max(spectral_radius(rhs, y) for y in [sc.y0()] + [ref.y[:, k] for k in range(ref.y.shape[1])])
    z_real = pece_boundary(-1.0)
    ref50, _ = reference(where, (10.0, HORIZON))
    outcomes = []
    for dt in ABM4_DTS:
        res = integrate(rhs, sc.y0(), (0.0, ABM4_HORIZON), "abm4", dt=dt, t_eval=[HORIZON])
        err = float(np.abs(res.y[:, 0] - ref50[-1]).max()) if res.t.size else None
        record("abm4_dt_sweep", where, "abm4", dt, res, rho=rho, dt_limit_real=z_real / rho, error_50=err)
        outcomes.append(res.status)
    # a failure is a status, never an exception; the finest step runs through
    assert outcomes[0] == 0 and set(outcomes) <= {0, -1}


@pytest.mark.parametrize("where", ["free", "h1"])
@pytest.mark.parametrize("method", [m for m, s in METHODS.items() if s.adaptive])
def test_loose_tolerances(method, where):
    sc = scene(where)
    for rtol in LOOSE:
        res = integrate(sc.rhs(), sc.y0(), (0.0, HORIZON), method, rtol=rtol, atol=rtol * 1e-3,
                        max_steps=MAX_STEPS)
        ref, _ = reference(where, (10.0, HORIZON))
        err = float(np.abs(res.y_final - ref[-1]).max()) if res.status == 0 else None
        record("loose_tolerance", where, method, rtol, res, error_50=err)
        assert res.status in (0, -1)


@pytest.mark.parametrize("h", NEAR_WALL)
def test_drop_touching_close_to_the_wall(h):
    sc = Scene(700, h, seed=0)
    for method in METHODS:
        res = integrate(sc.rhs(), sc.y0(), (0.0, HORIZON), method, paper_control(method, 0.1), max_steps=MAX_STEPS)
        record("near_wall", f"h/D={h:g}", method, h, res, z_min_0=float(sc.initial_positions()[:, 2].min()))
        assert res.status in (0, -1)


@pytest.mark.parametrize("gap", PAIR_GAPS)
def test_two_particles_brought_close(gap):
    sc = Scene(700, math.inf, seed=0)
    p = sc.initial_positions()
    p[1] = p[0] + np.array([0.0, gap, 0.0])  # side by side, normal to gravity
    rhs = DropRHS(700, False)
    for method in METHODS:
        res = integrate(rhs, p.ravel(), (0.0, PAIR_HORIZON), method, paper_control(method, 0.1),
                        max_steps=PAIR_MAX_STEPS)
        record("close_pair" if gap > 0 else "coincident_pair", "free", method, gap, res)
        if gap == 0.0:
            assert res.status == -1 and res.reason == "nonfinite"


@pytest.fixture(scope="module", autouse=True)
def report(results_dir):
    yield
    if not ROWS:
        return
    cmd = "pytest bench/test_stability.py"
    lines = ["# Where methods fail", "",
             f"Horizons: {HORIZON:g} tau (loose tolerances, near wall; error at {HORIZON:g} tau against DOP853 "
             f"1e-12), {ABM4_HORIZON:g} tau (abm4 sweep), {PAIR_HORIZON:g} tau with at most {PAIR_MAX_STEPS} steps "
             "(close pairs).", "",
             "| case | scene | method | setting | status | nfev | t reached | error @50 tau | message |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in ROWS:
        err = r.get("error_50")
        lines.append(f"| {r['case']} | {r['scene']} | {r['method']} | {r['setting']:g} | {r['reason']} | "
                     f"{r['nfev']} | {r['t_final']:.4g} | {'' if err is None else f'{err:.2e}'} | "
                     f"{r['message'][:140]} |")
    sweep = [r for r in ROWS if r["case"] == "abm4_dt_sweep"]
    if sweep:
        lines += ["", "## abm4: failing dt against the PECE stability estimate", "",
                  "| scene | rho [1/tau] | dt* = 1.28 / rho | largest dt that ran | first dt that failed |",
                  "|---|---|---|---|---|"]
        for where in sorted({r["scene"] for r in sweep}):
            rs = [r for r in sweep if r["scene"] == where]
            ok = [r["setting"] for r in rs if r["status"] == 0]
            bad = [r["setting"] for r in rs if r["status"] < 0]
            lines.append(f"| {where} | {rs[0]['rho']:.3g} | {rs[0]['dt_limit_real']:.3g} | "
                         f"{max(ok) if ok else '-'} | {min(bad) if bad else '-'} |")
    publish(results_dir, "stability", {"rows": ROWS}, lines, cmd)
    if sweep:
        _chart(sweep, results_dir, cmd)


def _chart(sweep, results_dir, cmd):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, where in enumerate(sorted({r["scene"] for r in sweep})):
        rs = [r for r in sweep if r["scene"] == where]
        for r in rs:
            ax.plot(r["setting"], i, "o" if r["status"] == 0 else "x", color="C0" if r["status"] == 0 else "C3",
                    ms=9)
        ax.axvline(rs[0]["dt_limit_real"], color=f"C{i + 1}", ls="--", label=f"{where}: 1.28/rho")
    ax.set_xscale("log")
    ax.set_yticks(range(len({r['scene'] for r in sweep})), sorted({r["scene"] for r in sweep}))
    ax.set_xlabel("dt [tau]")
    ax.set_title(f"abm4 to {ABM4_HORIZON:g} tau: o ran, x failed (status recorded)", fontsize=9)
    ax.legend(fontsize=7)
    fig.text(0.01, 0.005, cmd, fontsize=6)
    fig.tight_layout()
    fig.savefig(results_dir / "stability_abm4.png", dpi=120)
    plt.close(fig)
