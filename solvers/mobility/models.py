"""Models as values.  The point-force model, with its wall rungs, cheapest first (the model ladder):

- "none":  free-space Oseen pairs only; the wall is still there (a particle reaching it ends the run) but
           its images are not summed;
- "drift": free-space pairs plus the image field of the whole cloud, linearised once per evaluation at the
           body centre (a uniform velocity and its gradient), O(N) beside the O(N^2) pairs;
- "blake": every pair's image (Blake 1971), the paper's model.

Where there is no wall every rung is the same sum, so a free-space scene always records "blake" (the
default): stores never hold one drop under two names.

One rung up, finite size: `FiniteSize(radius)`, identical spheres of radius a with the Rotne-Prager-Yamakawa
mobility (free space) and its wall correction after Swan & Brady (2007) (pairs.py).  The radius is a
scene parameter, chosen by one of the paper's two rules (SIZE_RULES; paper Sec. III.5):

- model I:  the volume fraction of the real drops, N (d/D)^3 = 0.1, so a = (0.1 / N)^(1/3) D / 2;
- model II: the real particles' mean diameter, d = 25 um in D = 1.13 mm, at every N.

Frame: the point model's velocities are taken in the frame moving with V0 = F / (6 pi eta a) along the
force (the paper's frame, in which point forces do not depend on a).  FiniteSize uses the same frame, so the
two compare directly: the lab velocity of a sphere is its V0-frame velocity plus V0 (-x), V0 / (2 upsilon)
= 5 / (12 N d/D) in D/tau (v0_in_d_per_tau), and in free space its isolated self term is exactly V0.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..validation import InputError

WALL_MODELS = ("none", "drift", "blake")  # cheapest first
DEFAULT_WALL_MODEL = "blake"  # the paper's; `auto` becomes the default only where the verdict supports it

POINT_SIZE = "point"
PAPER_D_MM = 1.13  # the drops' mean initial diameter, mm (paper Sec. III.5)
PAPER_PARTICLE_D_UM = 25.0  # the real particles' mean diameter, um
PAPER_VOLUME_FRACTION = 0.1


def _model_i(n: int) -> float:
    return 0.5 * (PAPER_VOLUME_FRACTION / n) ** (1.0 / 3.0)


def _model_ii(n: int) -> float:
    return 0.5 * PAPER_PARTICLE_D_UM * 1e-3 / PAPER_D_MM


# size name -> radius a/D at N; "point" has none.  The paper's rules, nothing fitted.
SIZE_RULES = {"I": _model_i, "II": _model_ii}
SIZES = (POINT_SIZE, *SIZE_RULES)
MAX_RADIUS = 0.25  # D; the branchless diagonal of the pair sums needs 4 a^2 < 1 D^2, and a drop of N = 1
# spheres this large is no suspension


def check_wall_model(name: str) -> str:
    if name not in WALL_MODELS:
        raise InputError(f"model must be one of {', '.join(WALL_MODELS)}; got {name!r}")
    return name


def check_size(name: str) -> str:
    if name not in SIZES:
        raise InputError(f"size must be one of {', '.join(SIZES)} (the paper's models I and II, or point "
                         f"forces); got {name!r}")
    return name


def radius_for(size: str, n: int) -> float | None:
    """a/D of the spheres of a drop of N under a size rule; None for point forces."""
    size = check_size(size)
    return None if size == POINT_SIZE else SIZE_RULES[size](int(n))


def v0_in_d_per_tau(radius: float, n: int) -> float:
    """V0 = F / (6 pi eta a) in D/tau (tau = D / (2 upsilon), upsilon = 2 N F / (5 pi eta D)): 5 / (24 N a/D)."""
    return 5.0 / (24.0 * n * radius)


@dataclass(frozen=True)
class PointForces:
    """N identical point forces along -x (the paper's model); `images`: the wall rung, one of WALL_MODELS."""

    images: str = DEFAULT_WALL_MODEL

    def __post_init__(self):
        check_wall_model(self.images)

    @property
    def size(self) -> str:
        """The size rule's name, as a drop's settings spell it: point forces have none."""
        return POINT_SIZE


@dataclass(frozen=True)
class FiniteSize:
    """N identical spheres of radius a (in D) with forces along -x: RPY pairs, beside the wall Swan & Brady's
    correction with every pair's image (there is no cheaper wall rung for spheres)."""

    radius: float
    images: str = DEFAULT_WALL_MODEL
    # the paper's rule the radius came from (SIZE_RULES), which a drop's key names; None: a radius of one's own,
    # for a kernel (a drop needs a rule: DropSpec checks that the radius is the rule's at its N)
    rule: str | None = None

    def __post_init__(self):
        a = float(self.radius)
        if not 0.0 < a <= MAX_RADIUS:
            raise InputError(f"radius must be in (0, {MAX_RADIUS:g}] D; got {self.radius!r}")
        if self.images != DEFAULT_WALL_MODEL:
            raise InputError(f"finite-size spheres sum every image (model {DEFAULT_WALL_MODEL!r}); got "
                             f"{self.images!r}")
        if self.rule is not None and self.rule not in SIZE_RULES:
            raise InputError(f"size rule must be one of {', '.join(SIZE_RULES)}; got {self.rule!r}")
        object.__setattr__(self, "radius", a)

    @classmethod
    def of_rule(cls, rule: str, n: int) -> "FiniteSize":
        """The spheres of one of the paper's radius rules for a drop of N."""
        if rule not in SIZE_RULES:
            raise InputError(f"size rule must be one of {', '.join(SIZE_RULES)}; got {rule!r}")
        return cls(SIZE_RULES[rule](int(n)), rule=rule)

    @property
    def size(self) -> str | None:
        return self.rule


POINT_FORCES = PointForces()
