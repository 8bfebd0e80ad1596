"""The registry of studies: the name the command line gives each (`study NAME ACTION`) and its Study."""
from __future__ import annotations

from .finite_size import STUDY as FINITE_SIZE
from .ladder import STUDY as LADDER
from .large_n import STUDY as LARGE_N
from .work_precision import STUDY as WORK_PRECISION

STUDIES = {s.name: s for s in (WORK_PRECISION, LADDER, FINITE_SIZE, LARGE_N)}
