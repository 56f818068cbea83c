"""The coloured Jacobian in the thin columns next to the contact lines (clustered columns):
its u columns there agree with a centred difference of the residual (docs/robustness.md).
With the old global u step (1e-7 max(1, max|u|)) the surface cell of the edge column saw a
change of u_z comparable to |D| there, and the forward difference was wrong by ~1 %
(at 128 x 32 the Newton direction from it was not a descent direction)."""

import math

import numpy as np
import pytest

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.model.channel import Parabola
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.full import FullProblem, initial_state

from .conftest import GLASS_BEADS

THETA = math.radians(29.0)


@pytest.mark.parametrize("clustering", [0.0, 0.95])
def test_edge_u_columns_match_a_centred_difference(clustering):
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.3})
    ich = rh.characteristic_inertial_number(THETA)
    eps, ny, ns = 0.01, 32, 8
    prob = FullProblem(Parabola(), rh, THETA, eps, 0.0, ich, ns, ny, clustering=clustering)
    x = initial_state(prob, solve_asymptotic(Parabola(), rh, THETA, eps, ich))
    r = prob.residual(x)
    jac = prob.jacobian(x, r).tocsc()
    a = prob.offsets["u"][0]
    worst = 0.0
    for k in range(ns):
        for j in (0, 1, ny - 2, ny - 1):  # the two columns next to each contact line
            c = a + k * ny + j
            h = 1e-10  # centred: truncation O(h^2), far below the tolerance
            e = np.zeros(prob.size)
            e[c] = h
            ref = (prob.residual(x + e) - prob.residual(x - e)) / (2 * h)
            got = jac[:, c].toarray().ravel()
            worst = max(worst, np.linalg.norm(got - ref) / np.linalg.norm(ref))
    assert worst < 1e-4
