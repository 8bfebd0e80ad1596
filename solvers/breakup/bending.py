"""The bending amplitude: the m = 2, 3 Fourier modes of the body's axial offset about its axis, compiled."""
from __future__ import annotations

import math

import numpy as np

from .._jit import kernel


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


