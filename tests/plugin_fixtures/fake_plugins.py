"""Plugins for tests/test_plugins.py: one good method, one class that is no OdeSolver, one module that fails."""
from scipy.integrate import RK23


class GoodMethod(RK23):
    """RK23 under another name."""

    norm = "rms"


class NotASolver:
    pass


class BadControl(RK23):
    control = "sometimes"


class OffByOneInAMillion:
    """The CPU's pair sum, 1e-6 too fast: every check that compares with a reference must catch it."""

    def __init__(self, n, pairs, precision, scale, radius=None, **kw):
        from solvers.mobility.cpu import CpuSum

        self.inner = CpuSum(n, pairs, precision, scale * (1.0 + 1e-6), radius, **kw)

    def __call__(self, pos, out):
        return self.inner(pos, out)


class ShiftedInterpolant(RK23):
    """RK23 whose dense output is off by 1e-6 at every time."""

    def _dense_output_impl(self):
        inner = super()._dense_output_impl()
        shifted = type(inner).__call__

        class Shifted(type(inner)):
            def __call__(self, t):
                return shifted(self, t) + 1e-6

        inner.__class__ = Shifted
        return inner
