"""The report: what a store's drops say, as tables, Markdown, figures and pictures.

    tables.py      Tables III-IV, fits, detector variants, the comparison tables (pure functions of a frame)
    comparison.py  the comparison beyond Table IV: error conventions, lean, fragments, orientation, migration
    claims.py      the paper's h-dependence claims tested on an ensemble (blocks, fits, slopes, spread)
    statistics.py  censored lifetimes, Kaplan-Meier, log-rank tests, replica pooling: the shared statistics
    cells.py       one setting's ensemble against a reference (the statistical work-precision study)
    markdown.py    the one Markdown table writer, the summary block, the README splice, the h/D label
    figures.py     the report's figures
    pictures.py    drops drawn from their stored positions
    write.py       write_report: all of it into a store's directory
    paper.py       the paper's tables as typed from its source (data/*.csv)
"""
from .beyond import comparison_tables
from .tables import fits, sensitivity, table3, table4, variant_frames
from .write import write_report

__all__ = ["write_report", "table3", "table4", "fits", "sensitivity", "variant_frames", "comparison_tables"]
