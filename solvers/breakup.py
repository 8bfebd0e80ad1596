"""Break-up detection on position snapshots: an explicit algorithm for the paper's event.

The paper (Sec. III B) timed destabilization by eye: "the torus became thinner
in the central part than at the outer ones.  Then, it began to bend, with the
thinner central part above the thicker outer ones, and this moment was called
the destabilization time."  This module turns that into two measured things
per snapshot, and a rule joining them.

1. Fragments.  Particles are linked when closer than LINK x d_nn, where d_nn is
   the median nearest-neighbour distance in that snapshot (a uniform random
   cloud has d_nn = 0.55 n^(-1/3); LINK = 2.5 puts the link length at 1.6 times
   the continuum-percolation radius, so an intact drop is one cluster, with
   ~11 neighbours per particle).  A cluster is a *fragment* if it holds at
   least MIN_FRAGMENT x N particles; everything else is tail, never a fragment.
2. Bending.  For the drop body (all fragment particles), azimuth phi_i about
   the axis through its centroid along gravity, and the axial offset
   x_i - <x>.  The bending amplitude is the largest m = 2 or 3 Fourier mode of
   x(phi), fitted by least squares, in units of the rms axial scatter left
   after the fit (the torus' own axial thickness).  A flat torus or a sphere
   has only the sampling noise, ~2/sqrt(N_body) (about 0.1 at 400 particles);
   a saddle-shaped torus, thin parts lagging above thick ones, has a large
   m = 2 mode: BEND = 0.5 means the bend has reached half the thickness.
3. Rule.  A *split* is two or more fragments.  It is *confirmed* once it has
   lasted CONFIRM_TIME (in tau); a reconnection lasting at most MAX_GAP does
   not interrupt it, a longer one means the split healed and is forgotten.
   Then the destabilization time T is the start of the run of bent snapshots
   (bending amplitude >= BEND) that reaches the split, where again a dip below
   BEND lasting at most MAX_GAP does not cut the run; if no bent snapshot
   reaches the split, T is the time of the split itself.

   Why a gap.  Both measured things flicker on a time scale set by sampling,
   not by the dynamics.  The bending amplitude carries noise ~2/sqrt(N_body);
   particles circulate through the torus at ~0.5 D/tau, so in one snapshot
   interval (2 tau) the sample is largely renewed and the noise is nearly
   independent from snapshot to snapshot: a torus bent 1 sigma above BEND dips
   below it in ~16 % of snapshots, two in a row in ~2.5 %, three in ~0.4 %.
   A bridge of one or two tail particles across a neck (link length ~0.15 D
   at N = 700) lasts as long as they take to cross it at the relative speeds
   of ~0.1 D/tau inside the drop: a few tau.  The shape itself changes over
   tens to hundreds of tau (confirmation alone is 20 tau).  MAX_GAP = 4 tau,
   two snapshot intervals, therefore bridges sampling flicker and no real
   healing.  A gap's duration is the time from the last snapshot before it to
   the last snapshot in it (a one-snapshot gap lasts one interval, 2 tau).
   The rule before this gap (MAX_GAP = 0) runs as the variant "gap_0".

Validity.  A split counts only once the drop has been seen whole, and a
snapshot counts as bent only after one has been seen flat: at small N the
initial random cloud itself can fall apart under the link length, or show
an amplitude above BEND from noise alone; neither is a break-up, and
together they gave T = 0.
The bending criterion means something only where its sampling noise,
~BEND_NOISE_SQRT_N / sqrt(N_body), is at most half of BEND on a body that has
kept half the particles: N >= MIN_VALID_N (288).  Below that, T is
noise-dominated; the command line says so.

Reported at T: T, (L - V0 T)/D (distance travelled by the body's centroid
along gravity, in the moving frame), the body's particle count; at
confirmation: the number of fragments, and the angle of the line between the
two largest fragments' centroids to the wall (0 = along the wall, 90 deg =
normal to it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ._jit import kernel
from .validation import InputError

LINK = 2.5  # link length in units of the snapshot's median nearest-neighbour distance
MIN_FRAGMENT = 0.1  # smallest fragment, as a fraction of N
BEND = 0.5  # bending amplitude (axial mode amplitude / axial thickness) that counts as "bent"
CONFIRM_TIME = 20.0  # tau a split must last to count (the drop moves ~10 D meanwhile)
MAX_GAP = 4.0  # tau: a reconnection or a bending dip this short is sampling flicker (module docstring)
SNAPSHOT_DT = 2.0  # tau between snapshots in the ensemble runs
# Sampling noise of the bending amplitude, times sqrt(N_body), measured on real runs (results/detector_gaps.md:
# ~2.2 on the initial sphere, ~3 over the early run).  The bending criterion means something only where the
# noise is at most half of BEND on a body that has kept about half the particles:
BEND_NOISE_SQRT_N = 3.0
VALID_BODY_FRACTION = 0.5
MIN_VALID_N = int(math.ceil((2 * BEND_NOISE_SQRT_N / BEND) ** 2 / VALID_BODY_FRACTION))  # 288
PRE_ONSET = 100.0  # tau before T of the earliest stored snapshot (pictures: the drop before it bends)
PATH_DT = 10.0  # tau between the points of the body's coarse path z(t) kept in each record


@dataclass(frozen=True)
class DetectorParameters:
    link: float = LINK
    min_fragment: float = MIN_FRAGMENT
    bend: float = BEND
    confirm_time: float = CONFIRM_TIME
    max_gap: float = MAX_GAP

    def __post_init__(self):
        for name in ("link", "min_fragment", "bend", "confirm_time"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a positive finite number, got {v!r}")
        if self.min_fragment >= 0.5:
            raise InputError(f"min_fragment must be < 0.5 (two fragments must fit), got {self.min_fragment!r}")
        g = self.max_gap
        if not (isinstance(g, (int, float)) and math.isfinite(g) and 0 <= g < self.confirm_time):
            raise InputError(f"max_gap must be a finite number in [0, confirm_time), got {g!r}")

    def min_size(self, n_particles: int) -> int:
        """The fewest particles a fragment may have in a drop of n_particles (at least 2)."""
        return max(2, int(math.ceil(self.min_fragment * n_particles)))


@kernel()
def _root(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@kernel()
def component_labels(pairs, labels):
    """Connected components of the graph with edges `pairs` (k, 2) on len(labels) nodes; returns their count.

    Union-find with the smaller index as root, then components numbered in
    order of their smallest member: the numbering SciPy's connected_components
    gives, so fragment order among equal sizes is unchanged.  (It replaced a
    sparse matrix and csgraph, whose set-up cost 0.25 ms per snapshot.)
    """
    n = labels.shape[0]
    parent = np.arange(n)
    for k in range(pairs.shape[0]):
        a = _root(parent, pairs[k, 0])
        b = _root(parent, pairs[k, 1])
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    count = 0
    for i in range(n):
        r = _root(parent, i)
        if r == i:
            labels[i] = count
            count += 1
        else:
            labels[i] = labels[r]
    return count


@kernel(fastmath=False)
def nearest_sq(xs, ys, zs, out):
    """out[k] = squared distance from point k to its nearest other point; xs sorted ascending.

    A sweep along the sorted axis: the scan in each direction stops once the
    axial gap alone exceeds the best distance so far, so the result is exact.
    No fast-math contraction here: the sums of squares round as SciPy's
    kd-tree rounds them, which keeps the link length bit-identical.
    """
    n = xs.shape[0]
    for k in range(n):
        best = np.inf
        for step in (1, -1):
            j = k + step
            while 0 <= j < n:
                dx = xs[j] - xs[k]
                if dx * dx > best:
                    break
                dy = ys[j] - ys[k]
                dz = zs[j] - zs[k]
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < best:
                    best = d2
                j += step
        out[k] = best


# The 13 neighbour cells "after" a cell in (x, y, z) order: each pair of adjacent cells is visited once.
_HALF_SHELL = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                        if (a, b, c) > (0, 0, 0)], dtype=np.int64)
CELL_SLACK = 1e-9  # cells a little wider than the link, so rounding in the cell index never parts a pair


@kernel(fastmath=False)
def close_pairs_grid(xs, ys, zs, order, r2, shell, pairs, d2):
    """Original indices of the pairs closer than sqrt(r2) (d^2 <= r2) into pairs, and each pair's d^2 into d2;
    their count, -1 if pairs is full.

    By cells of the link's width: a particle is compared only with those in its own and the 26 adjacent
    cells, not with the whole slab of the drop within a link along x as the sweep before it did
    (reference/pair_sweep.py, the same pairs with d^2 rounded the same, tests/test_breakup.py).  The order
    of the pairs is the cells'; no caller depends on it (the labels are numbered by smallest member).
    The pairs within a shorter link are exactly those of this list whose d2 is within its r2:
    SnapshotGeometry filters one search at the widest link instead of searching again for each.
    """
    n = xs.shape[0]
    width = math.sqrt(r2) * (1.0 + CELL_SLACK)
    x0, y0, z0 = xs.min(), ys.min(), zs.min()
    ny = int((ys.max() - y0) / width) + 3  # one empty cell each side: a neighbour's key never wraps
    nz = int((zs.max() - z0) / width) + 3
    keys = np.empty(n, dtype=np.int64)
    for k in range(n):
        ix = int((xs[k] - x0) / width) + 1
        iy = int((ys[k] - y0) / width) + 1
        iz = int((zs[k] - z0) / width) + 1
        keys[k] = (ix * ny + iy) * nz + iz
    by_cell = np.argsort(keys, kind="mergesort")
    sorted_keys = keys[by_cell]
    m = 0
    start = 0
    while start < n:
        key = sorted_keys[start]
        stop = start
        while stop < n and sorted_keys[stop] == key:
            stop += 1
        for s in range(-1, shell.shape[0]):
            if s < 0:
                lo, hi = start, stop  # the cell itself: each pair once
            else:
                other = key + (shell[s, 0] * ny + shell[s, 1]) * nz + shell[s, 2]
                lo = np.searchsorted(sorted_keys, other)
                hi = lo
                while hi < n and sorted_keys[hi] == other:
                    hi += 1
                if lo == hi:
                    continue
            for p in range(start, stop):
                a = by_cell[p]
                for q in range(lo if s >= 0 else p + 1, hi):
                    b = by_cell[q]
                    dx = xs[b] - xs[a]
                    dy = ys[b] - ys[a]
                    dz = zs[b] - zs[a]
                    dd = dx * dx + dy * dy + dz * dz
                    if dd <= r2:
                        if m == pairs.shape[0]:
                            return -1
                        pairs[m, 0] = order[a]
                        pairs[m, 1] = order[b]
                        d2[m] = dd
                        m += 1
        start = stop
    return m


class SnapshotGeometry:
    """What the detectors measure on one snapshot, each piece computed once.

    The main detector and its variants (DetectorBank) look at the same
    positions: the sorted coordinates and the nearest-neighbour scale do not
    depend on any parameter, the labels depend only on the link, the fragments
    only on (link, fragment size), and the bending amplitude only on the set of
    particles in the body (before a split every variant usually has the same
    body).  Sharing them is exact: a variant sees the numbers it would have
    computed alone.

    The nearest-neighbour scale comes from a sweep along the gravity axis (the
    drop and its tail are long in x), not a kd-tree: on the snapshots of six
    drops it gave link lengths bit-identical to SciPy's cKDTree in 2-5x less
    time.  The close pairs come from cells of the link's width
    (close_pairs_grid): the same pairs as a sweep, at a third of its cost from
    N = 2800 on, where the slab a sweep scans holds many more particles than a
    link's neighbourhood.
    widest_link: the longest link any detector will ask for; the pairs are then
    found once, at that link, and every shorter link's are a filter of them (the
    same pairs in the same order, so the same labels).
    """

    def __init__(self, pos: np.ndarray, widest_link: float | None = None):
        self.pos = pos
        self.widest_link = widest_link
        self._pairs = None  # (pairs, d2) at widest_link
        self.order = np.argsort(pos[:, 0], kind="stable")
        s = pos[self.order]
        self.xs, self.ys, self.zs = (np.ascontiguousarray(s[:, k]) for k in range(3))
        self._d_nn = None
        self._labels: dict = {}
        self._fragments: dict = {}
        self._summaries: dict = {}
        self._bends: dict = {}

    @property
    def median_nn(self) -> float:
        if self._d_nn is None:
            d2 = np.empty(len(self.pos))
            nearest_sq(self.xs, self.ys, self.zs, d2)
            self._d_nn = float(np.median(np.sqrt(d2)))
        return self._d_nn

    def _close_pairs(self, r2: float) -> tuple[np.ndarray, np.ndarray]:
        capacity = 8 * len(self.pos)
        while True:
            pairs = np.empty((capacity, 2), dtype=np.int64)
            d2 = np.empty(capacity)
            m = close_pairs_grid(self.xs, self.ys, self.zs, self.order, r2, _HALF_SHELL, pairs, d2)
            if m >= 0:
                return pairs[:m], d2[:m]
            capacity *= 4  # a dense cluster: more than 8 links per particle

    def labels(self, link: float) -> tuple[np.ndarray, float]:
        """Single-linkage labels at link x median nearest-neighbour distance, and that length."""
        if link not in self._labels:
            length = link * self.median_nn
            r2 = length * length
            if self.widest_link is not None and link <= self.widest_link:
                if self._pairs is None:
                    wide = self.widest_link * self.median_nn
                    self._pairs = self._close_pairs(wide * wide)
                pairs, d2 = self._pairs
                pairs = pairs if link == self.widest_link else pairs[d2 <= r2]
            else:
                pairs, _ = self._close_pairs(r2)
            labels = np.empty(len(self.pos), dtype=np.int32)
            component_labels(pairs, labels)
            self._labels[link] = (labels, length)
        return self._labels[link]

    def fragments(self, link: float, min_size: int) -> list[np.ndarray]:
        """Index arrays of the clusters with at least min_size particles, largest first."""
        key = (link, min_size)
        if key not in self._fragments:
            labels, _ = self.labels(link)
            counts = np.bincount(labels)
            big = np.flatnonzero(counts >= min_size)
            big = big[np.argsort(-counts[big], kind="stable")]
            self._fragments[key] = [np.flatnonzero(labels == c) for c in big]
        return self._fragments[key]

    def summary(self, link: float, min_size: int) -> tuple[int, int, float, float, float]:
        """(number of fragments, body size, body centroid x and z, bending amplitude) of the drop body."""
        key = (link, min_size)
        if key not in self._summaries:
            frags = self.fragments(link, min_size)
            body_idx = np.concatenate(frags) if frags else np.arange(len(self.pos))
            members = body_idx.tobytes()  # same particles in the same order: the same amplitude
            cx, cy, cz = body_centroid(self.pos, body_idx)
            if members not in self._bends:
                self._bends[members] = _amplitude_of(self.pos, body_idx, cx, cy, cz)
            self._summaries[key] = (len(frags), len(body_idx), cx, cz, self._bends[members])
        return self._summaries[key]


def clusters(pos: np.ndarray, link: float) -> tuple[np.ndarray, float]:
    """Single-linkage labels at LINK x median nearest-neighbour distance; returns (labels, length)."""
    return SnapshotGeometry(pos).labels(link)


def fragments(pos: np.ndarray, link: float, min_size: int) -> list[np.ndarray]:
    """Index arrays of the clusters with at least min_size particles, largest first."""
    return SnapshotGeometry(pos).fragments(link, min_size)


BEND_MIN_PARTICLES = 8  # fewer than the fit's seven terms plus one: no residual to measure the thickness by
# Smallest pivot of the Cholesky factor, relative to sqrt(n), that the normal equations may use.  The fit's
# basis is orthogonal over a uniform azimuth (G = n/2 I but for G[0,0] = n), so a real body's pivots are
# ~0.7 sqrt(n); a pivot 100 times smaller means azimuths so bunched that the normal equations' squared
# condition number would cost digits (a rank-3 set of azimuths, seen from an offset centroid, lost eight).
# Then the rank-revealing SVD answers instead.
BEND_MIN_PIVOT = 1e-2


@kernel(fastmath=False)
def _fourier_basis(ry, rz):
    """(1, cos phi, sin phi, cos 2phi, sin 2phi, cos 3phi, sin 3phi), phi the azimuth of (ry, rz), by
    recurrence (no trigonometric call); phi = 0 on the axis."""
    r2 = ry * ry + rz * rz
    if r2 > 0.0:
        inv = 1.0 / math.sqrt(r2)
        c1, s1 = ry * inv, rz * inv
    else:
        c1, s1 = 1.0, 0.0
    c2, s2 = c1 * c1 - s1 * s1, 2.0 * s1 * c1
    return (1.0, c1, s1, c2, s2, c2 * c1 - s2 * s1, s2 * c1 + c2 * s1)


@kernel(fastmath=False)
def _bend_fit(pos, idx, cx, cy, cz):
    """The bending amplitude of the body pos[idx] about the centroid (cx, cy, cz); -1 where the normal
    equations are unsafe (BEND_MIN_PIVOT).

    One pass builds the 7 x 7 normal equations of the Fourier fit of the axial offset x - cx on the
    azimuth about the axis; a Cholesky solve gives the coefficients; a second pass the residual, the
    torus' axial thickness.  The basis is a tuple, not an array, so that it stays in registers.
    """
    n = idx.shape[0]
    g = np.zeros((7, 7))
    b = np.zeros(7)
    for k in range(n):
        i = idx[k]
        row = _fourier_basis(pos[i, 1] - cy, pos[i, 2] - cz)
        x = pos[i, 0] - cx
        for p in range(7):
            b[p] += row[p] * x
            for q in range(p + 1):
                g[p, q] += row[p] * row[q]
    scale = math.sqrt(n)
    for p in range(7):  # Cholesky in place, lower triangle
        for q in range(p):
            acc = g[p, q]
            for r in range(q):
                acc -= g[p, r] * g[q, r]
            g[p, q] = acc / g[q, q]
        acc = g[p, p]
        for r in range(p):
            acc -= g[p, r] * g[p, r]
        if not acc > (BEND_MIN_PIVOT * scale) ** 2:
            return -1.0
        g[p, p] = math.sqrt(acc)
    for p in range(7):  # forward, then back substitution: the coefficients in b
        acc = b[p]
        for r in range(p):
            acc -= g[p, r] * b[r]
        b[p] = acc / g[p, p]
    for p in range(6, -1, -1):
        acc = b[p]
        for r in range(p + 1, 7):
            acc -= g[r, p] * b[r]
        b[p] = acc / g[p, p]
    ss = 0.0
    for k in range(n):
        i = idx[k]
        row = _fourier_basis(pos[i, 1] - cy, pos[i, 2] - cz)
        fit = 0.0
        for p in range(7):
            fit += row[p] * b[p]
        d = pos[i, 0] - cx - fit
        ss += d * d
    return _mode_amplitude(b, math.sqrt(ss / n))


@kernel(fastmath=False)
def _mode_amplitude(coef, thickness):
    """The larger of the m = 2 and m = 3 mode amplitudes of the fit coef, over the axial thickness."""
    if thickness == 0.0:
        return 0.0
    return max(math.hypot(coef[3], coef[4]), math.hypot(coef[5], coef[6])) / thickness


@kernel(fastmath=False)
def body_centroid(pos, idx):
    """pos[idx].mean(axis=0) to the bit, without the copy: NumPy reduces along the first axis row after
    row, as this does (no fast-math: the order of the sum is the point); the centroid is in every record."""
    sx = sy = sz = 0.0
    for k in range(idx.shape[0]):
        i = idx[k]
        sx += pos[i, 0]
        sy += pos[i, 1]
        sz += pos[i, 2]
    n = idx.shape[0]
    return sx / n, sy / n, sz / n


@kernel(fastmath=False)
def _basis_rows(pos, cy, cz, basis):
    for i in range(pos.shape[0]):
        row = _fourier_basis(pos[i, 1] - cy, pos[i, 2] - cz)
        for p in range(7):
            basis[i, p] = row[p]


def _bend_by_svd(body: np.ndarray, c: np.ndarray) -> float:
    """The same fit by the rank-revealing SVD, for azimuths too bunched for the normal equations."""
    basis = np.empty((len(body), 7))
    _basis_rows(body, float(c[1]), float(c[2]), basis)
    x = body[:, 0] - c[0]
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return _mode_amplitude(coef, float(np.sqrt(np.mean((x - basis @ coef) ** 2))))


def _amplitude_of(pos: np.ndarray, idx: np.ndarray, cx: float, cy: float, cz: float) -> float:
    """The bending amplitude of the body pos[idx] with centroid (cx, cy, cz)."""
    if len(idx) < BEND_MIN_PARTICLES:
        return 0.0
    amplitude = _bend_fit(pos, idx, cx, cy, cz)
    return _bend_by_svd(pos[idx], np.array([cx, cy, cz])) if amplitude < 0.0 else amplitude


def bending_amplitude(body: np.ndarray, centroid: np.ndarray | None = None) -> float:
    """Largest m = 2, 3 Fourier mode of the axial offset x(phi), over the residual axial scatter.

    A compiled least-squares fit by the normal equations.  It agrees with NumPy's SVD least squares on the
    trigonometric basis (reference/bending.py, the implementation before it) to rounding
    (tests/test_breakup.py); the SVD answers where the azimuths are too bunched for the normal equations.
    `centroid`: the body's, where the caller has it.
    """
    body = np.ascontiguousarray(body, dtype=np.float64)
    idx = np.arange(len(body))
    cx, cy, cz = body_centroid(body, idx) if centroid is None else (float(c) for c in centroid)
    return _amplitude_of(body, idx, cx, cy, cz)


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
        self.widest_link = max(d.params.link for d in (self.main, *self.variants.values()))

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
        geometry = SnapshotGeometry(y.reshape(self.main.n, 3), self.widest_link)
        main_done = self.main(t, y, geometry)
        all_done = all([d(t, y, geometry) for d in self.variants.values()])
        if not main_done:
            return False
        return all_done or t >= self.main.outcome.confirm_time + VARIANT_MARGIN

    def variant_outcomes(self) -> dict:
        return {name: d.outcome for name, d in self.variants.items()}
