"""The paper's tables and fits (Mylyk et al.), as typed from its LaTeX source into data/*.csv.

Table I: experiment counts; II: experimental L and T; III: simulation counts;
IV: simulation (L - V0 T)/D and T/tau with their errors.  Columns: see the CSV headers.
"""
from __future__ import annotations

from importlib import resources

import pandas as pd

_FILES = {
    "I": "table1_experiment_counts.csv",
    "II": "table2_experiment_lengths_times.csv",
    "III": "table3_simulation_counts.csv",
    "IV": "table4_simulation_lengths_times.csv",
    "fits": "fits.csv",
}


def table(name: str) -> pd.DataFrame:
    """One of 'I', 'II', 'III', 'IV', 'fits' as a DataFrame."""
    if name not in _FILES:
        raise ValueError(f"table must be one of {sorted(_FILES)}, got {name!r}")
    with resources.files("solvers.report").joinpath("data", _FILES[name]).open() as fh:
        return pd.read_csv(fh)
