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


@pytest.mark.parametrize("clustering", [0.0, 0.95])
def test_the_jacobian_free_action_matches_a_centred_difference_in_the_edge_columns(clustering):
    """The JFNK steps' action (linear.jfnk_step, dtau = inf so M/dtau drops) along a vector
    that lives in the edge columns' u only (a small vector beside a large state): its step
    moves no unknown by more than 1e-7 of its scale (the old global step 1e-7 (1 + |x|) / |v|
    moved the edge columns too far: 4e-3 relative error at clustering 0.95)."""
    from fvsolver.solvers.full import linear

    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.3})
    ich = rh.characteristic_inertial_number(THETA)
    eps, ny, ns = 0.01, 32, 8
    prob = FullProblem(Parabola(), rh, THETA, eps, 0.0, ich, ns, ny, clustering=clustering)
    x = initial_state(prob, solve_asymptotic(Parabola(), rh, THETA, eps, ich))
    r = prob.residual(x)
    rng = np.random.default_rng(3)
    v = rng.standard_normal(prob.size) * prob.scales(x)
    f = prob.unpack(v)
    u = np.zeros_like(f["u"])
    u[:, [0, 1, -2, -1]] = f["u"][:, [0, 1, -2, -1]]  # u in the two columns at each edge
    v = prob.pack(u, 0 * f["v"], 0 * f["w"], 0 * f["p"], 0 * f["s"], 0.0, 0.0)
    captured = {}

    def spy(op, rhs, **kw):
        captured["op"] = op
        return np.zeros_like(rhs), 0

    gmres, linear.spla.gmres = linear.spla.gmres, spy
    try:
        linear.jfnk_step(prob, prob.mass(), x, r, math.inf, lambda q: q, 1e-4, 5, 0.1)
    finally:
        linear.spla.gmres = gmres
    got = captured["op"].matvec(v)
    h = 1e-6 / float(np.max(np.abs(v) / prob.scales(x)))
    ref = -(prob.residual(x + h * v) - prob.residual(x - h * v)) / (2 * h)
    assert np.linalg.norm(got - ref) / np.linalg.norm(ref) < 1e-4
