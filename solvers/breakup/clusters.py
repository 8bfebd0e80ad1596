"""Fragments: the close pairs of a snapshot from a cell grid, their connected components, the nearest-neighbour scale."""
from __future__ import annotations

import math

import numpy as np

from .._jit import kernel
from .bending import _amplitude_of, body_centroid


@kernel()
def _root(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@kernel(inline="always")
def _union(parent, i, j):
    """Join i's and j's trees, the smaller root the root: so a root is its component's smallest member."""
    a = _root(parent, i)
    b = _root(parent, j)
    if a < b:
        parent[b] = a
    elif b < a:
        parent[a] = b


@kernel(inline="always")
def _number(parent, labels):
    """Each node's component, numbered in order of the components' smallest members; returns the count."""
    count = 0
    for i in range(labels.shape[0]):
        r = _root(parent, i)
        if r == i:
            labels[i] = count
            count += 1
        else:
            labels[i] = labels[r]
    return count


@kernel()
def component_labels(pairs, labels):
    """Connected components of the graph with edges `pairs` (k, 2) on len(labels) nodes; returns their count.

    Union-find with the smaller index as root, then components numbered in
    order of their smallest member: the numbering SciPy's connected_components
    gives, so fragment order among equal sizes is unchanged.  (It replaced a
    sparse matrix and csgraph, whose set-up cost 0.25 ms per snapshot.)
    """
    parent = np.arange(labels.shape[0])
    for k in range(pairs.shape[0]):
        _union(parent, pairs[k, 0], pairs[k, 1])
    return _number(parent, labels)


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


CELL_SLACK = 1e-9  # cells a little wider than the link, so rounding in the cell index never parts a pair


@kernel(fastmath=False)
def nearest_median(xs, ys, zs, work):
    """The median over the points of the distance to each one's nearest other point (nearest_sq), as
    np.median(np.sqrt(d2)) gives it: the middle value, or for an even count the mean of the two middle
    values, (a + b) / 2, which is what np.median's mean of two rounds to; NaN if any distance is NaN.
    One compiled call instead of four numpy ones (issue 42: bench/test_profile.py measures the detector)."""
    nearest_sq(xs, ys, zs, work)
    n = work.shape[0]
    for k in range(n):
        work[k] = math.sqrt(work[k])
    work.sort()
    if np.isnan(work[n - 1]):
        return np.nan
    if n % 2 == 1:
        return work[n // 2]
    return (work[n // 2 - 1] + work[n // 2]) / 2.0


@kernel(fastmath=False)
def close_pairs_grid(xs, ys, zs, order, r2, pairs, d2):
    """Original indices of the pairs closer than sqrt(r2) (d^2 <= r2) into pairs, and each pair's d^2 into d2;
    their count, -1 if pairs is full.

    By cells of the link's width: a particle is compared only with those in its own and the 26 adjacent
    cells, not with the whole slab of the drop within a link along x as the sweep before it did
    (reference/pair_sweep.py, the same pairs with d^2 rounded the same, tests/test_breakup.py).  Each pair
    of adjacent cells is visited once, from the lower key: its 13 "later" neighbours, in the key
    (ix * ny + iy) * nz + iz, lie in five runs of consecutive keys (dz = +1; dy = +1 with dz = -1..1; dx = +1
    with dy = -1, 0, 1, each with dz = -1..1), and as the cells go up in key each run's start only moves up,
    so five pointers walk the occupied cells once instead of a binary search per neighbour cell.  The
    coordinates are copied in cell order first, so the inner loop reads them contiguously.  The order of
    the pairs is the cells'; no caller depends on it (the labels are numbered by smallest member).
    The pairs within a shorter link are exactly those of this list whose d2 is within its r2:
    SnapshotGeometry searches once at the widest link and labels every shorter one from that list
    (nested_component_labels) instead of searching again for each.
    """
    n = xs.shape[0]
    if n == 0:
        return 0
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
    cx = np.empty(n)
    cy = np.empty(n)
    cz = np.empty(n)
    ci = np.empty(n, dtype=np.int64)
    cells = np.empty(n, dtype=np.int64)  # the occupied cells' keys, ascending, and where each starts
    first = np.empty(n + 1, dtype=np.int64)
    u = 0
    for p in range(n):
        b = by_cell[p]
        cx[p] = xs[b]
        cy[p] = ys[b]
        cz[p] = zs[b]
        ci[p] = order[b]
        if p == 0 or keys[b] != cells[u - 1]:
            cells[u] = keys[b]
            first[u] = p
            u += 1
    first[u] = n
    lo_off = np.array([1, nz - 1, (ny - 1) * nz - 1, ny * nz - 1, (ny + 1) * nz - 1], dtype=np.int64)
    span = np.array([0, 2, 2, 2, 2], dtype=np.int64)  # each run: keys lo_off .. lo_off + span
    ptr = np.zeros(5, dtype=np.int64)
    m = 0
    for c in range(u):
        key = cells[c]
        start, stop = first[c], first[c + 1]
        for r in range(-1, 5):
            if r < 0:
                lo, hi = start, stop  # the cell itself: each pair once
            else:
                want = key + lo_off[r]
                j = ptr[r]
                while j < u and cells[j] < want:
                    j += 1
                ptr[r] = j
                e = j
                while e < u and cells[e] <= want + span[r]:
                    e += 1
                if e == j:
                    continue
                lo, hi = first[j], first[e]
            for p in range(start, stop):
                xa, ya, za = cx[p], cy[p], cz[p]
                for q in range(lo if r >= 0 else p + 1, hi):
                    dx = cx[q] - xa
                    dy = cy[q] - ya
                    dz = cz[q] - za
                    dd = dx * dx + dy * dy + dz * dz
                    if dd <= r2:
                        if m == pairs.shape[0]:
                            return -1
                        pairs[m, 0] = ci[p]
                        pairs[m, 1] = ci[q]
                        d2[m] = dd
                        m += 1
    return m


@kernel()
def nested_component_labels(pairs, d2, r2s, labels):
    """labels[j] = component_labels of the graph on the pairs with d2 <= r2s[j], for r2s ascending: one
    union-find for every level, each level's pairs added to the last level's forest, each level numbered
    as component_labels numbers it (the smaller index as root, so a root is its component's smallest
    member, and components in order of it).  Components are sets, so each level's labels are those of
    its own pairs alone, bit for bit; returns nothing, the counts being each row's max + 1."""
    levels, n = labels.shape
    m = pairs.shape[0]
    level = np.empty(m, dtype=np.int64)
    for k in range(m):
        j = 0
        while j < levels and d2[k] > r2s[j]:
            j += 1
        level[k] = j  # == levels: within none (not asked for)
    parent = np.arange(n)
    for j in range(levels):
        for k in range(m):
            if level[k] == j:
                _union(parent, pairs[k, 0], pairs[k, 1])
        _number(parent, labels[j])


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
    links: the links the detectors will ask for (None: each searched alone); the
    pairs are then found once, at the widest, and every link's labels come from
    one union-find that adds the pairs level by level (nested_component_labels:
    the same components, so the same labels, as each link's pairs alone).
    """

    def __init__(self, pos: np.ndarray, links=None):
        self.pos = pos
        self.links = tuple(sorted(set(links))) if links else ()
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
            self._d_nn = float(nearest_median(self.xs, self.ys, self.zs, np.empty(len(self.pos))))
        return self._d_nn

    def _close_pairs(self, r2: float) -> tuple[np.ndarray, np.ndarray]:
        capacity = 8 * len(self.pos)
        while True:
            pairs = np.empty((capacity, 2), dtype=np.int64)
            d2 = np.empty(capacity)
            m = close_pairs_grid(self.xs, self.ys, self.zs, self.order, r2, pairs, d2)
            if m >= 0:
                return pairs[:m], d2[:m]
            capacity *= 4  # a dense cluster: more than 8 links per particle

    def labels(self, link: float) -> tuple[np.ndarray, float]:
        """Single-linkage labels at link x median nearest-neighbour distance, and that length."""
        if link not in self._labels:
            if link in self.links:
                self._all_links()
                return self._labels[link]
            length = link * self.median_nn  # a link not asked for: a search of its own
            pairs, _ = self._close_pairs(length * length)
            labels = np.empty(len(self.pos), dtype=np.int32)
            component_labels(pairs, labels)
            self._labels[link] = (labels, length)
        return self._labels[link]

    def _all_links(self) -> None:
        """Every asked-for link's labels from one search at the widest and one union-find."""
        lengths = [link * self.median_nn for link in self.links]
        pairs, d2 = self._close_pairs(lengths[-1] * lengths[-1])
        labels = np.empty((len(self.links), len(self.pos)), dtype=np.int32)
        nested_component_labels(pairs, d2, np.array([x * x for x in lengths]), labels)
        for j, link in enumerate(self.links):
            self._labels[link] = (labels[j], lengths[j])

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


