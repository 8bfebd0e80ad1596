"""The model ladder's rule: which wall rung a scene at h/D needs (the `auto` model).

ENOUGH_FROM[rung] is the smallest h/D at which the rung's statistics were shown equivalent to full images
within the declared margins (studies/ladder/report.py, results/model_ladder/); a rung with no entry is never
chosen.  The entries are written from that verdict, never before it, and a test checks them against the
committed verdict table.
"""
from __future__ import annotations

import math

from .mobility import WALL_MODELS

ENOUGH_FROM: dict[str, float] = {}


def auto_model(h_over_d: float) -> str:
    """The cheapest rung enough at h/D; full images where no verdict allows less (and wherever h/D is inf,
    where every rung is the same sum)."""
    if not math.isfinite(h_over_d):
        return "blake"
    for rung in WALL_MODELS:
        if rung in ENOUGH_FROM and h_over_d >= ENOUGH_FROM[rung]:
            return rung
    return "blake"
