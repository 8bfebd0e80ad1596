"""What a conformance check is, what it found, and the table that says it.

A check is a function of the thing checked (a backend name and precision, or a method name) that returns a
`Finding`: passed (True, False, or None where the check does not apply), the measured figure in words, and
for a failure its reason.  `required` checks decide the verdict; the others (where a method fails, as
bench/test_stability.py records it) are results, printed and never failed.
"""
from __future__ import annotations

from dataclasses import dataclass

from hypothesis import HealthCheck, settings

# every property runs on the same examples on every machine (derandomize: seeded, as every random input
# here), enough of them to find what the built-ins' own tests found, few enough for a first reading in seconds
PROPERTY_SETTINGS = settings(max_examples=60, derandomize=True, database=None, deadline=None,
                             suppress_health_check=list(HealthCheck), print_blob=False)


@dataclass(frozen=True)
class Finding:
    passed: bool | None  # None: the check does not apply (a backend without spheres, ...)
    figure: str  # what was measured, e.g. "max |error| / bound = 0.031"
    reason: str = ""  # why it failed or does not apply

    def __post_init__(self):  # a numpy bool is not False to `is`: hold a plain one
        if self.passed is not None:
            object.__setattr__(self, "passed", bool(self.passed))


@dataclass(frozen=True)
class Check:
    name: str
    what: str  # one line: what it holds the code to
    run: object  # run(subject) -> Finding
    required: bool = True


@dataclass(frozen=True)
class Outcome:
    check: Check
    finding: Finding

    @property
    def word(self) -> str:
        if self.finding.passed is None:
            return "n/a"
        if not self.check.required:
            return "recorded"
        return "passed" if self.finding.passed else "FAILED"


def run_checks(checks, subject, only=None) -> list[Outcome]:
    """Every check on subject; an exception inside one is that check's failure, with its one line."""
    out = []
    for c in checks:
        if only and c.name not in only:
            continue
        try:
            finding = c.run(subject)
        except Exception as exc:  # someone else's code may raise anything: a failed check, not a traceback
            finding = Finding(False, "raised", f"{exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
        out.append(Outcome(c, finding))
    return out


def conforms(outcomes) -> bool:
    """Whether every required check that applies passed."""
    return all(o.finding.passed is not False for o in outcomes if o.check.required)


def table(title: str, outcomes) -> str:
    lines = [f"# Conformance: {title}", "", "| check | required | result | measured | what it holds to | reason |",
             "|---|---|---|---|---|---|"]
    for o in outcomes:
        lines.append(f"| {o.check.name} | {'yes' if o.check.required else 'no'} | {o.word} | {o.finding.figure} | "
                     f"{o.check.what} | {o.finding.reason} |")
    passed = sum(o.word == "passed" for o in outcomes)
    required = sum(o.check.required and o.finding.passed is not None for o in outcomes)
    lines += ["", f"{passed} of {required} required checks passed: "
              + ("conforms." if conforms(outcomes) else "does NOT conform.")]
    return "\n".join(lines)
