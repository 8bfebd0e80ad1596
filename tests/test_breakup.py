"""The break-up detector on constructed snapshot sequences."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solvers.breakup import (BreakupDetector, DetectorBank, DetectorParameters, bending_amplitude,
                             clusters, fragments)

RNG_SEED = 20261212


def blob(rng, n, centre, radius=0.3):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    return centre + radius * u * rng.random(n)[:, None] ** (1 / 3)


def torus(rng, n, radius=1.0, tube=0.25, bend=0.0, centre=(0.0, 0.0, 5.0)):
    """Torus about the x axis (gravity); bend adds an m = 2 axial displacement bend * tube * cos(2 phi)."""
    phi = rng.uniform(0, 2 * np.pi, n)
    a = rng.uniform(0, 2 * np.pi, n)
    r = tube * np.sqrt(rng.random(n))
    rho = radius + r * np.cos(a)
    x = r * np.sin(a) + bend * tube * np.cos(2 * phi)
    return np.stack([x, rho * np.cos(phi), rho * np.sin(phi)], axis=1) + np.asarray(centre)


def tail(rng, n, start=(0.0, 0.0, 5.0), length=30.0):
    """A sparse line of lost particles trailing upstream (+x) of the drop."""
    x = np.sort(rng.uniform(1.0, length, n))
    return np.stack([x, rng.normal(0, 0.05, n), rng.normal(0, 0.05, n)], axis=1) + np.asarray(start)


def run(detector, frames, dt=2.0):
    stopped_at = None
    for i, pos in enumerate(frames):
        if detector(i * dt, pos.ravel()):
            stopped_at = i * dt
            break
    return stopped_at


def test_clusters_of_one_uniform_drop_is_one_fragment():
    rng = np.random.default_rng(RNG_SEED)
    pos = blob(rng, 700, np.zeros(3), 0.5)
    assert len(fragments(pos, 2.5, 70)) == 1
    labels, length = clusters(pos, 2.5)
    assert 0.1 < length < 0.2  # 1.37 n^(-1/3) for n = 700 / (pi/6)


def test_two_blobs_with_a_sparse_tail_break_into_two():
    rng = np.random.default_rng(RNG_SEED)
    n_tail = 60
    frames = []
    for k in range(40):
        sep = -0.15 if k < 10 else 0.1 * (k - 10)  # overlapping (one drop) until t = 20, then apart
        a = blob(rng, 320, np.array([0.0, -0.35 - sep, 5.0]))
        b = blob(rng, 320, np.array([0.0, 0.35 + sep, 5.0]))
        frames.append(np.vstack([a, b, tail(rng, n_tail)]))
    det = BreakupDetector(700, x0=0.0)
    stop = run(det, frames)
    out = det.outcome
    assert out.broke and out.n_fragments == 2  # the tail is never a fragment
    assert stop == pytest.approx(out.split_time + 20.0, abs=2.0)
    assert out.orientation_deg < 5.0  # the centre line runs along y: along the wall
    assert out.retained == 640


def test_intact_torus_never_breaks():
    rng = np.random.default_rng(RNG_SEED)
    frames = [np.vstack([torus(rng, 650), tail(rng, 50)]) for _ in range(40)]
    det = BreakupDetector(700, x0=0.0)
    assert run(det, frames) is None
    assert not det.outcome.broke


def test_split_that_heals_is_not_a_break_up():
    rng = np.random.default_rng(RNG_SEED)
    frames = []
    for k in range(60):
        apart = 10 <= k < 15  # apart for 10 tau < CONFIRM_TIME, then together again
        half = 0.8 if apart else 0.2  # overlapping blobs when together
        frames.append(np.vstack([blob(rng, 350, np.array([0.0, -half, 5.0])),
                                 blob(rng, 350, np.array([0.0, half, 5.0]))]))
    det = BreakupDetector(700, x0=0.0)
    assert run(det, frames) is None
    assert not det.outcome.broke
    assert max(s.n_fragments for s in det.history) == 2  # it did see the split


def test_three_fragments():
    rng = np.random.default_rng(RNG_SEED)
    frames = []
    for k in range(30):
        sep = -0.25 if k < 5 else 1.5  # overlapping (one drop) for 10 tau, then three apart
        centres = [np.array([0.0, (0.4 + sep) * np.cos(a), 5.0 + (0.4 + sep) * np.sin(a)])
                   for a in (0.0, 2 * np.pi / 3, 4 * np.pi / 3)]
        frames.append(np.vstack([blob(rng, 233, c, 0.25) for c in centres] + [tail(rng, 1)]))
    det = BreakupDetector(700, x0=0.0)
    run(det, frames)
    assert det.outcome.broke and det.outcome.n_fragments == 3


def test_bending_onset_precedes_the_split():
    """A torus that bends (m = 2) for a while, then splits: T is the bending onset, not the split."""
    rng = np.random.default_rng(RNG_SEED)
    frames = []
    for k in range(50):
        if k < 10:
            frames.append(torus(rng, 700, bend=0.0, centre=(-k * 1.0, 0.0, 5.0)))
        elif k < 20:
            frames.append(torus(rng, 700, bend=1.5, centre=(-k * 1.0, 0.0, 5.0)))
        else:
            c = np.array([-k * 1.0, 0.0, 5.0])
            frames.append(np.vstack([blob(rng, 350, c + [0, -1.5, 0]), blob(rng, 350, c + [0, 1.5, 0])]))
    det = BreakupDetector(700, x0=0.0)
    run(det, frames)
    out = det.outcome
    assert out.broke
    assert out.time == pytest.approx(20.0)  # frame 10 at 2 tau per frame
    assert out.split_time == pytest.approx(40.0)
    assert out.length == pytest.approx(10.0, abs=0.1)  # centroid moved 1 D per frame along -x


def test_bending_amplitude_noise_and_signal():
    rng = np.random.default_rng(RNG_SEED)
    flat = [bending_amplitude(torus(rng, 400)) for _ in range(20)]
    bent = [bending_amplitude(torus(rng, 400, bend=1.5)) for _ in range(20)]
    assert max(flat) < 0.35 < 0.5 < min(bent)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(8, 2000), bend=st.floats(0.0, 3.0), tube=st.floats(0.02, 0.8), m=st.sampled_from([2, 3]),
       seed=st.integers(0, 2**32 - 1))
def test_compiled_bending_fit_agrees_with_the_svd_reference(n, bend, tube, m, seed):
    """The normal-equation fit the detector runs gives NumPy's SVD least squares' amplitude to rounding."""
    from reference.bending import bending_amplitude_lstsq

    rng = np.random.default_rng(seed)
    pos = torus(rng, n, tube=tube)
    phi = np.arctan2(pos[:, 2] - 5.0, pos[:, 1])
    pos[:, 0] += bend * tube * np.cos(m * phi + rng.uniform(0, 2 * np.pi))
    want = bending_amplitude_lstsq(pos)
    assert bending_amplitude(pos) == pytest.approx(want, rel=1e-10, abs=1e-12)


def test_bunched_azimuths_take_the_svd_and_agree_with_the_reference():
    """Particles on three azimuths only: the seven-term basis has rank 3, the normal equations would be
    singular, and the SVD's minimum-norm fit answers, as the reference's does (to 1e-6 only: the basis
    columns the two build differ in the last bit, and a rank-deficient fit's minimum-norm coefficients
    amplify that)."""
    from reference.bending import bending_amplitude_lstsq

    from solvers.breakup import _bend_fit

    rng = np.random.default_rng(RNG_SEED)
    phi = np.repeat([0.3, 2.2, 4.4], 40)
    r = rng.uniform(0.8, 1.2, phi.size)
    pos = np.stack([rng.normal(0, 0.1, phi.size), r * np.cos(phi), r * np.sin(phi)], axis=1)
    want = bending_amplitude_lstsq(pos)
    c = pos.mean(axis=0)
    assert _bend_fit(pos, np.arange(len(pos)), *c) == -1.0  # the normal equations refuse
    assert np.isfinite(want)
    assert bending_amplitude(pos) == pytest.approx(want, rel=1e-6)
    assert bending_amplitude(pos[:7]) == 0.0  # fewer particles than the fit has terms plus one


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 3000), spread=st.floats(1e-3, 1e3), shift=st.floats(-1e3, 1e3), seed=st.integers(0, 2**32 - 1))
def test_body_centroid_is_numpys_mean_to_the_bit(n, spread, shift, seed):
    """The compiled centroid rounds as pos[idx].mean(axis=0) does: the records' lengths and distances
    from the wall come from it."""
    from solvers.breakup import body_centroid

    rng = np.random.default_rng(seed)
    pos = rng.normal(shift, spread, (n + 20, 3))
    idx = rng.permutation(n + 20)[:n]
    assert np.array_equal(np.array(body_centroid(pos, idx)), pos[idx].mean(axis=0))


def _pair_set(pairs, d2, m):
    assert m >= 0
    return {(int(min(a, b)), int(max(a, b))): float(d) for (a, b), d in zip(pairs[:m], d2[:m])}


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 1500), n_tail=st.integers(0, 300), link=st.sampled_from([2.0, 2.5, 3.0]),
       seed=st.integers(0, 2**32 - 1))
def test_grid_pairs_are_the_sweeps_pairs_with_the_same_bits(n, n_tail, link, seed):
    """The cell grid finds exactly the pairs the axial sweep finds, each d^2 rounded the same, on a torus
    with a long tail (the shapes the detector sees): so the labels, and every record, are unchanged."""
    from reference.pair_sweep import close_pairs_sweep

    from solvers.breakup import SnapshotGeometry, close_pairs_grid

    rng = np.random.default_rng(seed)
    pos = np.vstack([torus(rng, n), tail(rng, n_tail)])
    geo = SnapshotGeometry(pos)
    r2 = (link * geo.median_nn) ** 2
    cap = 64 * len(pos) + 64
    found = []
    for search in (close_pairs_sweep, close_pairs_grid):
        pairs, d2 = np.empty((cap, 2), dtype=np.int64), np.empty(cap)
        found.append(_pair_set(pairs, d2, search(geo.xs, geo.ys, geo.zs, geo.order, r2, pairs, d2)))
    assert found[0] == found[1]
    assert found[0]  # a link longer than the median nearest-neighbour distance always links someone


def test_detector_bank_runs_variants_and_stops_after_margin():
    rng = np.random.default_rng(RNG_SEED)
    frames = []
    for k in range(100):
        sep = -0.15 if k < 10 else 0.1 * (k - 10)  # one drop until t = 20, then apart
        frames.append(np.vstack([blob(rng, 350, np.array([0.0, -0.35 - sep, 5.0])),
                                 blob(rng, 350, np.array([0.0, 0.35 + sep, 5.0]))]))
    bank = DetectorBank(700, x0=0.0)
    stop = run(bank, frames)
    assert bank.outcome.broke
    out = bank.variant_outcomes()
    assert out["confirm_10"].confirm_time < bank.outcome.confirm_time < out["confirm_40"].confirm_time
    assert stop <= bank.outcome.confirm_time + 60.0


@pytest.mark.parametrize("bad", [{"link": 0.0}, {"bend": -1.0}, {"confirm_time": float("inf")},
                                 {"min_fragment": 0.6}])
def test_bad_detector_parameters(bad):
    with pytest.raises(ValueError, match=list(bad)[0]):
        DetectorParameters(**bad)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 60), edges=st.lists(st.tuples(st.integers(0, 59), st.integers(0, 59)), max_size=80))
def test_component_labels_match_scipy_numbering(n, edges):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from solvers.breakup import component_labels

    pairs = np.array([(a % n, b % n) for a, b in edges], dtype=np.int64).reshape(-1, 2)
    labels = np.empty(n, dtype=np.int32)
    count = component_labels(pairs, labels)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    ref_count, ref = connected_components(graph, directed=False)
    assert count == ref_count
    assert np.array_equal(labels, ref)


def _kd_tree_labels(pos, link):
    """The reference: SciPy's kd-tree and csgraph, as the detector first did it."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    tree = cKDTree(pos)
    d, _ = tree.query(pos, k=2)
    length = link * float(np.median(d[:, 1]))
    pairs = tree.query_pairs(length, output_type="ndarray")
    n = len(pos)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1], length


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 400), blobs=st.integers(1, 4),
       spread=st.floats(0.05, 3.0), link=st.sampled_from([2.0, 2.5, 3.0]), dense=st.booleans())
def test_sweep_clustering_matches_the_kd_tree(seed, n, blobs, spread, link, dense):
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=spread, size=(blobs, 3))
    pos = centres[rng.integers(0, blobs, n)] + rng.normal(scale=0.1, size=(n, 3))
    if dense:  # a tight knot: many more links per particle than the pair buffer's first size
        pos[: n // 2] = 1e-3 * rng.normal(size=(n // 2, 3))
    labels, length = clusters(pos, link)
    ref, ref_length = _kd_tree_labels(pos, link)
    assert length == ref_length
    assert np.array_equal(labels, ref)


def _split_frames(rng, n_frames, apart, half_apart=0.8, half_together=0.2):
    """Two 350-particle blobs side by side along y: apart(k) says whether frame k shows them separated."""
    frames = []
    for k in range(n_frames):
        half = half_apart if apart(k) else half_together
        frames.append(np.vstack([blob(rng, 350, np.array([0.0, -half, 5.0])),
                                 blob(rng, 350, np.array([0.0, half, 5.0]))]))
    return frames


def test_one_snapshot_reconnection_does_not_restart_the_split():
    """Split from frame 10 on, reconnected in frame 14 only: the gap rule keeps the split's start."""
    rng = np.random.default_rng(RNG_SEED)
    frames = _split_frames(rng, 60, lambda k: k >= 10 and k != 14)
    new = BreakupDetector(700, x0=0.0)
    run(new, frames)
    assert new.outcome.broke
    assert new.outcome.split_time == pytest.approx(20.0)  # frame 10
    assert new.outcome.confirm_time == pytest.approx(40.0)  # 20 tau after the split's start
    old = BreakupDetector(700, x0=0.0, params=DetectorParameters(max_gap=0.0))
    run(old, frames)
    assert old.outcome.split_time == pytest.approx(30.0)  # the clock restarted after frame 14
    assert old.outcome.confirm_time == pytest.approx(50.0)


def test_reconnection_longer_than_the_gap_heals_the_split():
    rng = np.random.default_rng(RNG_SEED)
    frames = _split_frames(rng, 60, lambda k: k >= 10 and not 14 <= k <= 16)  # three frames: 6 tau > 4 tau
    det = BreakupDetector(700, x0=0.0)
    run(det, frames)
    assert det.outcome.split_time == pytest.approx(34.0)  # frame 17: the split healed and began again


def _bend_then_split(rng, dip_frames):
    """Flat torus (frames 0-9), bent torus (10-19) except in dip_frames, then two blobs from frame 20."""
    frames = []
    for k in range(50):
        c = np.array([-k * 1.0, 0.0, 5.0])
        if k < 10 or k in dip_frames:
            frames.append(torus(rng, 700, bend=0.0, centre=c))
        elif k < 20:
            frames.append(torus(rng, 700, bend=1.5, centre=c))
        else:
            frames.append(np.vstack([blob(rng, 350, c + [0, -1.5, 0]), blob(rng, 350, c + [0, 1.5, 0])]))
    return frames


def test_one_snapshot_bending_dip_does_not_cut_the_run():
    """The bend dips below BEND in frame 13 only: T stays at the bending onset (frame 10)."""
    rng = np.random.default_rng(RNG_SEED)
    frames = _bend_then_split(rng, {13})
    new = BreakupDetector(700, x0=0.0)
    run(new, frames)
    assert new.outcome.time == pytest.approx(20.0)
    assert new.outcome.length == pytest.approx(10.0, abs=0.1)
    old = BreakupDetector(700, x0=0.0, params=DetectorParameters(max_gap=0.0))
    run(old, frames)
    assert old.outcome.time == pytest.approx(28.0)  # frame 14: the dip cut the run


def test_a_long_dip_does_cut_the_bending_run():
    rng = np.random.default_rng(RNG_SEED)
    det = BreakupDetector(700, x0=0.0)
    run(det, _bend_then_split(rng, {12, 13, 14}))  # 6 tau below BEND > MAX_GAP
    assert det.outcome.time == pytest.approx(30.0)  # frame 15


def test_a_gap_at_the_split_joins_the_bending_run():
    """Bent until frame 17, flat in 18-19, split at 20: a 4-tau gap joins the run to the split."""
    rng = np.random.default_rng(RNG_SEED)
    det = BreakupDetector(700, x0=0.0)
    run(det, _bend_then_split(rng, {18, 19}))
    assert det.outcome.time == pytest.approx(20.0)


def test_stored_snapshots_are_the_event_the_record_names():
    rng = np.random.default_rng(RNG_SEED)
    frames = _bend_then_split(rng, set()) + [None] * 0
    # lengthen the flat phase so that T - 100 tau lies inside the run, and check the pruning kept it
    frames = [torus(rng, 700, centre=(5.0, 0.0, 5.0)) for _ in range(60)] + frames
    det = BreakupDetector(700, x0=0.0, keep_snapshots=True)
    run(det, frames)
    out = det.outcome
    assert out.time == pytest.approx(140.0)  # frame 70
    shots = det.snapshots
    assert [shots[k][0] for k in ("before", "onset", "split", "confirmed")] == \
        pytest.approx([40.0, 140.0, out.split_time, out.confirm_time])
    i_onset = int(round(out.time / 2.0))
    assert np.allclose(shots["onset"][1], frames[i_onset], atol=1e-6)  # float32 of those very positions
    assert shots["onset"][1].dtype == np.float32
    assert len(det._held) == 0


def test_max_gap_must_be_shorter_than_the_confirmation():
    with pytest.raises(ValueError, match="max_gap"):
        DetectorParameters(max_gap=25.0)
    with pytest.raises(ValueError, match="max_gap"):
        DetectorParameters(max_gap=-1.0)


def test_a_drop_split_from_the_first_snapshot_is_not_broken_at_zero():
    """Split before the drop was ever whole (a small random cloud can be): never a break-up, never T = 0."""
    rng = np.random.default_rng(RNG_SEED)
    det = BreakupDetector(700, x0=0.0)
    assert run(det, _split_frames(rng, 30, lambda k: True)) is None
    assert not det.outcome.broke
    det = BreakupDetector(700, x0=0.0)
    run(det, _split_frames(rng, 40, lambda k: k < 3 or k >= 10))  # whole in frames 3-9, then split
    assert det.outcome.broke and det.outcome.split_time == pytest.approx(20.0)


@pytest.mark.parametrize("seed", [30, 83, 254])  # N = 30 clouds that the link length splits at t = 0
def test_small_clouds_split_at_the_start_do_not_break_at_t_zero(seed):
    import math

    from solvers.ensemble import DropSpec, run_drop
    from solvers.scene import Scene

    pos = Scene(30, math.inf, seed).initial_positions()
    assert len(fragments(pos, 2.5, 3)) >= 2  # the premise: split in the first snapshot
    rec = run_drop(DropSpec(Scene(30, math.inf, seed, t_max=20.0)))
    assert rec.status == 0 and not rec.broke and rec.outcome.time is None


def test_min_valid_n_follows_from_the_noise_and_the_threshold():
    from solvers.breakup import BEND, BEND_NOISE_SQRT_N, MIN_VALID_N, VALID_BODY_FRACTION

    n_body = MIN_VALID_N * VALID_BODY_FRACTION
    assert BEND_NOISE_SQRT_N / np.sqrt(n_body) <= BEND / 2 < BEND_NOISE_SQRT_N / np.sqrt(n_body - 1)


def test_every_protocol_seed_starts_as_one_drop():
    """N = 700, seeds 0-299: the initial cloud is one fragment, so the seen-whole rule never changes their outcome."""
    import math

    from solvers.scene import Scene

    for seed in range(300):
        pos = Scene(700, math.inf, seed).initial_positions()
        assert len(fragments(pos, 2.5, 70)) == 1, seed
        assert bending_amplitude(pos) < 0.5, seed  # and flat: the seen-flat rule never changes them either


def test_a_bend_from_the_first_snapshot_is_noise_and_never_puts_t_at_zero():
    """Issue 15.2: an amplitude above BEND from t = 0 (small N's noise) is not bending; T is then the split."""
    rng = np.random.default_rng(RNG_SEED)
    frames = []
    for k in range(40):
        c = np.array([-k * 1.0, 0.0, 5.0])
        if k < 10:
            frames.append(torus(rng, 700, bend=1.5, centre=c))
        else:
            frames.append(np.vstack([blob(rng, 350, c + [0, -1.5, 0]), blob(rng, 350, c + [0, 1.5, 0])]))
    det = BreakupDetector(700, x0=0.0)
    run(det, frames)
    assert det.outcome.broke and det.outcome.time == pytest.approx(20.0) == det.outcome.split_time


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), links=st.lists(st.floats(1.0, 4.0), min_size=1, max_size=4))
def test_one_scan_at_the_widest_link_gives_every_shorter_links_labels_bit_for_bit(seed, links):
    """The bank's geometry: one search at the widest link, one union-find adding the pairs link by link
    (and a filter of that search for a shorter link not asked for): each link's labels as if alone."""
    from solvers.breakup import SnapshotGeometry

    rng = np.random.default_rng(seed)
    pos = np.vstack([torus(rng, 300, bend=rng.uniform(0, 2)), blob(rng, 150, np.array([0.5, 1.5, 5.0])),
                     tail(rng, 40)])
    shared = SnapshotGeometry(pos, links=links)
    for link in [*links, 0.9 * min(links)]:
        alone = SnapshotGeometry(pos).labels(link)
        labels, length = shared.labels(link)
        assert length == alone[1] and np.array_equal(labels, alone[0])


def test_the_bank_decides_as_each_detector_would_alone():
    rng = np.random.default_rng(RNG_SEED + 1)
    frames = []
    for k in range(90):
        sep = -0.15 if k < 15 else 0.08 * (k - 15)  # one drop, then two pulling apart, a tail throughout
        frames.append(np.vstack([blob(rng, 330, np.array([0.0, -0.35 - sep, 5.0])),
                                 blob(rng, 330, np.array([0.0, 0.35 + sep, 5.0])), tail(rng, 40)]))
    bank = DetectorBank(700, x0=0.0)
    stop = run(bank, frames)
    seen = frames[:int(round(stop / 2.0)) + 1]  # what the bank saw, up to its stop
    alone = {name: BreakupDetector(700, 0.0, d.params) for name, d in bank.variants.items()}
    for name, det in alone.items():
        run(det, seen)
        assert det.outcome.as_dict() == bank.variant_outcomes()[name].as_dict(), name


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 900), seed=st.integers(0, 2**32 - 1))
def test_the_compiled_median_is_numpys_median_of_the_nearest_distances_bit_for_bit(n, seed):
    """nearest_median replaced np.median(np.sqrt(nearest_sq(...))): the same bits, odd and even counts,
    so every link length, and every record, is unchanged."""
    from solvers.breakup import SnapshotGeometry, nearest_median, nearest_sq

    rng = np.random.default_rng(seed)
    geo = SnapshotGeometry(np.vstack([torus(rng, n), tail(rng, n // 10)]))
    d2 = np.empty(len(geo.pos))
    nearest_sq(geo.xs, geo.ys, geo.zs, d2)
    assert nearest_median(geo.xs, geo.ys, geo.zs, np.empty(len(geo.pos))) == np.median(np.sqrt(d2))
