"""`python -m solvers check NAME`: the conformance suite (solvers.testing) on one backend or method, as a table;
exit 0 only when every required check passes."""
from __future__ import annotations

from pathlib import Path

from .cli_common import UsageError
from .integrators import METHODS
from .mobility import BACKENDS, PRECISIONS


def add_check_parser(sub) -> None:
    c = sub.add_parser("check", help="hold a backend or a method (yours too: a plugin or package.module:Class) to "
                                     "the conformance suite the built-ins pass",
                       description="Run every conformance check (solvers.testing) on NAME and print the table: "
                                   "each check, passed or failed, and what it measured. Exit 0 only when every "
                                   "required check passes; the 'where it fails' cases of a method are recorded, "
                                   "never failed.")
    c.add_argument("name", metavar="NAME",
                   help="a backend (%s) or a method (%s), a plugin's name, or package.module:Class"
                        % (", ".join(BACKENDS), ", ".join(METHODS)))
    c.add_argument("--kind", choices=("backend", "method"), default=None,
                   help="which NAME is, where it could be either (a package.module:Class spelling)")
    c.add_argument("--precision", choices=PRECISIONS, action="append", default=None,
                   help="a backend's precision to check (repeatable; default: each one it offers)")
    c.add_argument("--only", metavar="CHECKS", help="comma list of check names (default: all)")
    c.add_argument("--table", type=Path, metavar="FILE", help="also write the table to FILE (Markdown)")


def _kind(name: str, kind: str | None) -> str:
    if kind is not None:
        return kind
    in_methods, in_backends = name in METHODS, name in BACKENDS
    if in_methods and in_backends:
        raise UsageError(f"check: {name} is both a method and a backend; give --kind")
    if in_methods:
        return "method"
    if in_backends:
        return "backend"
    # neither: the registry's own refusal (a broken plugin's line, or the registered names)
    raise UsageError(f"check: {name}: {METHODS.unknown(name)}; or {BACKENDS.unknown(name)}")


def run_check(args) -> int:
    from .testing import check_backend, check_method, conforms, table  # deferred: hypothesis and the references

    kind = _kind(args.name, args.kind)
    only = set(args.only.split(",")) if args.only else None
    if kind == "method":
        outcomes = check_method(args.name, only)
        title = f"method {args.name}"
    else:
        outcomes = check_backend(args.name, args.precision, only)
        title = f"backend {args.name} ({', '.join(args.precision) if args.precision else 'each precision it offers'})"
    if not outcomes:
        raise UsageError(f"check: no check named {args.only!r}")
    text = table(title, outcomes)
    print(text)
    if args.table is not None:
        args.table.parent.mkdir(parents=True, exist_ok=True)
        args.table.write_text(text + "\n")
    return 0 if conforms(outcomes) else 1
