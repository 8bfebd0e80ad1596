"""The bending amplitude by NumPy's SVD least squares: what solvers.breakup's compiled fit is checked against.

This is the detector's original implementation (np.linalg.lstsq on the seven-column Fourier basis), kept
as the dense reference: slower, but rank-revealing, so it also answers where the normal equations the
compiled fit solves would be unsafe.
"""
from __future__ import annotations

import math

import numpy as np


def bending_amplitude_lstsq(body: np.ndarray) -> float:
    """Largest m = 2, 3 Fourier mode of the axial offset x(phi), over the residual axial scatter."""
    if len(body) < 8:
        return 0.0
    rel = body - body.mean(axis=0)
    phi = np.arctan2(rel[:, 2], rel[:, 1])
    basis = np.stack([np.ones_like(phi), np.cos(phi), np.sin(phi), np.cos(2 * phi), np.sin(2 * phi),
                      np.cos(3 * phi), np.sin(3 * phi)], axis=1)
    coef, *_ = np.linalg.lstsq(basis, rel[:, 0], rcond=None)
    thickness = float(np.sqrt(np.mean((rel[:, 0] - basis @ coef) ** 2)))
    if thickness == 0.0:
        return 0.0
    return max(math.hypot(coef[3], coef[4]), math.hypot(coef[5], coef[6])) / thickness
