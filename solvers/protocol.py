"""The paper's protocol, written once: every default that says "as the paper did" reads it here.

Myłyk et al.: N = 700 point forces, MATLAB ode113 at RelTol 1e-3 / AbsTol 1e-6,
a drop unbroken at T_k = 3920 tau counts as no break-up, and Table IV's eleven
distances from the wall; the experiments' h = 2 mm (h/D = 1.77) is an extra row.
"""
from __future__ import annotations

PAPER_N = 700
PAPER_RTOL, PAPER_ATOL = 1e-3, 1e-6
PAPER_T_MAX = 3920.0  # T_k in tau
PAPER_H = "inf,70,30,10,6.5,5,3.5,2.5,1.5,1,0.75"
EXPERIMENT_H = "1.77"  # the experiments' h = 2 mm (paper, Sec. II): not in the paper's Table IV
