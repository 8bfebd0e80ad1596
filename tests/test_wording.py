"""Every verdict word stands beside the statistic that supports it (issue 31).

A unit of text (a table row, a bullet, a paragraph) of the README or of a generated results page that says
a result is equivalent, holds, agrees or reproduces must carry a number or name where the number is (a
backticked file or column, or in a page template the field that will hold it).  Headings, quoted section titles and linked page names are names, not verdicts;
fenced code is not prose.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
VERDICT = re.compile(r"\b(equivalent|holds|agrees?|reproduces?|indistinguishable)\b", re.I)
SUPPORT = re.compile(r"\d|`[^`]+`|\{\{")  # in a page template a field is where the number will be
QUOTED = re.compile(r'"[^"]*"|“[^”]*”|\[[^\]]*\]\([^)]*\)')  # quoted titles and linked page names
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "results" / "README.md",
         *sorted((ROOT / "results").glob("*/README.md")),
         *sorted((ROOT / "results").glob("*/summary.md")),
         *sorted((ROOT / "solvers").glob("**/page.md"))]  # the page templates, before they are rendered


def units(text: str):
    text = re.sub(r"<!--.*?-->", "", text, flags=re.S)
    text = re.sub(r"```.*?```", "", text, flags=re.S)  # code and --help output are not prose
    text = re.sub(r"\{%.*?%\}|\{#.*?#\}", "", text, flags=re.S)  # nor a template's statements and comments
    for para in re.split(r"\n\s*\n", text):
        if para.lstrip().startswith("|"):
            yield from para.split("\n")
        else:
            yield from re.split(r"\n(?=\s*[-*] )", para)


def unsupported(text: str) -> list[str]:
    out = []
    for u in units(text):
        if u.lstrip().startswith("#"):
            continue
        bare = QUOTED.sub("", u)
        if VERDICT.search(bare) and not SUPPORT.search(bare):
            out.append(" ".join(u.split())[:200])
    return out


@pytest.mark.parametrize("page", [p for p in PAGES if p.exists()], ids=lambda p: str(p.relative_to(ROOT)))
def test_every_verdict_word_has_its_statistic(page):
    assert unsupported(page.read_text()) == []


def test_the_check_can_fail():
    assert unsupported("- The rung holds at every distance.") == ["- The rung holds at every distance."]
    assert unsupported("- The rung holds (p 0.3, `cells.csv`).") == []
    assert unsupported('## Which setting reproduces the statistics\n\nSee "which setting reproduces".') == []
    assert unsupported('- {% if x == "equivalent" %}It holds.{% endif %}') == ["- It holds."]
    assert unsupported("- It holds (p {{ p }}).") == []
