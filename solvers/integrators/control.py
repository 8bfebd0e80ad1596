"""Accuracy control, one small type per kind: what a method is told about how accurate to be.

An adaptive method takes a Tolerance (rtol, atol and the options that only a
step-size controller has: an evaluation budget, max_step, first_step); a
fixed-step method takes a FixedStep (dt: its cost and accuracy are set by it).
Each validates itself.  A method declares the one kind it accepts
(`Method.control`), and `Method.control_from` is the only place that turns
loose options (keyword arguments, command-line flags, study cells) into a
control, so the rule "adaptive takes rtol/atol, fixed-step takes dt" and its
messages exist once.  Compare diffrax's PIDController and ConstantStepSize.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..protocol import PAPER_ATOL, PAPER_RTOL
from ..validation import InputError, InputTypeError, positive_finite, positive_int


RTOL_FLOOR = 100 * float(np.finfo(float).eps)  # SciPy's floor on rtol; below it nothing is asked that can be met
ATOL_CEILING = 1.0  # D: an absolute error as large as the drop accepts every step


@dataclass(frozen=True)
class Tolerance:
    """Error control of an adaptive method: a step is accepted when its error estimate meets rtol/atol.

    max_nfev: right-hand-side evaluations allowed (status -1, reason max_nfev), checked after each step,
    so one step's evaluations (e.g. LSODA's finite-difference Jacobian, 3N + 1 of them) may overshoot it.
    """

    rtol: float = PAPER_RTOL
    atol: float = PAPER_ATOL
    max_nfev: int | None = None
    max_step: float = math.inf
    first_step: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "rtol", positive_finite(self.rtol, "rtol"))
        object.__setattr__(self, "atol", positive_finite(self.atol, "atol"))
        if not RTOL_FLOOR <= self.rtol < 1.0:
            raise InputError(f"rtol must lie in [{RTOL_FLOOR:.3g}, 1): below {RTOL_FLOOR:.3g} (100 float64 epsilons, "
                             "where SciPy floors it) no step can meet it, and at 1 or more it accepts any step; "
                             f"got {self.rtol!r}")
        if self.atol >= ATOL_CEILING:
            raise InputError(f"atol must be below {ATOL_CEILING:g} D: the drop's diameter is 1, so an absolute error "
                             f"of {self.atol!r} D accepts any step")
        if self.max_nfev is not None:
            object.__setattr__(self, "max_nfev", positive_int(self.max_nfev, "max_nfev"))
        if self.max_step != math.inf:
            object.__setattr__(self, "max_step", positive_finite(self.max_step, "max_step"))
        if self.first_step is not None:
            object.__setattr__(self, "first_step", positive_finite(self.first_step, "first_step"))

    def settings(self) -> dict:
        """The drop-record fields (rtol, atol, dt; the budget only when set, so older keys stand)."""
        d = {"rtol": self.rtol, "atol": self.atol, "dt": None}
        if self.max_nfev is not None:
            d["max_nfev"] = self.max_nfev
        return d

    def options(self) -> dict:
        """As Result.options reports them."""
        return {"rtol": self.rtol, "atol": self.atol}

    def solver_options(self) -> dict:
        """The keyword arguments an adaptive OdeSolver takes."""
        return {"rtol": self.rtol, "atol": self.atol, "max_step": self.max_step, "first_step": self.first_step}


@dataclass(frozen=True)
class FixedStep:
    """A fixed step dt (tau): no error control; the step count, hence the cost, is fixed by it."""

    dt: float

    def __post_init__(self):
        object.__setattr__(self, "dt", positive_finite(self.dt, "dt"))

    max_nfev = None  # a fixed step's cost is set by dt: there is no budget to run out of

    def settings(self) -> dict:
        return {"rtol": None, "atol": None, "dt": self.dt}

    def options(self) -> dict:
        return {"dt": self.dt}

    def solver_options(self) -> dict:
        return {"dt": self.dt}


Control = Tolerance | FixedStep
ADAPTIVE_ONLY = ("rtol", "atol", "max_nfev", "max_step", "first_step")


def control_from(name: str, kind: type, flag=lambda option: option, **given) -> Control:
    """The control method `name` (accepting `kind`) gets from loose options; None means not given.

    flag(option) spells an option in messages (the command line says --rtol, the API rtol).
    """
    given = {k: v for k, v in given.items() if v is not None}
    for k, v in given.items():  # checked here too, so a message names the option as the caller spells it
        (positive_int if k == "max_nfev" else positive_finite)(v, flag(k))
    if kind is Tolerance:
        if "dt" in given:
            raise InputTypeError(f"{name} is adaptive: it takes {flag('rtol')}/{flag('atol')}, not {flag('dt')}")
        try:
            return Tolerance(**given)
        except InputError as exc:  # Tolerance names its fields; the caller's spelling is the flag
            text = str(exc)
            field = text.split(" ", 1)[0]
            raise type(exc)(flag(field) + text[len(field):] if field in given else text) from None
    if "dt" not in given:
        raise InputError(f"{name} is a fixed-step method and needs {flag('dt')} (the step size); none was given")
    extra = [flag(k) for k in ADAPTIVE_ONLY if k in given]
    if extra:
        raise InputTypeError(f"{name} is fixed-step: it takes {flag('dt')}, not {'/'.join(extra)} "
                             "(its cost is fixed by dt)")
    return FixedStep(given["dt"])
