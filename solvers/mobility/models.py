"""Models as values.  The point-force model, with its wall rungs, cheapest first (the model ladder):

- "none":  free-space Oseen pairs only; the wall is still there (a particle reaching it ends the run) but
           its images are not summed;
- "drift": free-space pairs plus the image field of the whole cloud, linearised once per evaluation at the
           body centre (a uniform velocity and its gradient), O(N) beside the O(N^2) pairs;
- "blake": every pair's image (Blake 1971), the paper's model.

Where there is no wall every rung is the same sum, so a free-space scene always records "blake" (the
default): stores never hold one drop under two names.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..validation import InputError

WALL_MODELS = ("none", "drift", "blake")  # cheapest first
DEFAULT_WALL_MODEL = "blake"  # the paper's; `auto` becomes the default only where the verdict supports it


def check_wall_model(name: str) -> str:
    if name not in WALL_MODELS:
        raise InputError(f"model must be one of {', '.join(WALL_MODELS)}; got {name!r}")
    return name


@dataclass(frozen=True)
class PointForces:
    """N identical point forces along -x (the paper's model); `images`: the wall rung, one of WALL_MODELS."""

    images: str = DEFAULT_WALL_MODEL

    def __post_init__(self):
        check_wall_model(self.images)


POINT_FORCES = PointForces()
