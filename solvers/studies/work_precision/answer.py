"""The study's answer in one sentence, with how sure it is and what would decide the rest: the README's line
(docs_pages.study_answers) and the top of the study's page, from the same tables (decided once, here)."""
from __future__ import annotations

import pandas as pd

from ...report.equivalence import what_would_decide
from .cells import FAST_CELL, PAPER_CELL, PAPER_PRESET_CELL, REFERENCE, STUDY_SEEDS

SAME, DIFFERENT = "not distinguished", "distinguishable"  # the family of tests: a statement about power
EQUIVALENT, NOT_SHOWN = "equivalent", "not shown equivalent"  # TOST against the declared margins
NOT_JUDGED = "not judged: "  # the verdict column's prefix for a cell that has none yet


def answer(ver: pd.DataFrame, table: pd.DataFrame, by_cell: pd.DataFrame, seeds: int = STUDY_SEEDS) -> str:
    """ver: verdicts.csv, table: cells.csv, by_cell: cell_verdicts.csv (as the report computes them)."""
    nfev = table.groupby("cell")["nfev_median"].mean()
    paper = nfev.get(PAPER_CELL)
    per = "; ".join(f"{r['method']}: {r['cheapest_equivalent']}" + (
        f" ({nfev[r['cheapest_equivalent']] / paper:.2f} of the paper setting's median evaluations)"
        if r["cheapest_equivalent"] in nfev and paper else "") for _, r in ver.iterrows())
    text = (f"the cheapest cell per method equivalent to the reference within the declared margins "
            f"(`verdicts.csv`): {per}.")
    by_cell = by_cell.set_index("cell")
    presets = []
    for preset, cell in (("paper", PAPER_PRESET_CELL), ("fast", FAST_CELL)):
        if cell in by_cell.index:
            v = by_cell.loc[cell]
            presets.append(f"`{preset}` runs `{cell}`: {v['verdict']} from the reference and {v['equivalence']} "
                           f"within the margins (closest test {v['closest_test']}, family-adjusted p "
                           f"{v['family_adjusted_p']:.2g})")
    if presets:
        text += "\n  The presets' settings, by the same verdicts (`cell_verdicts.csv`): " + "; ".join(presets) + "."
    ref = table[table["cell"] == REFERENCE].set_index("h_over_d")["cpu_seconds_mean_any_cpu"].to_dict()
    open_cells = [c for c, v in by_cell.iterrows()
                  if v["verdict"] == SAME and v["equivalence"] != EQUIVALENT]
    if open_cells:
        text += ("\n  Not distinguished but not shown equivalent, and what would decide each at its measured shift "
                 "and spread, both sides extended (`equivalence.seeds_to_decide`): " + "; ".join(
                     f"`{c}`: {what_would_decide([r for _, r in table[table['cell'] == c].iterrows()], seeds, ref)}"
                     for c in open_cells) + ".")
    return text
