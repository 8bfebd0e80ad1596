"""The conformance suite as a pytest plugin (registered under pytest11, so it loads wherever the package is installed):
`pytest --pyargs solvers.testing --backend NAME [--precision P]` or `--method NAME` (several of each may be given;
without either, every built-in and installed plugin)."""
from __future__ import annotations


def pytest_addoption(parser):
    group = parser.getgroup("suspension_drops", "conformance of a backend or a method (solvers.testing)")
    group.addoption("--backend", action="append", default=[], metavar="NAME",
                    help="a backend to hold to the backend checks (registered, a plugin's, or package.module:Class)")
    group.addoption("--precision", action="append", default=[], metavar="P",
                    help="the backend's precision(s) to check (default: every one it offers)")
    group.addoption("--method", action="append", default=[], metavar="NAME",
                    help="a method to hold to the method checks")


def pytest_generate_tests(metafunc):
    from . import backend_subjects, method_subjects

    opt = metafunc.config.getoption
    asked = bool(opt("backend") or opt("method"))
    if "backend_case" in metafunc.fixturenames:
        subjects = backend_subjects(opt("backend") or ([] if asked else None), opt("precision") or None)
        cases = [(s, c) for s in subjects for c in checks_of("backend")]
        metafunc.parametrize("backend_case", cases, ids=[f"{s.name}-{s.precision}-{c.name}" for s, c in cases])
    if "method_case" in metafunc.fixturenames:
        subjects = method_subjects(opt("method") or ([] if asked else None))
        cases = [(s, c) for s in subjects for c in checks_of("method")]
        metafunc.parametrize("method_case", cases, ids=[f"{s}-{c.name}" for s, c in cases])


def checks_of(kind):
    from . import BACKEND_CHECKS, METHOD_CHECKS

    return BACKEND_CHECKS if kind == "backend" else METHOD_CHECKS
