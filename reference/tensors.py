"""Dense, plainly written Oseen and Blake tensors as 3x3 blocks (any force direction).

Written from Blake (1971), J. Fluid Mech. 44, 597, independently of the fast
kernels in `solvers.kernels`: the image system is built from its parts
(Stokeslet, Stokeslet doublet, source doublet) with the reflection
M = diag(1, 1, -1), for all j, including forces normal to the wall.

All tensors here are multiplied by 8*pi*eta: u_i = T_ij F_j / (8 pi eta).
Lengths in any unit; the wall is z = 0.
"""
from __future__ import annotations

import numpy as np

REFLECT = np.diag([1.0, 1.0, -1.0])


def oseen(r: np.ndarray) -> np.ndarray:
    """8*pi*eta * Oseen tensor at separation r (3,): I/r + r r / r^3."""
    r = np.asarray(r, dtype=float)
    d = np.linalg.norm(r)
    return np.eye(3) / d + np.outer(r, r) / d**3


def _grad_oseen(R: np.ndarray) -> np.ndarray:
    """d/dR_k of G_ij(R), returned as array [i, j, k]."""
    d = np.linalg.norm(R)
    eye = np.eye(3)
    # d(delta_ij/R)/dR_k = -delta_ij R_k / R^3
    # d(R_i R_j / R^3)/dR_k = (delta_ik R_j + delta_jk R_i)/R^3 - 3 R_i R_j R_k / R^5
    return (
        -np.einsum("ij,k->ijk", eye, R) / d**3
        + (np.einsum("ik,j->ijk", eye, R) + np.einsum("jk,i->ijk", eye, R)) / d**3
        - 3.0 * np.einsum("i,j,k->ijk", R, R, R) / d**5
    )


def _grad_source_dipole(R: np.ndarray) -> np.ndarray:
    """d/dR_k of R_i / R^3, returned as array [i, k]."""
    d = np.linalg.norm(R)
    return np.eye(3) / d**3 - 3.0 * np.outer(R, R) / d**5


def blake_image(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Image part (times 8*pi*eta) at field point x of a Stokeslet at y above z = 0.

    Blake's solution: u_i = F_j/(8 pi eta) [G_ij(r) - G_ij(R)
        + 2h M_jk d/dR_k ( h R_i/R^3 - G_i3(R) )],  R = x - y', y' = (y1, y2, -h).
    Returned block B[i, j] so that the full wall tensor is oseen(x - y) + B.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    h = y[2]
    R = x - y * np.array([1.0, 1.0, -1.0])
    g = oseen(R)
    dG = _grad_oseen(R)  # [i, j, k]
    dS = _grad_source_dipole(R)  # [i, k]
    # bracket_i,k = d/dR_k ( h R_i / R^3 - G_i3(R) )
    bracket = h * dS - dG[:, 2, :]
    # term[i, j] = 2h * sum_k M_jk * bracket[i, k]
    term = 2.0 * h * bracket @ REFLECT.T
    return -g + term


def blake(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Full wall-bounded Green tensor (times 8*pi*eta), x != y."""
    return oseen(np.asarray(x, float) - np.asarray(y, float)) + blake_image(x, y)


def mobility_blocks(positions: np.ndarray, wall: bool) -> np.ndarray:
    """Dense (N, N, 3, 3) array of blocks T[a, b] (times 8*pi*eta), moving frame.

    Off-diagonal: Oseen plus (with a wall) image; diagonal: the wall self term
    only (zero in free space), as in the paper's eq. for v_alpha.
    """
    pos = np.asarray(positions, dtype=float)
    n = len(pos)
    out = np.zeros((n, n, 3, 3))
    for a in range(n):
        for b in range(n):
            if a != b:
                out[a, b] = oseen(pos[a] - pos[b])
            if wall:
                out[a, b] += blake_image(pos[a], pos[b])
    return out


def velocities(positions: np.ndarray, forces: np.ndarray, wall: bool, eta: float = 1.0) -> np.ndarray:
    """u_a = sum_b T[a, b] . F_b / (8 pi eta) for per-particle forces (N, 3)."""
    blocks = mobility_blocks(positions, wall)
    forces = np.broadcast_to(np.asarray(forces, dtype=float), (len(blocks), 3))
    return np.einsum("abij,bj->ai", blocks, forces) / (8.0 * np.pi * eta)


def drop_velocities(positions: np.ndarray, wall: bool) -> np.ndarray:
    """Dimensionless drop velocities (D/tau), force -x on every particle: 5/(32N) units."""
    n = len(positions)
    blocks = mobility_blocks(positions, wall)
    return -(5.0 / (32.0 * n)) * blocks[:, :, :, 0].sum(axis=1)
