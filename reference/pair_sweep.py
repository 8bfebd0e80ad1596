"""Close pairs by a sweep along the sorted x axis: what solvers.breakup.close_pairs_grid is checked against.

The detector's pair search before the cell grid, kept as its reference: simple enough to be plainly
right (every pair whose axial gap alone is within the link is tested), and it rounds d^2 as the grid does.
"""
from __future__ import annotations

from solvers._jit import kernel


@kernel(fastmath=False)
def close_pairs_sweep(xs, ys, zs, order, r2, pairs, d2):
    """Original indices of the pairs closer than sqrt(r2) (d^2 <= r2) into pairs, in scan order, and each
    pair's d^2 into d2; their count, -1 if it is full.  xs sorted ascending; a row stops where dx^2 alone
    exceeds r2."""
    n = xs.shape[0]
    m = 0
    for k in range(n):
        for j in range(k + 1, n):
            dx = xs[j] - xs[k]
            if dx * dx > r2:
                break
            dy = ys[j] - ys[k]
            dz = zs[j] - zs[k]
            dd = dx * dx + dy * dy + dz * dz
            if dd <= r2:
                if m == pairs.shape[0]:
                    return -1
                pairs[m, 0] = order[k]
                pairs[m, 1] = order[j]
                d2[m] = dd
                m += 1
    return m
