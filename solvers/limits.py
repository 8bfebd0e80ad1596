"""What one run may ask for before it is refused: the cost of a drop and of a drop list, estimated up front.

A drop's memory is O(N) (the state, the integrator's history, the kernel's buffers, the snapshots) and its
time O(N^2) per evaluation.  Both are estimated here from N, T_k and the control, and a run above a limit
is refused in one line before anything is computed, unless the user asks for it (--allow-large).  The
estimates are deliberately generous (upper ends), so a refusal means "this cannot be what you meant".
"""
from __future__ import annotations

import os

from .integrators.control import FixedStep
from .validation import InputError

BYTES_PER_PARTICLE = 8 * 3 * 48  # float64 state and ~48 state-sized arrays: ode113's history, buffers, samples
SECONDS_PER_PAIR = 2e-9  # one wall pair term on one core of the slowest host seen (Zen 1, float64), rounded up
EVALUATIONS_PER_TAU = 6.0  # adaptive runs at the paper's tolerance: ~1.2 per tau measured, x5 for margin
EVALUATIONS_PER_STEP = 2  # abm4's PECE
MAX_DROP_SECONDS = 7 * 24 * 3600.0  # a week of one core for one drop
MAX_DROPS = 1_000_000  # drops in one run's list


def total_memory() -> int:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not Linux
        return 16 * 2 ** 30


def drop_estimate(n: int, t_max: float, control) -> dict:
    """Bytes and core-seconds one drop needs, at the generous end."""
    evaluations = (EVALUATIONS_PER_STEP * t_max / control.dt if isinstance(control, FixedStep)
                   else EVALUATIONS_PER_TAU * t_max)
    return {"bytes": BYTES_PER_PARTICLE * n, "seconds": evaluations * float(n) * float(n) * SECONDS_PER_PAIR,
            "evaluations": evaluations}


def control_words(control) -> str:
    """The control as a user wrote it ("rtol 1e-3, atol 1e-6" or "dt 0.1"), not its repr."""
    s = control.settings()
    return f"dt {s['dt']:g}" if s.get("dt") is not None else f"rtol {s['rtol']:g}, atol {s['atol']:g}"


def check_plan(specs, flag=lambda o: "--allow-large (tables only: a study runs its planned sizes)") -> None:
    """check_run for a list of drops of several settings (a study's plan): each distinct (N, T_k, control)
    once, against the whole list's length."""
    seen = set()
    for s in specs:
        k = (s.scene.n_particles, s.scene.t_max, repr(s.control))
        if k not in seen:
            seen.add(k)
            check_run(s.scene.n_particles, s.scene.t_max, s.control, len(specs), flag=flag)


def check_run(n: int, t_max: float, control, drops: int, allow_large: bool = False, flag=lambda o: o) -> dict:
    """Refuse (InputError, one line) a run whose drops cannot fit in memory or that lists more than MAX_DROPS
    drops, and, unless allow_large, one that asks for more than a week of one core per drop; returns the
    estimate."""
    est = drop_estimate(n, t_max, control)
    memory = total_memory()
    if est["bytes"] > memory / 2:
        raise InputError(f"N = {n} needs about {est['bytes'] / 2 ** 30:.3g} GiB per drop, more than half of this "
                         f"machine's {memory / 2 ** 30:.3g} GiB")
    if drops > MAX_DROPS:  # the drop list is held in memory (about a kilobyte a drop): a hard limit
        raise InputError(f"{drops} drops in one run is above the limit of {MAX_DROPS}; split the seeds over "
                         "several runs into one store (they resume and share it)")
    if allow_large:
        return est
    if est["seconds"] > MAX_DROP_SECONDS:
        raise InputError(f"one drop at N = {n} to T_k = {t_max:g} tau with {control_words(control)} is estimated at about "
                         f"{est['seconds'] / 86400:.3g} core-days ({est['evaluations']:.3g} evaluations of "
                         f"{n}^2 pairs), above the limit of {MAX_DROP_SECONDS / 86400:g} core-days; "
                         f"add {flag('allow_large')} if you mean it")
    return est
