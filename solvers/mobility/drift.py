"""The "drift" rung: the wall's image field of the whole cloud, linearised at the body centre, O(N).

Far from the wall every image lies at about 2h from the drop, so the field the images make over the drop is
smooth on the scale h.  Summed exactly at the centre c and at c +- delta e_k (seven points, 7N image terms),
it gives a uniform velocity U and its gradient G (central differences); particle a then gets
U + G (r_a - c) on top of its free-space pair sum.  The neglected curvature is O((r_a - c)^2 / h^2) of the
image field, itself O(D/h) of the drop's speed (results/model_ladder.md states and checks the bound).

The centre is the coordinate-wise median, not the mean: the median stays in the body when a tail of shed
particles stretches over hundreds of D (it needs only that the body holds half the particles), and it costs
a partition, O(N), in a buffer owned here.
"""
from __future__ import annotations

import numpy as np

from .._jit import kernel
from .pairs import image_x

STEP = 1e-3  # delta / the centre's height: truncation (delta / 2h)^2 ~ 3e-7, rounding eps * h / delta ~ 1e-13


@kernel()
def image_field(pos, px, py, pz, scale):
    """scale * sum_b image_b(p) . x_hat: the velocity all images make at the point p (float64)."""
    ux = 0.0
    uy = 0.0
    uz = 0.0
    for b in range(pos.shape[0]):
        h = pos[b, 2]
        dx = px - pos[b, 0]
        dy = py - pos[b, 1]
        rz = pz + h
        ix, iy, iz = image_x(dx, dy, rz, h, 1.0 / np.sqrt(dx * dx + dy * dy + rz * rz))
        ux += ix
        uy += iy
        uz += iz
    return scale * ux, scale * uy, scale * uz


@kernel()
def add_linearised_images(pos, c, scale, field, out):
    """out[a] += U + G (r_a - c); field (4, 3) scratch: U, then the gradient's columns d/dx_k."""
    delta = STEP * c[2]
    field[0, 0], field[0, 1], field[0, 2] = image_field(pos, c[0], c[1], c[2], scale)
    for k in range(3):
        p = c  # shifted one coordinate at a time and restored below: no copy
        ck = p[k]
        p[k] = ck + delta
        fx, fy, fz = image_field(pos, p[0], p[1], p[2], scale)
        p[k] = ck - delta
        bx, by, bz = image_field(pos, p[0], p[1], p[2], scale)
        p[k] = ck
        inv = 0.5 / delta
        field[k + 1, 0] = (fx - bx) * inv
        field[k + 1, 1] = (fy - by) * inv
        field[k + 1, 2] = (fz - bz) * inv
    for a in range(pos.shape[0]):
        rx = pos[a, 0] - c[0]
        ry = pos[a, 1] - c[1]
        rz = pos[a, 2] - c[2]
        for i in range(3):
            out[a, i] += field[0, i] + field[1, i] * rx + field[2, i] * ry + field[3, i] * rz


class DriftSum:
    """Free-space pairs from a backend's sum, plus the linearised image field (on the host, float64)."""

    def __init__(self, free, scale: float):
        self.free, self.n, self.scale = free, free.n, float(scale)
        self.backend, self.precision = free.backend, free.precision
        self.sorted = np.empty((3, self.n))
        self.centre = np.empty(3)
        self.field = np.empty((4, 3))
        self.mid = (self.n - 1) // 2, self.n // 2  # the median's ranks (one, or two to average)

    def body_centre(self, p: np.ndarray) -> np.ndarray:
        s = self.sorted
        np.copyto(s, p.T)
        s.partition(self.mid, axis=1)
        np.add(s[:, self.mid[0]], s[:, self.mid[1]], out=self.centre)
        self.centre *= 0.5
        return self.centre

    def __call__(self, pos: np.ndarray, out: np.ndarray) -> np.ndarray:
        p = pos.reshape(self.n, 3)
        self.free(pos, out)
        add_linearised_images(p, self.body_centre(p), self.scale, self.field, out.reshape(self.n, 3))
        return out
