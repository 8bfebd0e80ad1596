"""Each conformance check as one pytest test (plugin.py has the options).  A required check fails the test;
a recorded one (where a method fails) passes and says what it found."""
from __future__ import annotations

import pytest

from .checks import run_checks


def _judge(subject, check):
    outcome = run_checks([check], subject)[0]
    finding = outcome.finding
    if finding.passed is None:
        pytest.skip(f"not applicable: {finding.reason}")
    print(f"{check.name}: {outcome.word}: {finding.figure} {finding.reason}")
    if check.required:
        assert finding.passed, f"{check.name}: {finding.figure}; {finding.reason}"


def test_backend_conformance(backend_case):
    subject, check = backend_case
    _judge(subject, check)


def test_method_conformance(method_case):
    subject, check = method_case
    _judge(subject, check)
