"""A documentation page rendered whole from its template and its own tables (issue 44): each study's, and
the paper comparison (report/page.md, filled by report/paper_page.py).  Here, below the studies, so that the
report and every study render with one renderer.

Each study package that has a page keeps it as `page.md` beside its report: Markdown with Jinja2 fields.
Every number the prose quotes is a field filled from the tables the report computed in the same call, and
every verdict or direction word is chosen in the template by the rule those tables already carry (a
`verdict` column, an interval that excludes zero), never typed.  The generated block sits inside the page
between its markers, so the page and the block can never disagree.

Jinja2 because it is the template engine MkDocs itself is built on (already installed with the [docs]
extra) and a well-kept library: loops and conditions in the template keep the choice of words beside the
sentence that uses them.  StrictUndefined: a field the report did not supply fails the render instead of
printing an empty string into a published page.
"""
from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

from ..validation import InputError


def _num(v, fmt: str = ".3g") -> str:
    """A number as the pages print it; a missing value is said, not hidden."""
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "n/a"
    return "n/a" if not math.isfinite(v) else format(v, fmt)


def _pct(v, fmt: str = "+.1f") -> str:
    """A fraction as a signed percentage (0.031 -> +3.1)."""
    try:
        return _num(100 * float(v), fmt)
    except (TypeError, ValueError):
        return "n/a"


def _join(items, last: str = "and") -> str:
    """a, b and c."""
    items = [str(i) for i in items]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + f" {last} " + items[-1]


def render(package: str, **context) -> str:
    """The page of the study in `package` (its page.md), with the context's fields filled in."""
    import jinja2  # deferred: only a report renders a page

    source = resources.files(package).joinpath("page.md").read_text()
    env = jinja2.Environment(undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                             trim_blocks=True, lstrip_blocks=False, autoescape=False)
    env.filters.update(num=_num, pct=_pct, join_words=_join)
    return env.from_string(source).render(**context)


def write_page(path: Path, text: str, begin: str, end: str) -> None:
    """Write the rendered page over `path`, which must already be this study's page (it carries the study's
    markers): --readme never overwrites some other file whole."""
    path = Path(path)
    old = path.read_text()
    if begin not in old or end not in old:
        raise InputError(f"{path} has no generated block ({begin} ... {end}): it is not this study's page")
    path.write_text(text)
