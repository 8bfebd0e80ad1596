"""The checks a velocity backend must pass: closed forms, the dense references, the image system's symmetries,
hypothesis properties, and its precision's error bound on real drop snapshots.

Every check reaches the backend only through `mobility.make_kernel`, the contract a plugin meets, and holds
it to the references of `reference/` (Blake's tensors and the RPY tensors written out densely), never to
another fast kernel.  Tolerances are the built-ins' own: a few hundred float64 epsilons times the sum of the
terms' magnitudes (strategies.conditioning_tolerance), scaled by float32's epsilon for mixed precision.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from reference import closed_forms, rpy, tensors

from ..mobility import POINT_FORCES, FiniteSize, Precision, geometry_for, make_kernel
from ..scene import Scene, ball_points
from .checks import PROPERTY_SETTINGS, Check, Finding
from .strategies import conditioning_tolerance, configurations, sphere_configurations, sphere_tolerance

# the bound asked of each arithmetic on N = 700 drop snapshots, relative to the largest velocity (mixed: the
# protocol's 1e-5; float64: rounding over 700 terms with room for the summation order)
SNAPSHOT_BOUND = {Precision.FLOAT64: 1e-12, Precision.MIXED: 1e-5}


@dataclass(frozen=True)
class BackendUnder:
    """The backend being checked, at one precision."""

    name: str
    precision: str = "float64"

    @property
    def factor(self) -> float:
        """How much looser than float64's bound this precision's is."""
        return 1.0 if self.precision == "float64" else 4.0 * np.finfo(np.float32).eps / np.finfo(float).eps

    def velocities(self, p, wall: bool, model=POINT_FORCES) -> np.ndarray:
        p = np.ascontiguousarray(p, dtype=float)
        kernel = make_kernel(len(p), geometry_for(bool(wall)), model, self.precision, self.name)
        return kernel(p, np.empty(p.size)).reshape(-1, 3)

    def offers_spheres(self) -> bool:
        try:
            self.velocities(np.array([[0.0, 0.0, 1.0], [0.3, 0.0, 1.0]]), True, FiniteSize(0.05))
        except (NotImplementedError, ValueError, TypeError):
            return False
        return True


def _ratio(err, tol) -> float:
    """The worst error over its bound; where the bound is 0 (one particle in free space) only 0 passes."""
    err, tol = np.broadcast_arrays(np.asarray(err, float), np.asarray(tol, float))
    r = np.where(tol > 0, err / np.where(tol > 0, tol, 1.0), np.where(err == 0, 0.0, np.inf))
    return float(np.max(r, initial=0.0))


def dense_rows(p: np.ndarray, rows, wall: bool) -> np.ndarray:
    """The dense reference's drop velocities of the particles `rows` only (all N sources): tensors.drop_velocities
    for a few rows, since the plainly written reference takes minutes for every row at N = 700."""
    n = len(p)
    u = np.zeros((len(rows), 3))
    for i, a in enumerate(rows):
        for b in range(n):
            block = tensors.oseen(p[a] - p[b]) if a != b else np.zeros((3, 3))
            if wall:
                block = block + tensors.blake_image(p[a], p[b])
            u[i] += block[:, 0]
    return -(5.0 / (32.0 * n)) * u


def _property(test, *strategies):
    """Run a hypothesis property; its figure is the worst error over the bound it saw (1 fails)."""
    worst = [0.0]

    @PROPERTY_SETTINGS
    @given(st.tuples(*strategies))
    def prop(args):
        r = test(*args)
        worst[0] = max(worst[0], r)
        assert r <= 1.0, f"error {r:.3g} times the bound"

    try:
        prop()
    except AssertionError as exc:
        return Finding(False, f"worst error / bound = {worst[0]:.3g}", str(exc).splitlines()[0])
    return Finding(True, f"worst error / bound = {worst[0]:.3g} over {PROPERTY_SETTINGS.max_examples} examples")


def wall_self_parallel(b: BackendUnder) -> Finding:
    """One particle at h: slowed by 3F/(32 pi eta h), with no velocity across gravity."""
    worst = 0.0
    for h in (0.3, 1.0, 7.5, 120.0):
        v = b.velocities([[0.4, -1.2, h]], True)[0]
        expected = closed_forms.wall_self_parallel_dimensionless(1, h)
        worst = max(worst, abs(v[0] - expected) / abs(expected), abs(v[1]) / abs(expected), abs(v[2]) / abs(expected))
    bound = 1e-13 * b.factor
    return Finding(worst <= bound, f"max relative error {worst:.2g} (bound {bound:.1g}) at h/D 0.3-120")


def wall_self_normal(b: BackendUnder) -> Finding:
    return Finding(None, "-", "3F/(16 pi eta h) is for a force normal to the wall: the contract's forces are along "
                              "-x (gravity, parallel to the wall); the dense reference is held to it in tests/")


def single_free_particle_at_rest(b: BackendUnder) -> Finding:
    v = b.velocities([[1.0, 2.0, 3.0]], False)
    return Finding(bool(np.all(v == 0.0)), f"max abs v = {np.abs(v).max():.2g} (in the drop's frame: exactly 0)")


def drop_mean_velocity(b: BackendUnder) -> Finding:
    """The ensemble mean of a free drop's mean velocity: 2F_tot/(5 pi eta D) times (N-1)/N, within 4 SEM."""
    n, drops = 100, 400
    means = np.array([b.velocities(ball_points(n, 20261212 + k), False)[:, 0].mean() for k in range(drops)])
    expected = -closed_forms.mean_point_drop_velocity_dimensionless(n)
    sem = means.std(ddof=1) / math.sqrt(drops)
    z = abs(means.mean() - expected) / sem
    return Finding(bool(z < 4.0 and sem < 0.01 * abs(expected)),
                   f"mean {means.mean():.5f} against {expected:.5f}: {z:.2f} SEM (bound 4) over {drops} drops of N {n}")


def dense_blake(b: BackendUnder) -> Finding:
    def err(p, wall):
        return _ratio(np.abs(b.velocities(p, wall) - tensors.drop_velocities(p, wall)),
                      b.factor * conditioning_tolerance(p, wall)[:, None])
    return _property(err, configurations(), st.booleans())


def dense_rpy(b: BackendUnder) -> Finding:
    if not b.offers_spheres():
        return Finding(None, "-", "the backend offers no spheres (FiniteSize): point forces only")

    def err(pa, wall):
        p, a = pa
        return _ratio(np.abs(b.velocities(p, wall, FiniteSize(a)) - rpy.drop_velocities(p, a, wall)),
                      2.0 * b.factor * sphere_tolerance(p, a, wall)[:, None])
    return _property(err, sphere_configurations(), st.booleans())


def mirror_y(b: BackendUnder) -> Finding:
    """Reflection across the plane of gravity and the wall normal flips v_y and nothing else."""
    flip = np.array([1.0, -1.0, 1.0])

    def err(p, wall):
        return _ratio(np.abs(b.velocities(p * flip, wall) - b.velocities(p, wall) * flip),
                      2.0 * b.factor * conditioning_tolerance(p, wall)[:, None])
    return _property(err, configurations(), st.booleans())


def translation_along_wall(b: BackendUnder) -> Finding:
    def err(p, wall, sx, sy):
        tol = 4.0 * b.factor * conditioning_tolerance(p, wall)[:, None] * (1.0 + 10 * (abs(sx) + abs(sy)))
        return _ratio(np.abs(b.velocities(p + [sx, sy, 0.0], wall) - b.velocities(p, wall)), tol)
    return _property(err, configurations(), st.booleans(), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))


def permutation(b: BackendUnder) -> Finding:
    def err(p, wall, rnd):
        perm = np.array(rnd.sample(range(len(p)), len(p)))
        return _ratio(np.abs(b.velocities(p[perm], wall) - b.velocities(p, wall)[perm]),
                      2.0 * b.factor * conditioning_tolerance(p, wall)[perm][:, None])
    return _property(err, configurations(), st.booleans(), st.randoms(use_true_random=False))


def free_space_limit(b: BackendUnder) -> Finding:
    """Lifted far from the wall the wall sum tends to the free one, its difference falling like D/h."""
    def err(p):
        free = b.velocities(p, False)
        e = [np.abs(b.velocities(p + [0, 0, lift], True) - free).max() for lift in (1e2, 1e3, 1e4)]
        # each factor 10 in h cuts the difference about 10x: a ratio over 0.2 (or a residue over 1e-3) fails
        return max(e[1] / (0.2 * e[0]), e[2] / (0.2 * e[1]), e[2] / 1e-3) if e[0] > 0 else math.inf
    return _property(err, configurations(max_n=10))


def snapshot_bound(b: BackendUnder) -> Finding:
    """N = 700 drops as the protocol starts them, with a 1000 D tail and stretched 300 D, beside the wall and
    without: within the precision's bound of the dense Blake reference (on the rows it is hardest on), relative to
    the largest velocity."""
    bound = SNAPSHOT_BOUND[Precision(b.precision)]
    worst = 0.0
    for h in (math.inf, 5.0, 1.0, 0.55):
        for scene in ("ball", "tail-1000D", "stretched-300D"):
            p = Scene(700, h, 0).y0().reshape(-1, 3).copy()
            rng = np.random.default_rng(0)
            if scene == "tail-1000D":
                p[:100, 0] += rng.uniform(200.0, 1000.0, 100)
            elif scene == "stretched-300D":
                p[:, 0] *= 300.0
            # the rows the sum is hardest on: the farthest along gravity (the tail), the nearest the wall, a few more
            rows = sorted({*np.argsort(-np.abs(p[:, 0]))[:4], *np.argsort(p[:, 2])[:4], *rng.choice(700, 4, replace=False)})
            wall = math.isfinite(h)
            dense = dense_rows(p, rows, wall)
            fast = b.velocities(p, wall)
            worst = max(worst, float(np.abs(fast[rows] - dense).max() / np.abs(fast).max()))
    return Finding(worst <= bound, f"max error / max abs v = {worst:.2g} (bound {bound:g}) on 12 snapshots, 12 rows each")


BACKEND_CHECKS = (
    Check("wall_self_parallel", "one particle: 3F/(32 pi eta h) slower beside the wall", wall_self_parallel),
    Check("wall_self_normal", "3F/(16 pi eta h) for a force normal to the wall", wall_self_normal),
    Check("free_particle_at_rest", "one particle in free space is at rest in the drop's frame", single_free_particle_at_rest),
    Check("drop_mean_velocity", "ensemble mean of a free drop's velocity: 2F_tot/(5 pi eta D) (N-1)/N", drop_mean_velocity),
    Check("dense_blake", "the dense Blake / Oseen reference within the conditioning bound (hypothesis)", dense_blake),
    Check("dense_rpy", "the dense RPY reference, where the backend offers spheres (hypothesis)", dense_rpy),
    Check("mirror_y", "mirror symmetry y -> -y of the image system (hypothesis)", mirror_y),
    Check("translation_along_wall", "translation along the wall changes nothing (hypothesis)", translation_along_wall),
    Check("permutation", "permutation equivariance (hypothesis)", permutation),
    Check("free_space_limit", "the free-space limit as h -> inf, difference ~ D/h (hypothesis)", free_space_limit),
    Check("snapshot_bound", "the precision's error bound on N = 700 drop snapshots", snapshot_bound),
)
