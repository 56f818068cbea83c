"""The turning-point diagnostic: the smallest singular value of the scaled Jacobian."""

import math

import numpy as np
import scipy.sparse as sp

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.model.channel import Parabola
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.full import FullProblem, initial_state, smallest_singular_value

from .conftest import GLASS_BEADS


def test_inverse_iteration_equals_the_dense_svd():
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1})
    theta = math.radians(29)
    ic = rh.characteristic_inertial_number(theta)
    prob = FullProblem(Parabola(), rh, theta, 0.09, 0.0, ic, 4, 16, 1e-6, "flux", None)
    x = initial_state(prob, solve_asymptotic(Parabola(), rh, theta, 0.09, ic))
    jac = prob.jacobian(x).tocsc()
    rmax = np.asarray(abs(jac).max(axis=1).todense()).ravel()
    js = (sp.diags(1 / rmax) @ jac @ sp.diags(prob.scales(x))).toarray()
    exact = np.linalg.svd(js, compute_uv=False)[-1]
    est = smallest_singular_value(prob, x, iterations=200)
    assert abs(est - exact) < 1e-6 * exact
