"""The conformance suite: the checks the built-in backends and methods pass, for anyone's.

    from solvers.testing import check_backend, check_method
    outcomes = check_backend("numpy")          # every backend check at each precision it offers
    outcomes = check_method("rk23")            # every method check

From the command line, `python -m solvers check NAME` prints the table and exits 0 only when every required
check passes; as a pytest plugin, `pytest --pyargs solvers.testing --backend NAME` (or `--method NAME`).
The built-ins are held to the same suite in tests/test_conformance_builtins.py.
"""
from __future__ import annotations

from ..integrators import METHODS, get_method
from ..mobility import BACKENDS, BUILTIN_BACKENDS, PRECISIONS, BackendPlugin
from ..mobility import check_backend as registered_backend
from .backend import BACKEND_CHECKS, BackendUnder
from .checks import Check, Finding, Outcome, conforms, run_checks, table
from .method import METHOD_CHECKS

# the built-ins this machine can check (the CUDA backend needs a GPU; its checks run on the device script)
LOCAL_BACKENDS = ("cpu",)


def offered_precisions(name: str) -> tuple:
    """The precisions a backend offers: a plugin says so (BackendPlugin.precisions), a built-in offers all."""
    entry = BACKENDS.lookup(name)
    return entry.precisions if isinstance(entry, BackendPlugin) else tuple(PRECISIONS)


def backend_subjects(names=None, precisions=None) -> list:
    """The backends (None: the local built-ins and every installed plugin) at each precision asked (None: each
    one the backend offers)."""
    if names is None:
        names = [*LOCAL_BACKENDS, *(n for n in BACKENDS if n not in BUILTIN_BACKENDS)]
    out = []
    for name in names:
        registered_backend(name)
        offered = offered_precisions(name)
        for p in precisions or offered:
            out.append(BackendUnder(name, p))
    return out


def method_subjects(names=None) -> list:
    """The methods (None: every registered one), each checked to exist first."""
    names = list(METHODS) if names is None else names
    for name in names:
        get_method(name)
    return names


def check_backend(name: str, precisions=None, only=None) -> list:
    return [o for s in backend_subjects([name], precisions) for o in run_checks(BACKEND_CHECKS, s, only)]


def check_method(name: str, only=None) -> list:
    get_method(name)
    return run_checks(METHOD_CHECKS, name, only)


__all__ = ["BACKEND_CHECKS", "METHOD_CHECKS", "Check", "Finding", "Outcome", "BackendUnder", "check_backend",
           "check_method", "conforms", "run_checks", "table", "backend_subjects", "method_subjects"]
