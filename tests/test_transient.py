"""The transient solver in physical time (docs/numerics.md section 14)."""

import numpy as np
import pytest
import scipy.linalg as sla

from fvsolver.api import load_case
from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.solvers.full import FullProblem, solve_full
from fvsolver.solvers.full.stability import stability
from fvsolver.solvers.full.starts import initial_state
from fvsolver.solvers.full.transient import (
    TransientSettings,
    bdf_coefficients,
    error_factor,
    integrate,
)
from fvsolver.solvers.full.transient_model import TransientModel, physical_mass
from fvsolver.verification.reference import reference_residual

NY, NS, FR = 16, 4, 2.0


@pytest.fixture(scope="module")
def scene():
    c = load_case("cases/parabola-29deg", {"grid.ny": NY, "grid.nsigma": NS, "flow.froude": FR})
    flux = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, FR, c.I_char, NS, NY)
    asym = solve_asymptotic(c.channel, c.rheology, c.theta, c.epsilon, c.I_char)
    x0 = initial_state(flux, asym)
    area = flux.area_of(x0)
    prob = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, FR, c.I_char, NS, NY,
                       control="area", area=area)
    steady = solve_full(c.channel, c.rheology, c.theta, c.epsilon, FR, ny=NY, nsigma=NS,
                        I_char=c.I_char, control="area", area=area, symmetry=False, tol=1e-11)
    return c, prob, x0, steady.x


def test_bdf2_coefficients_are_exact_for_quadratics():
    ts = [0.0, 0.3, 0.5]
    alpha, c = bdf_coefficients(ts[:2], 0.5)
    q = lambda t: 1 + 2 * t - 3 * t * t  # noqa: E731
    assert alpha * q(0.5) + c[0] * q(0.0) + c[1] * q(0.3) == pytest.approx(2 - 6 * 0.5, 1e-12)
    # constant steps: Milne's factor of BDF2 against quadratic extrapolation is -2/11
    assert error_factor([-3.0, -2.0, -1.0], 0.0) == pytest.approx(-2 / 11, 1e-12)


def test_surface_rate_kernel_matches_reference(scene, rng):
    c, prob, x0, xs = scene
    x = xs + 1e-3 * rng.standard_normal(xs.size) * prob.scales(xs)
    w = 0.01 * rng.standard_normal(NY)
    f = prob.unpack(x)
    ref = reference_residual(f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"],
                             channel=c.channel, rheology=c.rheology, theta=c.theta,
                             eps=c.epsilon, froude=FR, i_char=c.I_char, delta=prob.delta,
                             wsurf=w)
    prob.surface_rate = w
    try:
        got = prob.blocks(x)
    finally:
        prob.surface_rate = None
    for k in "xyzc":
        assert np.max(np.abs(got[k] - ref[k])) < 1e-11 * (1 + np.max(np.abs(ref[k])))
    # the top continuity flux is L omega: the continuity rows change by L omega / dsigma
    base = prob.blocks(x)["c"]
    L = f["yr"] - f["yl"]
    assert np.allclose((got["c"] - base)[-1], L * w * NS, rtol=1e-10, atol=1e-12)


def test_omega_derivative_is_the_dense_difference(scene):
    _, prob, _, xs = scene
    m = TransientModel(prob)
    om = np.linspace(-0.01, 0.01, NY)
    col = m.omega_jacobian(xs, om).toarray()
    prob.surface_rate = om
    r0 = prob.residual(xs)
    dense = np.empty_like(col)
    for j in range(NY):
        e = om.copy()
        e[j] += 1e-6
        prob.surface_rate = e
        dense[:, j] = (prob.residual(xs) - r0) / 1e-6
    prob.surface_rate = None
    assert np.max(np.abs(col - dense)) <= 1e-12 * np.max(np.abs(dense))


def test_from_the_asymptotic_state_at_fr2_ends_at_the_steady_state(scene):
    _, prob, x0, xs = scene
    areas = []
    r = integrate(prob, x0, TransientSettings(),
                  on_step=lambda t, x, h, i: areas.append(prob.area_of(x)))
    assert r.status == "steady" and r.residual <= 1e-8
    f, g = prob.unpack(r.x), prob.unpack(xs)
    assert abs((f["yr"] - f["yl"]) / (g["yr"] - g["yl"]) - 1) < 1e-6
    assert np.max(np.abs(f["u"] - g["u"])) < 1e-6 * np.max(np.abs(g["u"]))
    # area control: the cross-section is conserved to round-off at every step
    assert np.max(np.abs(np.array(areas) - prob.area)) < 1e-13


def test_small_perturbation_decays_at_the_slowest_eigenvalue(scene):
    _, prob, _, xs = scene
    mass = physical_mass(prob, xs)
    mu = stability(prob, xs, dense=True, mass=mass)
    assert mu[0].real < 0 and abs(mu[0].imag) < 1e-12
    w, vecs = sla.eig(prob.jacobian(xs).toarray(), mass.toarray())
    v = vecs[:, np.argmin(np.abs(w - mu[0]))].real
    a, b = prob.offsets["u"]
    dist = []
    integrate(prob, xs + 1e-5 * v / np.max(np.abs(v)),
              TransientSettings(rtol=1e-6, tol=1e-14, t_end=300.0, dt_max=2.0),
              on_step=lambda t, x, h, i: dist.append((t, np.max(np.abs(x[a:b] - xs[a:b])))))
    d = np.array(dist)
    late = d[:, 0] > 20
    rate = np.polyfit(d[late, 0], np.log(d[late, 1]), 1)[0]
    assert rate == pytest.approx(mu[0].real, rel=1e-3)


def test_sparse_eigenvalues_with_the_physical_mass_equal_dense_qz(scene):
    """The shift-invert eigenvalues nearest zero of J v = mu M_eff v (M_eff not symmetric)
    equal the dense QZ ones. ARPACK's generalized shift-invert mode, which needs M symmetric,
    returned spurious ones with Re mu > 0 here (docs/transient.md)."""
    _, prob, _, xs = scene
    mass = physical_mass(prob, xs)
    sparse = stability(prob, xs, mass=mass)
    dense = stability(prob, xs, dense=True, mass=mass)
    dense = dense[np.argsort(np.abs(dense))][:4]
    for mu in dense:
        assert np.min(np.abs(sparse - mu)) < 1e-8 * abs(mu), (mu, sparse)
    assert sparse[0].real < 0


def test_temporal_self_convergence_is_second_order(scene):
    """Constant steps T/5 ... T/40 from a steady state with a smooth bump in u (consistent:
    u enters no constraint under area control): successive differences fall by ~4."""
    _, prob, _, xs = scene
    x = xs.copy()
    a, b = prob.offsets["u"]
    xi = (np.arange(NY) + 0.5) / NY
    sg = (np.arange(NS) + 0.5) / NS
    x[a:b] += 0.2 * (np.sin(np.pi * sg)[:, None] * np.sin(2 * np.pi * xi)[None, :]).ravel()
    out = [integrate(prob, x, TransientSettings(fixed_dt=1.0 / k, t_end=1.0, rtol=1e-10,
                                                tol=1e-14)).x for k in (5, 10, 20, 40)]
    sc = prob.scales(xs)
    e = [np.max(np.abs(out[i] - out[i + 1]) / sc) for i in range(3)]
    order = np.log2(np.array(e[:-1]) / np.array(e[1:]))
    assert np.all(order > 1.9) and np.all(order < 2.3), (e, order)


def test_fr0_quasi_static_momentum_only_the_surface_evolves(scene):
    """At Fr = 0 the mass matrix lives on the surface rows only (u, v, w algebraic); the
    first step is globalised by pseudo-time; the run ends at the Fr = 0 steady state."""
    c, prob2, x0, _ = scene
    prob = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, 0.0, c.I_char, NS, NY,
                       control="area", area=prob2.area)
    m = TransientModel(prob)
    mass = physical_mass(prob, x0).tocsr()
    rows = np.unique(mass.nonzero()[0])
    assert m.momentum_mass(x0).nnz == 0
    assert not m.differential()[prob.offsets["u"][0]:prob.offsets["w"][1]].any()
    # only rows the surface rate reaches: the top continuity rows carry L / dsigma
    top = prob.row_slices()["c"].start + (NS - 1) * NY + np.arange(NY)
    assert set(top) <= set(rows)
    steady = solve_full(c.channel, c.rheology, c.theta, c.epsilon, 0.0, ny=NY, nsigma=NS,
                        I_char=c.I_char, control="area", area=prob.area, symmetry=False,
                        tol=1e-11)
    r = integrate(prob, x0, TransientSettings())
    assert r.status == "steady"
    f, g = prob.unpack(r.x), prob.unpack(steady.x)
    assert abs((f["yr"] - f["yl"]) / (g["yr"] - g["yl"]) - 1) < 1e-6
    assert np.max(np.abs(f["u"] - g["u"])) < 1e-6 * np.max(np.abs(g["u"]))


@pytest.mark.slow
def test_fr2_at_64x16_ends_at_the_steady_solvers_state():
    c = load_case("cases/parabola-29deg", {"grid.ny": 64, "grid.nsigma": 16, "flow.froude": FR})
    flux = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, FR, c.I_char, 16, 64)
    x0 = initial_state(flux, solve_asymptotic(c.channel, c.rheology, c.theta, c.epsilon,
                                              c.I_char))
    prob = FullProblem(c.channel, c.rheology, c.theta, c.epsilon, FR, c.I_char, 16, 64,
                       control="area", area=flux.area_of(x0))
    steady = solve_full(c.channel, c.rheology, c.theta, c.epsilon, FR, ny=64, nsigma=16,
                        I_char=c.I_char, control="area", area=prob.area, tol=1e-10)
    r = integrate(prob, x0, TransientSettings())
    assert r.status == "steady"
    f, g = prob.unpack(r.x), steady.state
    assert abs((f["yr"] - f["yl"]) / (g["yr"] - g["yl"]) - 1) < 1e-6
    assert np.max(np.abs(f["u"] - g["u"])) < 1e-6 * np.max(np.abs(g["u"]))


def test_fr10_from_the_asymptotic_state_the_first_step_converges():
    """At Fr = 10 the first step from the asymptotic state projects its velocities with a
    pressure impulse ~ Fr^2 / dt: the default 1e-3 fails at every smaller dt; the one retry
    at dt = 0.1 converges (docs/transient.md, the DEM-like scene)."""
    c = load_case("cases/parabola-29deg", {"grid.ny": NY, "grid.nsigma": NS, "flow.froude": 10})
    args = (c.channel, c.rheology, c.theta, c.epsilon, 10.0, c.I_char, NS, NY)
    start = FullProblem(*args, clustering=c.clustering)
    x0 = initial_state(start, solve_asymptotic(c.channel, c.rheology, c.theta, c.epsilon,
                                               c.I_char))
    prob = FullProblem(*args, control="area", area=start.area_of(x0), clustering=c.clustering)
    r = integrate(prob, x0, TransientSettings(t_end=1.0))
    assert r.status == "t_end" and r.counts["first_retry"] == 1
    assert abs(prob.area_of(r.x) - prob.area) < 1e-13


def test_clustered_columns_reach_a_tight_steady_tolerance():
    """Clustered 16 x 4 at Fr = 2 to max |R| <= 1e-11: the polishing Newton refreshes its stale
    matrix instead of accepting small increments at a residual floor (it stalled at 2.5e-6
    while dt grew to 1e308 and the error estimate overflowed)."""
    c = load_case("cases/parabola-29deg", {"grid.ny": 16, "grid.nsigma": 4, "flow.froude": FR})
    args = (c.channel, c.rheology, c.theta, c.epsilon, FR, c.I_char, 4, 16)
    start = FullProblem(*args, clustering=c.clustering)
    x0 = initial_state(start, solve_asymptotic(c.channel, c.rheology, c.theta, c.epsilon,
                                               c.I_char))
    prob = FullProblem(*args, control="area", area=start.area_of(x0), clustering=c.clustering)
    r = integrate(prob, x0, TransientSettings(tol=1e-11, max_steps=400))
    assert r.status == "steady" and np.max(np.abs(prob.residual(r.x))) <= 1e-11
    assert r.t < 1e12  # no runaway of the step at a floor
