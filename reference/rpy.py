"""Dense, plainly written mobility of identical spheres (radius a): Rotne-Prager-Yamakawa in free space and
beside a no-slip wall after Swan & Brady (2007), as full 3x3 blocks for any force direction.

Written from the papers, separately from the fast kernels (solvers/mobility/pairs.py), and in the other
form: Swan & Brady's own variables (lengths in units of a, tensors times 8 pi eta a, their coefficients
f1..f5 of every component), where the kernels write the x-column only, in D, as Blake's image plus its
a^2 and a^4 terms.  Sources:

- free space: Rotne & Prager (1969), J. Chem. Phys. 50, 4831, eqs. (12) and (15); Yamakawa (1970),
  J. Chem. Phys. 53, 436.  For r >= 2a
      8 pi eta M = [(1 + 2a^2/(3r^2)) I + (1 - 2a^2/r^2) rr/r^2] / r,
  for r < 2a  (4/(3a)) [(1 - 9r/(32a)) I + (3/(32a)) rr/r];  self 4/(3a) I.
- wall z = 0: Swan & Brady (2007), Phys. Fluids 19, 113306, Appendix A: the self term
      (4/(3a)) [I - (9/16 x - 1/8 x^3 + 1/16 x^5)(I - zz) - (9/8 x - 1/2 x^3 + 1/8 x^5) zz],  x = a/h,
  and the pair correction in R = r_a - r_b', r_b' the image point, e = R/|R|, h_hat = h_b / R_z.
- a sphere nearer the wall than a: heights lifted to a and rows and columns damped by h/a (Usabiaga et
  al. 2016, J. Comput. Phys. 325, 180).

All blocks are times 8 pi eta; lengths in D.  The V0 frame (solvers/mobility/models.py): the velocities
returned by drop_velocities subtract each sphere's isolated Stokes velocity 4/(3a) (times the force),
as the kernels do.
"""
from __future__ import annotations

import numpy as np


def rpy_free(r: np.ndarray, a: float) -> np.ndarray:
    """8 pi eta times the free-space RPY block at separation r != 0 (any r, overlap form inside 2a)."""
    r = np.asarray(r, dtype=float)
    d = float(np.linalg.norm(r))
    rr = np.outer(r, r) / d**2
    if d >= 2.0 * a:
        return ((1.0 + 2.0 * a**2 / (3.0 * d**2)) * np.eye(3) + (1.0 - 2.0 * a**2 / d**2) * rr) / d
    return 4.0 / (3.0 * a) * ((1.0 - 9.0 * d / (32.0 * a)) * np.eye(3) + 3.0 * d / (32.0 * a) * rr)


def wall_self(h: float, a: float) -> np.ndarray:
    """8 pi eta times the self mobility at height h >= a, Stokes term included."""
    x = a / h
    par = 1.0 - 9.0 / 16.0 * x + x**3 / 8.0 - x**5 / 16.0
    nor = 1.0 - 9.0 / 8.0 * x + x**3 / 2.0 - x**5 / 8.0
    return 4.0 / (3.0 * a) * np.diag([par, par, nor])


def wall_pair_correction(ra: np.ndarray, rb: np.ndarray, a: float) -> np.ndarray:
    """8 pi eta times Swan & Brady's wall correction to the pair block (velocity at ra, force at rb)."""
    R = (np.asarray(ra, float) - np.asarray(rb, float) * [1.0, 1.0, -1.0]) / a  # in units of a
    hb = rb[2] / a
    d = float(np.linalg.norm(R))
    e = R / d
    ez = e[2]
    hh = hb / R[2]
    f1 = -(3.0 * (1.0 + 2.0 * hh * (1.0 - hh) * ez**2) / d + 2.0 * (1.0 - 3.0 * ez**2) / d**3
           - 2.0 * (1.0 - 5.0 * ez**2) / d**5) / 3.0
    f2 = -(3.0 * (1.0 - 6.0 * hh * (1.0 - hh) * ez**2) / d - 6.0 * (1.0 - 5.0 * ez**2) / d**3
           + 10.0 * (1.0 - 7.0 * ez**2) / d**5) / 3.0
    f3 = ez * (3.0 * hh * (1.0 - 6.0 * (1.0 - hh) * ez**2) / d - 6.0 * (1.0 - 5.0 * ez**2) / d**3
               + 10.0 * (2.0 - 7.0 * ez**2) / d**5) * 2.0 / 3.0
    f4 = ez * (3.0 * hh / d - 10.0 / d**5) * 2.0 / 3.0
    f5 = -(3.0 * hh**2 * ez**2 / d + 3.0 * ez**2 / d**3 + (2.0 - 15.0 * ez**2) / d**5) * 4.0 / 3.0
    m = f1 * np.eye(3) + f2 * np.outer(e, e)
    zhat = np.array([0.0, 0.0, 1.0])
    m += f3 * np.outer(e, zhat)  # M_i3 += f3 e_i
    m += f4 * np.outer(zhat, e)  # M_3j += f4 e_j
    m[2, 2] += f5
    return m / a  # from units of 8 pi eta a to 8 pi eta, lengths in D


def mobility_blocks(positions: np.ndarray, a: float, wall: bool) -> np.ndarray:
    """Dense (N, N, 3, 3) blocks times 8 pi eta, Stokes self terms included, lab frame."""
    pos = np.array(positions, dtype=float)
    n = len(pos)
    damp = np.ones(n)
    if wall:
        damp = np.minimum(pos[:, 2] / a, 1.0)
        pos[:, 2] = np.maximum(pos[:, 2], a)
    out = np.zeros((n, n, 3, 3))
    for i in range(n):
        for j in range(n):
            if i == j:
                out[i, j] = wall_self(pos[i, 2], a) if wall else 4.0 / (3.0 * a) * np.eye(3)
            else:
                out[i, j] = rpy_free(pos[i] - pos[j], a)
                if wall:
                    out[i, j] += wall_pair_correction(pos[i], pos[j], a)
            out[i, j] *= damp[i] * damp[j]
    return out


def dense_matrix(positions: np.ndarray, a: float, wall: bool) -> np.ndarray:
    """The (3N, 3N) mobility matrix (times 8 pi eta)."""
    b = mobility_blocks(positions, a, wall)
    n = len(b)
    return b.transpose(0, 2, 1, 3).reshape(3 * n, 3 * n)


def drop_velocities(positions: np.ndarray, a: float, wall: bool) -> np.ndarray:
    """Dimensionless V0-frame velocities (D/tau) of N spheres, force -x on each: 5/(32 N) units."""
    n = len(positions)
    u = mobility_blocks(positions, a, wall)[:, :, :, 0].sum(axis=1)
    u[:, 0] -= 4.0 / (3.0 * a)
    return -(5.0 / (32.0 * n)) * u
