"""The README a newcomer reads in five minutes, and the documentation site built from docs/ (issue 44)."""
from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README_MAX_LINES = 150


def test_the_readme_stays_short_and_links_only_pages_that_exist():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= README_MAX_LINES
    targets = re.findall(r"\]\(([^)#]+)\)", readme)
    assert targets and all((ROOT / t).exists() for t in targets), [t for t in targets if not (ROOT / t).exists()]


def test_every_page_is_in_the_site_navigation_and_every_entry_is_a_page():
    nav = set(re.findall(r":\s*([\w./-]+\.md)\s*$", (ROOT / "mkdocs.yml").read_text(), flags=re.M))
    pages = {p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md")}
    assert nav == pages, (sorted(nav - pages), sorted(pages - nav))


def test_every_generated_block_lives_in_the_page_its_command_names():
    """A begin marker says which command writes it into which file (--readme FILE): the file it stands in."""
    for page in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]:
        for command_file in re.findall(r"<!-- [\w-]+:begin .*?--readme ([\w./-]+)\) -->", page.read_text()):
            assert (ROOT / command_file).resolve() == page.resolve(), (page, command_file)


@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("material") is None,
                    reason="the [docs] extra (mkdocs, mkdocs-material) is not installed")
def test_the_site_builds_strictly(tmp_path):
    """mkdocs build --strict: a broken link, a missing page or a bad nav entry fails it."""
    out = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert out.returncode == 0, out.stderr[-3000:]
    assert (tmp_path / "site" / "finite_size" / "index.html").exists()


def test_the_generated_pages_are_current():
    """docs/cli_reference.md, docs/results.md and the README's study answers are what `python -m solvers docs`
    writes now."""
    from solvers.__main__ import build_parser
    from solvers.docs_pages import ANSWER_MARKERS, cli_reference, results_index, study_answers
    from solvers.plugins import builtins_only

    with builtins_only():  # as `python -m solvers docs` builds it: the same page whatever plugins are installed
        parser = build_parser()
    assert (ROOT / "docs" / "cli_reference.md").read_text() == cli_reference(parser), \
        "docs/cli_reference.md is stale: run python -m solvers docs"
    assert (ROOT / "docs" / "results.md").read_text() == results_index(), \
        "docs/results.md is stale: run python -m solvers docs"
    readme = (ROOT / "README.md").read_text()
    begin, end = ANSWER_MARKERS
    assert readme.split(begin, 1)[1].split(end, 1)[0].strip() == study_answers(), \
        "the README's study answers are stale: run python -m solvers docs"


@pytest.mark.slow  # each page runs its study's report over the committed stores (about 10 s for the ladder)
def test_every_templated_study_page_is_what_its_report_renders_now():
    """A study page rendered from its template carries every number from the study's tables: the committed
    page must be what the report computes from the committed stores now, so no page is stale."""
    from solvers.docs_pages import study_pages

    pages = study_pages()
    assert pages, "no study has a page template"
    for path, text in pages.items():
        assert path.read_text() == text, f"{path.relative_to(ROOT)} is stale: run python -m solvers docs"


def test_a_page_template_fails_on_a_field_its_report_did_not_supply(tmp_path):
    """StrictUndefined: a missing field stops the render instead of printing nothing into a published page."""
    import jinja2

    from solvers.report.templates import render

    with pytest.raises(jinja2.UndefinedError):
        render("solvers.studies.ladder", block="", begin="", end="")


def test_a_study_page_is_written_only_over_that_studys_own_page(tmp_path):
    from solvers.report.templates import write_page
    from solvers.validation import InputError

    other = tmp_path / "other.md"
    other.write_text("# someone else's page\n")
    with pytest.raises(InputError, match="not this study's page"):
        write_page(other, "new text", "<!-- a:begin -->", "<!-- a:end -->")
    assert other.read_text() == "# someone else's page\n"
    mine = tmp_path / "mine.md"
    mine.write_text("x <!-- a:begin -->old<!-- a:end --> y")
    write_page(mine, "new text", "<!-- a:begin -->", "<!-- a:end -->")
    assert mine.read_text() == "new text"


def test_every_nested_list_on_the_site_nests_as_written():
    """Python-Markdown nests a list at four spaces, not two, and a nested list after a blank line swallows the
    next top-level item (both seen in the site's screenshots): the pages and their templates avoid both."""
    pages = sorted((ROOT / "docs").glob("*.md")) + sorted((ROOT / "solvers").glob("**/page.md"))
    bad = []
    for page in pages:
        lines = page.read_text().split("\n")
        for i, line in enumerate(lines):
            if re.match(r"^ {2}[-*] ", line):
                bad.append(f"{page.relative_to(ROOT)}:{i + 1}: nested at two spaces")
            if re.match(r"^ {4,}[-*] ", line) and i and not lines[i - 1].strip():
                bad.append(f"{page.relative_to(ROOT)}:{i + 1}: nested list after a blank line")
    assert bad == []


def test_each_page_opens_with_the_answer_the_readme_gives_for_it():
    """One sentence per study, decided once (each study's answer()): the README's line and the top of its
    page are the same words."""
    from solvers.docs_pages import ANSWER_MARKERS

    begin, end = ANSWER_MARKERS
    block = (ROOT / "README.md").read_text().split(begin, 1)[1].split(end, 1)[0]
    lines = re.findall(r"^- \[[^\]]+\]\((docs/\w+\.md)\): (.*)$", block, flags=re.M)
    assert len(lines) >= 5
    for page, said in lines:
        top = re.search(r"^\*\*Answer:\*\* (.*)$", (ROOT / page).read_text(), flags=re.M)
        assert top is not None, f"{page} does not open with its answer"
        assert top.group(1).startswith(said), f"{page}'s answer is not the README's"
