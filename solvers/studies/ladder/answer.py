"""The ladder's answer in one sentence, with how sure it is and what would decide the rest: the README's line
(docs_pages.study_answers) and the top of the study's page, from the same table (decided once, here)."""
from __future__ import annotations

import pandas as pd

from ...report.equivalence import what_would_decide

EQUIVALENT = "equivalent"  # a verdict's first words (report.verdict)
NOT_SHOWN = "not shown equivalent"
NOT_JUDGED = "not judged: cell still filling"


def answer(table: pd.DataFrame, seeds: int) -> str:
    """table: cells.csv as the report computes it, one row per (rung, h/D)."""
    ok = table[table["verdict"].astype(str).str.startswith(EQUIVALENT)]
    text = (f"{len(ok)} of {len(table)} (rung, h/D) cells below full images equivalent within the margins "
            "(`cells.csv`)" + (": " + ", ".join(f"{r['rung']} at h/D {r['h_over_d']:g}" for _, r in ok.iterrows())
                               if len(ok) else ", so every distance keeps Blake's images") + ".")
    open_rows = table[table["verdict"].astype(str).str.startswith(NOT_SHOWN)]
    if len(open_rows):
        text += (" What would decide each, at its measured shift and spread, both sides extended "
                 "(`equivalence.seeds_to_decide`): " + "; ".join(
                     f"{r['rung']} at h/D {r['h_over_d']:g}: {what_would_decide([r], seeds, {})}"
                     for _, r in open_rows.iterrows()) + ".")
    return text
