"""A drop's specification: scene, method and its accuracy control, detector, precision, backend.

Each drop is a pure function of its DropSpec: the same spec gives the same
record, bit for bit, on any executor and any thread count (the kernels sum
each particle's row in a fixed order).  Its key hashes settings(), so a
store finds the drops it already holds.
"""
from __future__ import annotations

import hashlib
import json
from typing import TYPE_CHECKING
from dataclasses import asdict, dataclass, field

from ..breakup import SNAPSHOT_DT, DetectorParameters
from ..integrators import Control, Tolerance, get_method
from ..mobility import (DEFAULT_WALL_MODEL, POINT_FORCES, POINT_SIZE, SIZE_RULES, WALL_MODELS, Backend, FiniteSize,
                        PointForces, Precision, Sums, backend_provider_of, check_backend, check_precision, check_size, check_wall_model,
                        model_for, radius_for, sums_for)
from ..plugins import safe_label
from ..protocol import PAPER_T_MAX
from ..scene import Scene
from ..validation import InputError, nonnegative_int, positive_finite, positive_int
from ..ladder import auto_model

if TYPE_CHECKING:
    from .record import DropRecord


UNIFORM_START = "uniform"  # the paper's: points uniform in the ball, overlapping where they fall
HARD_START = "hard"  # spheres: no two closer than 2a (random sequential addition)
# the hard clouds of one size rule's spheres, for any model: point forces started from exactly the clouds the
# spheres of that rule start from (the same seed and exclusion give the same points), so a start's structure
# and the spheres' size can be told apart on paired seeds (issue 41's 2 x 2 design)
HARD_OF = {f"{HARD_START}-{rule}": rule for rule in SIZE_RULES}
STARTS = (UNIFORM_START, HARD_START, *HARD_OF)


@dataclass(frozen=True)
class DropSpec:
    scene: Scene
    method: str = "ode113"
    control: Control = field(default_factory=Tolerance)  # the paper's rtol/atol unless told otherwise
    snapshot_dt: float = SNAPSHOT_DT
    detector: DetectorParameters = field(default_factory=DetectorParameters)
    sensitivity: bool = False  # also run the one-parameter detector variants (DetectorBank)
    precision: Precision = Precision.FLOAT64  # kernel arithmetic (a str given is checked and made a Precision)
    # store the positions at T - 100 tau, T, split and confirmation beside the record; not a setting of
    # the drop (the outcome is the same either way), so not in its key
    keep_snapshots: bool = field(default=False, compare=False)
    backend: Backend = Backend.CPU  # where the velocity sums run (another rounding: another drop)
    # positions every trajectory_every snapshots (0: none), for movies; like the snapshots not in the key
    trajectory_every: int = field(default=0, compare=False)
    # the model the drop's kernel sums, as a value: point forces with a wall rung (PointForces(images), the
    # model ladder's; a rung's name given is made one), or spheres of one of the paper's radius rules
    # (FiniteSize.of_rule(rule, N): RPY pairs, whose dynamics depend on the radius even in free space).
    # Without a wall every point-force rung is the same sum, so a free-space scene always holds the
    # default, and one drop never has two keys
    model: PointForces | FiniteSize = POINT_FORCES
    # the order the full-image wall sum visits the pairs (mobility.Sums: another rounding, so another drop); in
    # free space and under the free-space rungs there is one sum, so those drops hold the default
    sums: Sums = Sums.ORDERED

    def __post_init__(self):
        get_method(self.method).check(self.control)
        dt = self.control.settings()["dt"]
        if dt is not None and dt > self.scene.t_max:
            raise InputError(f"dt = {dt:g} tau exceeds T_k = {self.scene.t_max:g} tau: a fixed step longer than "
                             "the whole run is no integration (the step would be cut to T_k)")
        # each value checked once, here, and held typed: a bad one fails at construction, naming it, never
        # later in a worker as an error record
        object.__setattr__(self, "precision", check_precision(self.precision))
        object.__setattr__(self, "backend", check_backend(self.backend, here=False))
        object.__setattr__(self, "model", self._checked_model(self.model))
        object.__setattr__(self, "sums", sums_for(self.sums, self.scene.wall, self.model, self.backend,
                                                  self.precision))

    def _checked_model(self, model) -> PointForces | FiniteSize:
        if isinstance(model, str):
            return PointForces(check_wall_model(model)) if self.scene.wall else POINT_FORCES
        if isinstance(model, PointForces):
            return model if self.scene.wall else POINT_FORCES
        if not isinstance(model, FiniteSize):
            raise InputError(f"model must be a wall rung ({', '.join(WALL_MODELS)}), a PointForces or a "
                             f"FiniteSize; got {model!r}")
        n = self.scene.n_particles
        if model.rule is None or model.radius != radius_for(model.rule, n):
            raise InputError(f"a drop's spheres are sized by one of the paper's rules ({', '.join(SIZE_RULES)}): "
                             f"give FiniteSize.of_rule(rule, {n}), not {model!r}")
        if self.scene.wall and self.scene.h_over_d <= 0.5 + model.radius:
            # h/D > 0.5 is the point forces' rule: a sphere needs its radius
            raise InputError(f"--h-over-d {self.scene.h_over_d:g}: spheres of size rule {model.rule} at N = "
                             f"{n} (a = {model.radius:.3g} D) start with a centre within a of the "
                             f"wall; give h/D > 0.5 + a/D = {0.5 + model.radius:.4g}")
        return model

    @property
    def size(self) -> str:
        """The size rule of the drop's spheres, or "point" for point forces (as its settings spell it)."""
        return self.model.size

    def settings(self) -> dict:
        c = self.control.settings()
        d = {"n_particles": self.scene.n_particles, "h_over_d": self.scene.h_over_d, "seed": self.scene.seed,
             "t_max": self.scene.t_max, "method": self.method, "rtol": c["rtol"], "atol": c["atol"],
             "dt": c["dt"], "snapshot_dt": self.snapshot_dt, "sensitivity": self.sensitivity}
        d.update({f"detector_{k}": v for k, v in asdict(self.detector).items()})
        if self.detector.max_gap == 0:  # the rule before the gap: absent, so earlier stores keep their keys
            del d["detector_max_gap"]
        if self.precision != "float64":  # absent for float64, so earlier stores keep their keys
            d["precision"] = self.precision
        if "max_nfev" in c:  # likewise absent when there is no budget
            d["max_nfev"] = c["max_nfev"]
        if self.backend != "cpu":  # and absent for the CPU
            d["backend"] = self.backend
        if isinstance(self.model, FiniteSize):  # absent for point forces; spheres take every image
            d["size"] = self.model.rule
        elif self.model.images != DEFAULT_WALL_MODEL:  # and for full images (every store before the ladder)
            d["model"] = self.model.images
        if self.scene.exclusion > 0.0:  # and for the paper's uniform initial points
            d["exclusion"] = self.scene.exclusion
        if self.sums != Sums.ORDERED:  # and for the sums every drop before issue 42 was made with
            d["sums"] = self.sums
        # a plugin's provider and version (absent for the built-ins): a store never mixes two versions of one
        method_provider, backend_provider = get_method(self.method).provider, backend_provider_of(self.backend)
        if method_provider is not None:
            d["method_provider"] = str(method_provider)
        if backend_provider is not None:
            d["backend_provider"] = str(backend_provider)
        return d

    @classmethod
    def from_record(cls, rec: "DropRecord") -> "DropSpec":
        """The spec a stored drop was made from (the inverse of settings())."""
        scene = Scene(rec.n_particles, rec.h_over_d, rec.seed, rec.setting("t_max"), rec.setting("exclusion", 0.0))
        method = rec.setting("method")
        control = get_method(method).control_from(rtol=rec.setting("rtol"), atol=rec.setting("atol"),
                                                  dt=rec.setting("dt"), max_nfev=rec.setting("max_nfev"))
        spec = cls(scene, method, control, rec.setting("snapshot_dt"), rec.detector_parameters(),
                   bool(rec.setting("sensitivity", False)), rec.setting("precision", "float64"),
                   backend=rec.setting("backend", "cpu"),
                   model=model_for(rec.setting("model", DEFAULT_WALL_MODEL), rec.setting("size", POINT_SIZE),
                                   rec.n_particles), sums=rec.setting("sums", Sums.ORDERED))
        if spec.key != rec.key:
            raise InputError(f"record {rec.key} does not rebuild its own spec (got {spec.key})")
        return spec

    @property
    def key(self) -> str:
        blob = json.dumps(self.settings(), sort_keys=True, default=str).encode()
        digest = hashlib.sha1(blob).hexdigest()[:10]
        return f"{self.scene.label()}_{safe_label(self.method)}_{digest}"


SNAPSHOT_SEEDS = 30  # by default, drops with seeds below this store their positions around the event
TRAJECTORY_EVERY = 2  # a trajectory frame every 2 snapshots (4 tau): ~8 KB a frame at N = 700, float32


def make_specs(n_particles, h_values, n_seeds, method="ode113", control: Control | None = None,
               t_max=PAPER_T_MAX, *, snapshot_dt=SNAPSHOT_DT, detector=None, first_seed=0, sensitivity=False,
               precision="float64", snapshot_seeds=SNAPSHOT_SEEDS, backend="cpu",
               model=DEFAULT_WALL_MODEL, check_device: bool = True, trajectory_seeds=(), size=POINT_SIZE,
               start: str = UNIFORM_START,
               trajectory_every: int = TRAJECTORY_EVERY, sums: str = Sums.ORDERED) -> list[DropSpec]:
    """Seeds first_seed.. x h_values drops of one setting; control None: the method's default (the paper's
    tolerance for an adaptive method; a fixed-step one has no default and needs a FixedStep)."""
    m = get_method(method)
    control = m.control_from() if control is None else m.check(control)
    n_seeds = positive_int(n_seeds, "seeds")
    h_values = list(h_values)
    if not h_values:
        raise InputError("h_values must hold at least one h/D (a run of no distances has no drops)")
    check_precision(precision)
    positive_finite(snapshot_dt, "snapshot_dt")
    detector = detector or DetectorParameters()
    # no GPU here: say so now, in one line, not once per drop; unless the drops run elsewhere (check_device
    # False: a Dask cluster's workers hold the GPUs, the machine that drives the run need not)
    check_backend(backend, check_device)
    check_size(size)
    exclusion = start_exclusion(start, size, n_particles)
    models = [resolve_model(model, h) for h in h_values]  # "auto": the cheapest rung enough at each h/D
    snapshot_seeds = nonnegative_int(snapshot_seeds, "snapshot_seeds")
    trajectory_seeds = {nonnegative_int(k, "trajectory_seeds") for k in trajectory_seeds}
    outside = sorted(trajectory_seeds - set(range(first_seed, first_seed + n_seeds)))
    if outside:  # silently keeping no trajectory would leave the movie with nothing to draw
        raise InputError(f"--trajectory-seeds {','.join(map(str, outside))}: not among the seeds this run makes "
                         f"({first_seed}-{first_seed + n_seeds - 1}); raise --seeds or pick seeds from that range")
    trajectory_every = positive_int(trajectory_every, "trajectory_every")
    return [DropSpec(Scene(n_particles, h, seed, t_max, exclusion), method, control, snapshot_dt, detector, bool(sensitivity),
                     precision, keep_snapshots=seed < snapshot_seeds, backend=backend,
                     model=model_for(rung, size, n_particles), sums=sums,
                     trajectory_every=trajectory_every if seed in trajectory_seeds else 0)
            # seed-major: a run cut short leaves whole blocks of seeds over every h/D, not whole h/D rows
            for seed in range(first_seed, first_seed + n_seeds) for h, rung in zip(h_values, models)]


def resolve_model(model: str, h_over_d: float) -> str:
    """The wall rung a drop at h/D runs: `model` itself, or for "auto" the cheapest one the ladder's verdict
    allows there (solvers.ladder.auto_model)."""
    if model == AUTO_MODEL:
        return auto_model(h_over_d)
    return check_wall_model(model)


AUTO_MODEL = "auto"


def start_exclusion(start: str, size: str, n_particles: int) -> float:
    """The initial cloud's minimum centre distance: 0 for the paper's uniform points, 2a for hard spheres
    (their own a, or with hard-I / hard-II that of the named rule's spheres, whatever this drop's model)."""
    if start not in STARTS:
        raise InputError(f"--start must be one of {', '.join(STARTS)}; got {start!r}")
    if start == UNIFORM_START:
        return 0.0
    radius = radius_for(HARD_OF.get(start, size), n_particles)
    if radius is None:
        raise InputError("a hard start needs spheres (a size rule): point forces have no radius to exclude")
    return 2.0 * radius
