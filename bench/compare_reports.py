"""Regenerated reports, before against after a code change: every output file compared, byte for byte.

    # in a copy A of the stores, with the code before:  python -m solvers report --out results/<store> ...
    # in a copy B, with the code after: the same commands; then
    python bench/compare_reports.py A/results B/results protocol_mixed ensemble_300 statistics

Every file a report wrote (CSV, Markdown, JSON, PNG; not the drops) must be the same in both copies, but
for what records when and where it ran: the Markdown footer (command, commit, date, machine) and, in JSON,
the provenance and the elapsed time (from the copies' file times).  Writes results/evidence/refactor_reports.md.
"""
from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

RESULTS = Path(__file__).resolve().parent.parent / "results" / "evidence"  # development evidence, not science


def normalized(path: Path) -> bytes:
    data = path.read_bytes()
    if path.suffix == ".md":
        return "\n".join(l for l in data.decode().splitlines() if not l.startswith("_Produced by")).encode()
    if path.suffix == ".json":
        d = json.loads(data)
        d.pop("provenance", None)
        for k in [k for k in d if k.startswith("elapsed")]:
            d.pop(k)
        return json.dumps(d, sort_keys=True).encode()
    return data


def compare(old: Path, new: Path) -> dict:
    same, differ = [], []
    for p in sorted(old.rglob("*")):
        if p.is_dir() or {"drops", "corrupt"} & set(p.relative_to(old).parts):
            continue
        q = new / p.relative_to(old)
        (same if q.exists() and normalized(p) == normalized(q) else differ).append(str(p.relative_to(old)))
    only_new = sorted(str(q.relative_to(new)) for q in new.rglob("*") if q.is_file()
                      and not {"drops", "corrupt"} & set(q.relative_to(new).parts) and not (old / q.relative_to(new)).exists())
    return {"same": same, "differ": differ, "only_new": only_new}


def main(argv=None) -> int:
    from solvers.provenance import markdown_footer

    argv = sys.argv[1:] if argv is None else argv
    old_root, new_root, *names = argv
    command = "python bench/compare_reports.py " + " ".join(shlex.quote(a) for a in argv)
    lines = ["# Regenerated reports, before against after the code change", "",
             "| store | files identical | files differing | only after |", "|---|---:|---|---|"]
    bad = 0
    for name in names:
        r = compare(Path(old_root) / name, Path(new_root) / name)
        bad += len(r["differ"]) + len(r["only_new"])
        lines.append(f"| {name} | {len(r['same'])} | {', '.join(r['differ']) or 'none'} | "
                     f"{', '.join(r['only_new']) or 'none'} |")
        print(f"{name}: {len(r['same'])} identical, differ: {r['differ']}, only after: {r['only_new']}")
    lines += ["", markdown_footer(command)]
    (RESULTS / "refactor_reports.md").write_text("\n".join(lines) + "\n")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
