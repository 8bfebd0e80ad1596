"""Break-up detection on position snapshots: an explicit algorithm for the paper's event.

The package by job: parameters (the declared values), clusters (fragments), bending (the amplitude), detector
(the rule), variants (the one-parameter variants run beside it).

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

# the package's face: every name its users import, from the module that does that job
from .bending import BEND_MIN_PARTICLES, BEND_MIN_PIVOT, _bend_fit, bending_amplitude, body_centroid
from .clusters import (CELL_SLACK, SnapshotGeometry, close_pairs_grid, clusters, component_labels, fragments,
                       nearest_median, nearest_sq)
from .detector import BreakupDetector, Outcome, Snapshot
from .parameters import (BEND, BEND_NOISE_SQRT_N, CONFIRM_TIME, LINK, MAX_GAP, MIN_FRAGMENT, MIN_VALID_N, PATH_DT,
                         PRE_ONSET, SNAPSHOT_DT, VALID_BODY_FRACTION, DetectorParameters)
from .variants import VARIANT_MARGIN, VARIANTS, DetectorBank, variant_parameters

__all__ = ["BEND_MIN_PARTICLES", "BEND_MIN_PIVOT", "bending_amplitude", "body_centroid", "CELL_SLACK",
           "SnapshotGeometry", "close_pairs_grid", "clusters", "component_labels", "fragments", "nearest_median",
           "nearest_sq",
           "BreakupDetector", "Outcome", "Snapshot", "BEND", "BEND_NOISE_SQRT_N", "CONFIRM_TIME", "LINK", "MAX_GAP",
           "MIN_FRAGMENT", "MIN_VALID_N", "PATH_DT", "PRE_ONSET", "SNAPSHOT_DT", "VALID_BODY_FRACTION",
           "DetectorParameters", "VARIANT_MARGIN", "VARIANTS", "DetectorBank", "variant_parameters"]
