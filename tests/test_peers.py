"""Independent implementations agree with ours."""
from __future__ import annotations

import numpy as np
import pytest

from reference import peers
from solvers.report import paper
from solvers import kernels
from solvers.scene import ball_points


@pytest.mark.parametrize("wall", [False, True])
def test_numpy_peer_equals_kernel(wall):
    p = ball_points(300, 7, (0.0, 0.0, 1.0))
    ours = kernels.velocities(p, wall)
    assert np.abs(peers.numpy_velocities(p, wall) - ours).max() <= 1e-13 * np.abs(ours).max()


@pytest.mark.parametrize("wall", [False, True])
def test_pystokes_agrees_at_small_radius(wall):
    pytest.importorskip("pystokes")
    p = ball_points(700, 8, (0.0, 0.0, 1.0))
    ours = kernels.velocities(p, wall)
    theirs = peers.PystokesDrop(700, wall, radius=1e-4)(p)
    # finite-size (Rotne-Prager) terms ~ b^2/r^2: 1e-4 relative overall, more at the closest pairs
    assert np.linalg.norm(theirs - ours) <= 1e-4 * np.linalg.norm(ours)
    assert np.abs(theirs - ours).max() <= 1e-3 * np.abs(ours).max()


def test_paper_tables_load():
    t3, t4 = paper.table("III"), paper.table("IV")
    assert len(t3) == len(t4) == 11
    assert (t3[["breakup_2", "breakup_3", "no_breakup"]].sum(axis=1) == t3["total"]).all()
    assert t3["total"].sum() == 330
    with pytest.raises(ValueError, match="table must be one of"):
        paper.table("V")
