"""The residual kernel with reused work arrays gives the residual of fresh ones, bit for bit."""

import math

import numpy as np
import pytest

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.kernels import full as kfull
from fvsolver.model.channel import Polynomial
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.full import FullProblem, initial_state

from .conftest import GLASS_BEADS


@pytest.mark.parametrize("n1, froude, control", [
    ({"law": "linear", "a": 0.08, "b": 0.02}, 1.5, 0), (0.0, 0.0, 1)])
def test_residual_into_with_dirty_work_arrays_is_the_fresh_residual(rng, n1, froude, control):
    # the kernel does not zero its work arrays: every entry it reads, it wrote first (here
    # NaN-filled work arrays would show otherwise), with every term on and with N1 = Fr = 0
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": n1, "N2": -0.1})
    theta = math.radians(29.0)
    ich = rh.characteristic_inertial_number(theta)
    channel = Polynomial([0.0, 0.3, 4.0, 1.0])
    asym = solve_asymptotic(channel, rh, theta, 0.1, ich)
    n, ny = 5, 7
    prob = FullProblem(channel, rh, theta, 0.1, froude, ich, n, ny, delta=1e-3,
                       control="area" if control else "flux", area=0.3 if control else None)
    x0 = initial_state(prob, asym)
    work = np.full((kfull.WORK_PLANES, 2 * n + 1, 2 * ny + 1), np.nan)
    small = np.full((kfull.WORK_ROWS, 2 * ny + 1), np.nan)
    for _ in range(3):  # NaN first, then the previous state's leftovers
        x = x0 * (1 + 0.01 * rng.standard_normal(x0.size))
        f = prob.unpack(x)
        b_f, by_f = prob.lattice_columns(f["yl"], f["yr"])
        outs = []
        for into in (False, True):
            rx, ry, rz, rc = (np.empty((n, ny)), np.empty((n, ny - 1)), np.empty((n, ny)),
                              np.empty((n, ny)))
            edges = np.empty(2)
            args = (f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"], b_f, by_f,
                    prob.xi_lattice,
                    prob.epsilon, prob.tan_theta, prob.fr2, *prob.laws, prob.I_char,
                    prob.delta, prob.has_n1, control, 0.3, rx, ry, rz, rc, edges)
            q = kfull.residual_into(*args, work, small) if into else kfull.residual(*args)
            outs.append((q, rx, ry, rz, rc, edges))
        assert outs[0][0] == outs[1][0]
        for a, b in zip(outs[0][1:], outs[1][1:]):
            assert np.all(np.isfinite(a))
            np.testing.assert_array_equal(a, b)
        # and the problem's own (cached) work arrays give the same blocks
        blocks = prob.blocks(x)
        np.testing.assert_array_equal(blocks["x"], outs[0][1])
        np.testing.assert_array_equal(blocks["z"], outs[0][3])
