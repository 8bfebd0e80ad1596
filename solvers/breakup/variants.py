"""The one-parameter detector variants, run beside the main detector on the same snapshots."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .clusters import SnapshotGeometry
from .detector import BreakupDetector
from .parameters import PATH_DT, DetectorParameters


VARIANT_MARGIN = 60.0  # tau the run goes on after the main detector's confirmation, for the variants

# One parameter moved at a time from the main detector's, by about x1.4 (bend), x1.2 (link) or x2 (the
# others), each way; gap_0 is the rule without the gap (reconnections and bending dips of one snapshot count).
VARIANTS = {
    "gap_0": {"max_gap": 0.0},
    "gap_2": {"max_gap": 2.0},
    "gap_8": {"max_gap": 8.0},
    "link_2.0": {"link": 2.0},
    "link_3.0": {"link": 3.0},
    "min_fragment_0.05": {"min_fragment": 0.05},
    "min_fragment_0.2": {"min_fragment": 0.2},
    "bend_0.35": {"bend": 0.35},
    "bend_0.7": {"bend": 0.7},
    "confirm_10": {"confirm_time": 10.0},
    "confirm_40": {"confirm_time": 40.0},
}


def variant_parameters(name: str, base: DetectorParameters | None = None) -> DetectorParameters:
    """The variant `name`: the main detector's parameters `base` with its one parameter moved."""
    return replace(base or DetectorParameters(), **VARIANTS[name])


class DetectorBank:
    """The main detector plus one-parameter variants on the same snapshots (for sensitivity).

    The detectors share one SnapshotGeometry per snapshot, so a clustering,
    a fragment list or a bending amplitude is computed once for all who need
    it.  The run stops once the main detector has confirmed and every variant
    has too, or VARIANT_MARGIN tau later: a variant still unconfirmed then is
    recorded as censored (broke = False, confirm beyond the margin).
    """

    def __init__(self, n_particles: int, x0: float, params: DetectorParameters | None = None,
                 variants: dict | None = None, keep_snapshots: bool = False):
        self.main = BreakupDetector(n_particles, x0, params, keep_snapshots=keep_snapshots)
        self.variants = {name: BreakupDetector(n_particles, x0, replace(self.main.params, **change))
                         for name, change in (variants or VARIANTS).items()}
        self.links = tuple(sorted({d.params.link for d in (self.main, *self.variants.values())}))
        self.widest_link = self.links[-1]

    @property
    def outcome(self):
        return self.main.outcome

    @property
    def snapshots(self):
        return self.main.snapshots

    def path(self, every: float = PATH_DT):
        return self.main.path(every)

    @property
    def history(self):
        return self.main.history

    def __call__(self, t: float, y: np.ndarray) -> bool:
        geometry = SnapshotGeometry(y.reshape(self.main.n, 3), self.links)
        main_done = self.main(t, y, geometry)
        all_done = all([d(t, y, geometry) for d in self.variants.values()])
        if not main_done:
            return False
        return all_done or t >= self.main.outcome.confirm_time + VARIANT_MARGIN

    def variant_outcomes(self) -> dict:
        return {name: d.outcome for name, d in self.variants.items()}
