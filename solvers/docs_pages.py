"""The documentation's generated pages (issue 44): the command line from the parser itself, the results index
from each store's own files, and the README's one answer line per study from the tables its report committed.  `python -m solvers docs` writes them into docs/; a test holds the committed pages
to what these functions give now, so neither goes stale."""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from .ensemble import compact
from .ensemble.store import VIEW, is_store
from .paths import REPOSITORY as ROOT, committed
from .report import paper_page
from .report.markdown import markdown_table, update_readme
from .studies.registry import STUDIES
from .studies.finite_size.page import answer as finite_size_answer
from .studies.ladder.answer import answer as ladder_answer
from .studies.ladder.cells import LADDER_SEEDS
from .studies.large_n.page import answer as large_n_answer
from .studies.work_precision.answer import answer as wp_answer

HELP_WIDTH = "100"  # argparse wraps --help to $COLUMNS: one width, so the page is the same on every terminal


def _commands(parser: argparse.ArgumentParser, prefix: str):
    """(command line, parser) for the parser and each sub-command below it, depth first."""
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _commands(sub, f"{prefix} {name}")


def cli_reference(parser: argparse.ArgumentParser) -> str:
    """Every command's --help, as the parser prints it."""
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = HELP_WIDTH
    try:
        parts = ["# Command-line reference", "",
                 "Generated from the parser (`python -m solvers docs`); the prose guide is [the command line](cli.md).",
                 ""]
        for line, sub in _commands(parser, "python -m solvers"):
            parts += [f"## `{line}`", "", "```", sub.format_help().rstrip(), "```", ""]
        return "\n".join(parts)
    finally:
        if old is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old


def _held(store: Path) -> set[str]:
    """The keys of the drops a store holds, from its files alone (no record parsed)."""
    keys = {p.stem for p in (store / "drops").glob("*.json")} if (store / "drops").is_dir() else set()
    if (store / compact.RECORDS).is_file():
        import pyarrow.parquet as pq  # a base dependency; the one column read

        keys |= set(pq.read_table(store / compact.RECORDS, columns=["key"]).column("key").to_pylist())
    return keys


def _made_by(store: Path) -> str:
    """The command its report records (report.json's provenance), or the study command of its cell."""
    report = store / "report.json"
    if report.is_file():
        return json.loads(report.read_text()).get("provenance", {}).get("command", "")
    return ""


def results_index(results: Path = ROOT / "results") -> str:
    """One row per store under results/: what it holds, whether it is complete, and the command that made it."""
    cells = {committed(cell.path(study.root)).resolve(): (name, cell)
             for name, study in STUDIES.items() for cell in study.cells}
    rows = []
    for store in sorted(p for p in results.rglob("*") if p.is_dir() and is_store(p)):
        rel = store.relative_to(ROOT).as_posix()
        row = {"store": f"`{rel}`", "study": "", "cell": "", "drops": "", "planned": "", "complete": "",
               "made by": ""}
        if (store / VIEW).is_file():
            view = json.loads((store / VIEW).read_text())
            row.update(drops="a view", **{"made by": f"seeds {view['seeds'][0]}-{view['seeds'][1]} of "
                                                    f"`{view['source']}`"})
            rows.append(row)
            continue
        held = _held(store)
        row["drops"] = len(held)
        found = cells.get((ROOT / rel).resolve())
        if found:
            name, cell = found
            planned = {s.key for s in cell.own_specs()}
            made = _made_by(store) if cell.store else f"python -m solvers study {name} run"  # an input store: its own
            row.update(study=name, cell=cell.name, planned=len(planned),
                       complete="yes" if planned <= held else f"{len(planned & held)} of {len(planned)}",
                       **{"made by": f"`{made}`" if made else ""})
        else:
            made = _made_by(store)
            row["made by"] = f"`{made}`" if made else ""
        rows.append(row)
    import pandas as pd  # deferred: the page is written rarely, and the package's import stays light

    return "\n".join(["# The results index", "",
                      "Every store under `results/`, generated from its own files (`python -m solvers docs`): the drops "
                      "it holds; for a study's cell the drops its plan asks and whether it holds them all; the "
                      "command whose report its `report.json` records (a store's report command names the store it "
                      "read, not the run that filled it: the run's settings are in each record).", "",
                      markdown_table(pd.DataFrame(rows)).rstrip("\n"), ""])


ANSWER_MARKERS = ("<!-- studies:begin (written by python -m solvers docs) -->", "<!-- studies:end -->")


def study_answers(results: Path = ROOT / "results") -> str:
    """One line per study, its answer read from the tables its report committed, in the words of the study's
    own answer() (the same sentence tops its page): nothing typed here."""
    import pandas as pd  # deferred, as in results_index

    wp = results / "statistics"
    lad = pd.read_csv(results / "model_ladder" / "cells.csv")
    lines = [
        f"- [The paper comparison](docs/paper.md): {paper_page.reference_answer(results.parent)}",
        "- [Which setting reproduces the statistics](docs/work_precision.md): " + wp_answer(
            pd.read_csv(wp / "verdicts.csv"), pd.read_csv(wp / "cells.csv"), pd.read_csv(wp / "cell_verdicts.csv")),
        f"- [Which model a scene needs](docs/model_ladder.md): {ladder_answer(lad, LADDER_SEEDS)}",
        "- [Toward the experiments' particle count](docs/large_n.md): "
        + large_n_answer(pd.read_csv(results / "large_n" / "meets_experiments.csv")),
        "- [Finite size](docs/finite_size.md): "
        + finite_size_answer(pd.read_csv(results / "finite_size" / "balanced_effects.csv")),
    ]
    return "\n".join(lines)


def study_pages() -> dict[Path, str]:
    """Each study page, and the paper comparison, rendered whole from its template and its committed stores
    (reading only)."""
    pages = {ROOT / study.page_file: study.page() for study in STUDIES.values() if study.page_file}
    pages[ROOT / paper_page.PAGE_FILE] = paper_page.page(ROOT)
    return pages


def write_pages(parser: argparse.ArgumentParser, out: Path = ROOT / "docs") -> list[Path]:
    pages = {"cli_reference.md": cli_reference(parser), "results.md": results_index()}
    for name, text in pages.items():
        (Path(out) / name).write_text(text)
    update_readme(ROOT / "README.md", study_answers(), *ANSWER_MARKERS)
    studied = study_pages()
    for path, text in studied.items():
        path.write_text(text)
    return [Path(out) / n for n in pages] + [ROOT / "README.md", *studied]
