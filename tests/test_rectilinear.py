"""The exact rectilinear state (N2 = 0) on the terrain-following grid
(fvsolver.verification.rectilinear.solver).

Ladder: the pressure closure makes the state exact (sigma_yy = sigma_zz = -(s - z),
sigma_yz = 0); the coloured Jacobian equals the dense one; a manufactured solution converges
at second order; eps -> 0 gives the Bagnold columns exactly; the asymptotic limit; grid
convergence; flux, symmetry and reflection; an asymmetric channel.
"""

import math

import numpy as np
import pytest

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.errors import PhysicsError, SolverError
from fvsolver.kernels.stress import XY, XZ, YY, YZ, ZZ
from fvsolver.model.channel import Parabola, Polynomial
from fvsolver.model.rheology import make_rheology
from fvsolver.model.stress import stress_reference, velocity_gradient
from fvsolver.solvers.column import solve_column
from fvsolver.verification.rectilinear.grid import TerrainGrid
from fvsolver.verification.rectilinear.kernels import face_pressure, face_stresses, normal_stresses
from fvsolver.verification.rectilinear.solver import (
    Problem,
    jacobian_fd,
    max_inertial_number,
    newton,
    residual,
    solve_rectilinear,
)

from .conftest import GLASS_BEADS

THETA = math.radians(29.0)
ASYMMETRIC = [0, 0.5, 4, 1]


@pytest.fixture(scope="module")
def rheology():
    return make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": 0.0})


def _slope(x, y):
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


# ---- the pressure closure: the state is exact --------------------------------------------
@pytest.mark.parametrize("n1", [0.1, {"law": "linear", "a": 0.05, "b": 0.2}])
@pytest.mark.parametrize("delta", [0.0, 0.05])
def test_face_pressure_makes_the_rectilinear_state_exact(n1, delta, rng):
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": n1, "N2": 0.0})
    eps, i_char = 0.2, 0.5
    k = 40
    uy, uz = rng.normal(size=k), rng.normal(size=k)
    m = rng.uniform(0.01, 2.0, k)
    full = np.empty((k, 6))
    normal_stresses(uy, uz, m, eps, *rh.kernel_args(), i_char, delta, full)
    sxy, sxz, pf = np.empty(k), np.empty(k), np.empty(k)
    face_stresses(uy, uz, m, eps, *rh.kernel_args(), i_char, delta, sxy, sxz, pf)
    np.testing.assert_allclose(full[:, ZZ], -m, rtol=1e-13)
    np.testing.assert_allclose(full[:, YY], -m, rtol=1e-13)
    np.testing.assert_allclose(full[:, YZ], 0.0, atol=1e-14)
    np.testing.assert_array_equal(sxy, full[:, XY])
    np.testing.assert_array_equal(sxz, full[:, XZ])
    for i in range(k):  # the NumPy reference stress at the same pressure
        ref, _ = stress_reference(velocity_gradient(uy[i], uz[i], 0, 0, 0, 0, eps),
                                  np.zeros((3, 3)), pf[i], rh, i_char, delta)
        np.testing.assert_allclose([ref[0, 1], ref[0, 2], ref[2, 2]],
                                   [sxy[i], sxz[i], -m[i]], rtol=1e-12, atol=1e-14)
        g2 = eps**2 * uy[i] ** 2 + uz[i] ** 2
        assert face_pressure(g2, m[i], rh.N1.code, rh.N1.packed, i_char, delta) == pf[i]


def test_coloured_jacobian_equals_dense_finite_differences(rheology, rng):
    g = TerrainGrid(Polynomial(ASYMMETRIC), 1.0, 7, 5)
    prob = Problem(g, rheology, THETA, 0.2, rheology.characteristic_inertial_number(THETA))
    u = np.cumsum(rng.uniform(0.1, 0.3, g.shape), axis=0) * g.h[None, :] ** 1.5
    sparse = jacobian_fd(prob, u).toarray()
    r0 = residual(prob, u).ravel()
    dense = np.empty_like(sparse)
    step = 1e-7 * (np.abs(u) + 1e-3 * np.max(np.abs(u)))
    for c in range(u.size):
        du = np.zeros(u.size)
        du[c] = step.ravel()[c]
        dense[:, c] = (residual(prob, u + du.reshape(u.shape)).ravel() - r0) / du[c]
    np.testing.assert_allclose(sparse, dense, rtol=1e-12, atol=1e-12 * np.max(np.abs(dense)))
    assert np.count_nonzero(dense) == np.count_nonzero(sparse) <= 9 * u.size


# ---- manufactured solution (linear law: the lateral, metric and edge terms) -----------
def _manufactured(channel, grid, eps, k):
    """u = (1 + y)(h^2 - (s - z)^2) for mu1 = I (viscosity k sqrt(s - z), k = I_char/sqrt C).

    Source f = sqrt(s - z) [3 k phi - eps^2 k (4 phi' h h_y + 2 phi (h_y^2 + h h_yy))],
    phi = 1 + y (checked with sympy), averaged exactly over each cell in sigma.
    """
    y = np.broadcast_to(grid.y, grid.shape)
    h = grid.level - channel.b(y)
    hy, hyy = -channel.b_y(y), -channel.b_yy(y)
    phi = 1 + y
    u = phi * (h**2 - (grid.level - grid.z) ** 2)
    lo = (1 - grid.sigma_faces[:-1])[:, None]
    hi = (1 - grid.sigma_faces[1:])[:, None]
    sqrt_m = np.sqrt(h) * (2 / 3) * (lo**1.5 - hi**1.5) / grid.dsigma
    f = sqrt_m * (3 * k * phi - eps**2 * k * (4 * h * hy + 2 * phi * (hy**2 + h * hyy)))
    return u, f


@pytest.mark.parametrize("shape,eps", [("parabola", 0.3), ("asymmetric", 0.1)])
def test_manufactured_solution_converges_at_second_order(shape, eps):
    rh = make_rheology({"mu1": {"law": "linear", "a": 0.0, "b": 1.0}, "N1": 0.1, "N2": 0.0})
    channel = Parabola() if shape == "parabola" else Polynomial(ASYMMETRIC)
    k = 1.0 / math.sqrt(1 + 0.1 / 3)
    errors = []
    for ny in (16, 32, 64):
        g = TerrainGrid(channel, 1.0, ny, ny // 2)
        exact, f = _manufactured(channel, g, eps, k)
        prob = Problem(g, rh, THETA, eps, 1.0, source=f)
        u, _, rn, _ = newton(prob, 0.8 * exact + 0.01 * exact.max(), tol=1e-11)
        assert rn < 1e-11
        errors.append(np.sqrt(np.mean((u - exact) ** 2)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.9), orders


# ---- eps -> 0: the Bagnold columns -------------------------------------------------------
def test_flat_bed_limit_is_the_bagnold_column_in_every_column(rheology):
    """At eps = 1e-4 each column is the 1-D solve_column profile scaled by h^(3/2).

    With p ~ h and u_z = u_sigma/h, u = h^(3/2) U(sigma) leaves I and the column equation
    independent of h, also discretely: the only difference is the O(eps^2) lateral stress.
    """
    asym = solve_asymptotic(Parabola(), rheology, THETA, 1e-4)
    ny, ns = 32, 16
    sol = solve_rectilinear(Parabola(), rheology, THETA, 1e-4, ny=ny, nsigma=ns,
                            fill_level=asym.fill_level)
    col = solve_column(rheology, THETA, asym.I_char, ns)
    scaled = sol.grid.h[None, :] ** 1.5 * col.u[:, None]
    assert np.max(np.abs(sol.u - scaled)) < 1e-6 * np.max(sol.u)
    # and with the flux closure, u0 of (4.16) and the fill level to discretisation accuracy
    errs, fills = [], []
    for ny, ns in ((32, 16), (64, 32)):
        sol = solve_rectilinear(Parabola(), rheology, THETA, 1e-4, ny=ny, nsigma=ns)
        u0 = asym.u0(np.broadcast_to(sol.y, sol.z.shape), sol.z)
        errs.append(np.sqrt(np.mean((sol.u - u0) ** 2)))
        fills.append(abs(sol.fill_level - asym.fill_level))
    assert errs[1] < 1e-4 and fills[1] < 3e-4
    assert math.log2(errs[0] / errs[1]) > 1.7 and math.log2(fills[0] / fills[1]) > 1.7


# ---- the asymptotic limit ----------------------------------------------------------------
def _asymptotic_errors(rheology, epsilons, ny=96, nsigma=48):
    errs = []
    for eps in epsilons:
        sol = solve_rectilinear(Parabola(), rheology, THETA, eps, ny=ny, nsigma=nsigma)
        asym = solve_asymptotic(Parabola(), rheology, THETA, eps)
        u0 = asym.u0(np.broadcast_to(sol.y, sol.z.shape), sol.z)
        errs.append(np.sqrt(np.mean((sol.u - u0) ** 2)))
    return np.array(errs)


def test_asymptotic_limit_error_falls_like_eps_squared(rheology):
    """L2 |u - u0| ~ eps^2 as eps -> 0 (measured slope 2.02 over eps = 0.0025 ... 0.01).

    Grid error on 96 x 48 (~4e-5) is below the smallest difference (2.8e-4).
    """
    eps = np.array([0.0025, 0.005, 0.01])
    errs = _asymptotic_errors(rheology, eps)
    assert abs(_slope(eps, errs) - 2.0) < 0.1, errs


def test_asymptotic_range_of_the_paper_is_not_yet_asymptotic(rheology):
    """Over eps = 0.05 ... 0.2 the measured slope is 1.23, not 2 (a measured number).

    The expansion parameter is eps |b_y| at the contact lines (|b_y| ~ 5 on this parabola at
    b_c ~ 1.55-1.9), i.e. 0.25 ... 1 here. The local slope falls steadily from 2 as eps grows
    and the fill level rises by 0.03 ... 0.39. This records that; it is not the eps^2 check.
    """
    eps = np.array([0.05, 0.1, 0.2])
    errs = _asymptotic_errors(rheology, eps, ny=64, nsigma=32)
    slope = _slope(eps, errs)
    assert 1.1 < slope < 1.4, (slope, errs)
    local = np.diff(np.log(errs)) / np.diff(np.log(eps))
    assert local[0] > local[1]


# ---- grid convergence --------------------------------------------------------------------
def _restrict(u, f):
    n, m = u.shape
    return u.reshape(n // f, f, m // f, f).mean(axis=(1, 3))


def test_grid_convergence_at_eps_0p1(rheology):
    """Observed L2 order against a 256 x 128 solution, fixed fill level (1.47, 1.53, 1.75).

    The Bagnold-type profile has u_zz ~ (s - z)^(-1/2) at the surface and u ~ xi^(3/2) at the
    contact lines, so the order approaches 2 only on fine grids (the smooth manufactured
    solution gives 2.0).
    """
    level = 1.66
    ref = solve_rectilinear(Parabola(), rheology, THETA, 0.1, ny=256, nsigma=128,
                            fill_level=level)
    errs = []
    for ny in (16, 32, 64):
        sol = solve_rectilinear(Parabola(), rheology, THETA, 0.1, ny=ny, nsigma=ny // 2,
                                fill_level=level)
        errs.append(np.sqrt(np.mean((sol.u - _restrict(ref.u, 256 // ny)) ** 2)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 1.4) and orders[-1] > orders[0], orders


# ---- flux, symmetry, reflection, asymmetric channel --------------------------------------
def test_flux_closure_and_symmetry(rheology):
    sol = solve_rectilinear(Parabola(), rheology, THETA, 0.1, ny=32, nsigma=16)
    assert abs(sol.flux - 1.0) < 1e-10
    assert abs(sol.grid.integrate(sol.u) - 1.0) < 1e-10
    assert sol.residual < 1e-10
    assert abs(sol.y_left + sol.y_right) < 1e-12
    np.testing.assert_allclose(sol.u[:, ::-1], sol.u, rtol=0, atol=1e-9 * sol.u.max())


def test_asymmetric_channel_and_its_reflection(rheology):
    sol = solve_rectilinear(Polynomial(ASYMMETRIC), rheology, THETA, 0.1, ny=32, nsigma=16)
    assert sol.residual < 1e-10 and abs(sol.flux - 1.0) < 1e-10
    ch = Polynomial(ASYMMETRIC)
    assert abs(float(ch.b(sol.y_left)) - sol.fill_level) < 1e-12
    assert abs(float(ch.b(sol.y_right)) - sol.fill_level) < 1e-12
    np.testing.assert_array_equal(sol.s, sol.fill_level)
    mirrored = [c * (-1) ** i for i, c in enumerate(ASYMMETRIC)]
    ref = solve_rectilinear(Polynomial(mirrored), rheology, THETA, 0.1, ny=32, nsigma=16)
    assert abs(ref.fill_level - sol.fill_level) < 1e-10
    assert abs(ref.y_left + sol.y_right) < 1e-10
    np.testing.assert_allclose(ref.u[:, ::-1], sol.u, rtol=0, atol=1e-8 * sol.u.max())


def test_nonzero_n2_is_refused():
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1})
    with pytest.raises(PhysicsError, match="N2 = 0"):
        solve_rectilinear(Parabola(), rh, THETA, 0.1, ny=8, nsigma=4)


def test_inertia_dependent_n1_converges_at_small_eps_and_fails_clearly_beyond():
    """N1 = 0.05 + 0.05 I: mu1/C peaks at 0.583 (I = 2.46), only 5% above tan(theta).

    At eps = 0.02 on 32 x 16 Newton converges (max I = 1.18; it grows under refinement, to
    3.13 on 256 x 128, which still converges); at eps = 0.1 large parts of the surface layer
    near the contact lines pass the peak, Newton stalls, and the error says why.
    """
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": {"law": "linear", "a": 0.05, "b": 0.05},
                        "N2": 0.0})
    sol = solve_rectilinear(Parabola(), rh, THETA, 0.02, ny=32, nsigma=16)
    assert sol.residual < 1e-10 and abs(sol.flux - 1.0) < 1e-10
    with pytest.raises(SolverError, match="mu1/C peaks"):
        solve_rectilinear(Parabola(), rh, THETA, 0.1, ny=16, nsigma=8)


def test_inertial_number_grows_towards_the_surface(rheology):
    """I = I_char sqrt(eps^2 u_y^2 + u_z^2)/sqrt(p) -> infinity at the free surface (u_z = 0,
    p = 0) wherever u_y != 0, so the top face row sees larger I on finer grids.

    Constant N1 = 0.1, eps = 0.1: max I = 16, 38, 88 on 32 x 16, 64 x 32, 128 x 64 (top
    sigma-face of the edge columns) while the median stays near I0 = 0.76 and the top row at
    the centreline (u_y = 0) stays at 0.69 ... 0.73; mu1 -> mu_2 in that layer.
    """
    i_max = []
    for ny in (16, 32):
        sol = solve_rectilinear(Parabola(), rheology, THETA, 0.1, ny=ny, nsigma=ny // 2,
                                fill_level=1.66)
        prob = Problem(sol.grid, rheology, THETA, 0.1,
                       rheology.characteristic_inertial_number(THETA))
        i_max.append(max_inertial_number(prob, sol.u))
    assert i_max[1] > 1.8 * i_max[0]
