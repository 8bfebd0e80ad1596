"""A method plugin for suspension-drops: SciPy's RK23 (Bogacki-Shampine 3(2)), which the suite does not register.

What a method must offer is an OdeSolver subclass; the class attributes `control` ("tolerance" for an adaptive
method, "fixed-step" for one that takes dt) and `norm` (how a step's error is measured) say what the suite
reports of it.
"""
from __future__ import annotations

from scipy.integrate import RK23

__version__ = "0.1.0"


class RK23Method(RK23):
    """SciPy's RK23, explicit Runge-Kutta 3(2) (Bogacki-Shampine), weighted RMS error norm."""

    control = "tolerance"
    norm = "rms"
