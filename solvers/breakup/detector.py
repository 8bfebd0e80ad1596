"""The rule that joins fragments and bending into the break-up event, snapshot by snapshot."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .clusters import SnapshotGeometry
from .parameters import PATH_DT, PRE_ONSET, DetectorParameters


@dataclass
class Snapshot:
    t: float
    n_fragments: int
    body_size: int
    body_x: float
    body_z: float  # body centroid's z: its distance from the wall, in D, where there is a wall
    bend: float


@dataclass
class Outcome:
    broke: bool
    time: float | None = None  # T / tau
    length: float | None = None  # (L - V0 T) / D
    n_fragments: int = 1
    retained: int | None = None  # particles in the drop body at T
    orientation_deg: float | None = None  # angle of the two largest fragments' centre line to the wall
    split_time: float | None = None  # first snapshot of the confirmed split
    confirm_time: float | None = None
    z_at_time: float | None = None  # body centroid's z at T (distance from the wall / D, if there is one)
    fragment_sizes: list | None = None  # particles in each fragment at confirmation, largest first

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def _joined(history: list[Snapshot], last: int, before: int, max_gap: float) -> bool:
    """Whether events at snapshots `last` (earlier) and `before + 1` (later) are one run.

    The gap between them is the snapshots last+1 .. before; it lasts
    t[before] - t[last] (zero when they are adjacent, one interval for a
    one-snapshot gap).
    """
    return history[before].t - history[last].t <= max_gap


class BreakupDetector:
    """Observer for `integrate`: call with (t, y) at each snapshot; True once break-up is confirmed.

    keep_snapshots: also keep the positions (float32) at T - PRE_ONSET, T, the
    split and the confirmation, as `snapshots` {label: (t, positions)}.  Only
    what can still be one of them is held: snapshots since PRE_ONSET before the
    earliest moment that may yet become T.
    """

    SNAPSHOT_LABELS = ("before", "onset", "split", "confirmed")

    def __init__(self, n_particles: int, x0: float, params: DetectorParameters | None = None,
                 keep_snapshots: bool = False):
        self.n = int(n_particles)
        self.x0 = float(x0)
        self.params = params or DetectorParameters()
        self.min_size = self.params.min_size(self.n)
        self.history: list[Snapshot] = []
        self.split_start: int | None = None  # index into history of the split now running
        self.split_onset: int | None = None  # its T candidate: onset_index(split_start), fixed when it starts
        self.last_split: int | None = None  # its latest snapshot with >= 2 fragments
        self.bent_start: int | None = None  # start of the run of bent snapshots now running
        self.last_bent: int | None = None
        self.outcome = Outcome(broke=False)
        # A split counts only after the drop has been seen whole: at small N the initial random cloud
        # itself can fall apart under the link length, which is no break-up (and gave T = 0).
        self.seen_whole = False
        self.first_flat: int | None = None  # first snapshot below BEND
        self.keep_snapshots = bool(keep_snapshots)
        self._held: list[tuple[float, np.ndarray]] = []
        self.snapshots: dict[str, tuple[float, np.ndarray]] = {}

    def _bent(self, i: int) -> bool:
        # Only after a flat snapshot: the drop starts as a random sphere, so an amplitude above BEND
        # from the first snapshot on is sampling noise (small N), not bending.
        return self.first_flat is not None and i > self.first_flat and self.history[i].bend >= self.params.bend

    def __call__(self, t: float, y: np.ndarray, geometry: SnapshotGeometry | None = None) -> bool:
        if self.outcome.broke:
            return True
        pos = y.reshape(self.n, 3)
        geometry = geometry if geometry is not None else SnapshotGeometry(pos)
        snap = Snapshot(t, *geometry.summary(self.params.link, self.min_size))
        self.history.append(snap)
        i = len(self.history) - 1
        gap = self.params.max_gap
        if self.first_flat is None and snap.bend < self.params.bend:
            self.first_flat = i
        if self._bent(i):
            if self.last_bent is None or not _joined(self.history, self.last_bent, i - 1, gap):
                self.bent_start = i
            self.last_bent = i
        if snap.n_fragments < 2:
            self.seen_whole = True
        if snap.n_fragments >= 2 and self.seen_whole:
            if self.last_split is None or not _joined(self.history, self.last_split, i - 1, gap):
                self.split_start = i  # a new split (or the previous one healed for longer than the gap)
                self.split_onset = self.onset_index(i)  # depends only on the snapshots up to the split
            self.last_split = i
        elif snap.n_fragments < 2 and self.split_start is not None and \
                not _joined(self.history, self.last_split, i, gap):
            self.split_start = self.last_split = self.split_onset = None  # healed
        if self.keep_snapshots:
            self._hold(t, pos)
        if self.split_start is not None and snap.n_fragments >= 2 \
                and t - self.history[self.split_start].t >= self.params.confirm_time:
            self._confirm(t, pos, geometry.fragments(self.params.link, self.min_size))
            return True
        return False

    def _hold(self, t, pos):
        self._held.append((t, pos.astype(np.float32)))
        earliest = t
        if self.split_onset is not None:
            earliest = min(earliest, self.history[self.split_onset].t)
        if self.last_bent is not None and _joined(self.history, self.last_bent, len(self.history) - 1,
                                                  self.params.max_gap):
            earliest = min(earliest, self.history[self.bent_start].t)  # a run that may still reach a split
        keep_from = earliest - PRE_ONSET - 1e-9
        k = 0
        while k < len(self._held) - 1 and self._held[k + 1][0] <= keep_from:
            k += 1  # keep the last snapshot at or before keep_from: the nearest to T - PRE_ONSET
        del self._held[:k]

    def onset_index(self, split: int) -> int:
        """Start of the run of bent snapshots reaching the split (gaps up to max_gap); the split if none."""
        ref = split  # the run's earliest member found so far (the split anchors it)
        start = split if self._bent(split) else None
        for j in range(split - 1, -1, -1):
            if not _joined(self.history, j, ref - 1, self.params.max_gap):
                break
            if self._bent(j):
                start = ref = j
        return split if start is None else start

    def _confirm(self, t, pos, frags):
        split = self.split_start
        onset = self.history[self.split_onset]
        a, b = pos[frags[0]].mean(axis=0), pos[frags[1]].mean(axis=0)
        d = b - a
        # horizontal projection of the centre line: 0 deg along the wall (y), 90 deg normal to it (z)
        angle = math.degrees(math.atan2(abs(d[2]), abs(d[1])))
        self.outcome = Outcome(
            broke=True, time=onset.t, length=self.x0 - onset.body_x, n_fragments=len(frags),
            retained=onset.body_size, orientation_deg=angle, split_time=self.history[split].t, confirm_time=t,
            z_at_time=onset.body_z, fragment_sizes=[int(len(f)) for f in frags],
        )
        if self.keep_snapshots:
            times = (onset.t - PRE_ONSET, onset.t, self.history[split].t, t)
            for label, want in zip(self.SNAPSHOT_LABELS, times):
                self.snapshots[label] = min(self._held, key=lambda s: (abs(s[0] - want), s[0]))
            self._held = []

    def path(self, every: float = PATH_DT) -> list[list[float]]:
        """The body centroid's coarse path [[t, z], ...], one point per `every` tau, up to the last snapshot."""
        out, next_t = [], -math.inf
        for s in self.history:
            if s.t >= next_t - 1e-9:
                out.append([s.t, s.body_z])
                next_t = s.t + every
        return out


