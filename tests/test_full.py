"""The full solver (docs/numerics.md section 12): kernel against the NumPy reference,
Jacobian, well-balanced state, manufactured solution, pseudo-time independence, conservation,
flat-bed and asymptotic limits, symmetry."""

import math

import numpy as np
import pytest

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.errors import SolverError
from fvsolver.model.channel import Parabola, Polynomial
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.column import solve_column
from fvsolver.solvers.full import FullProblem, initial_state, pseudo_time, solve_full
from fvsolver.verification.reference import reference_residual

from .conftest import GLASS_BEADS

THETA = math.radians(29.0)
ASYMMETRIC = [0.0, 0.3, 4.0, 1.0]


def _rheology(n1=0.1, n2=-0.1):
    return make_rheology({"mu1": GLASS_BEADS, "N1": n1, "N2": n2})


def _perturbed(prob, asym, rng, size=0.01):
    x = initial_state(prob, asym)
    return x * (1 + size * rng.standard_normal(x.size))


SCENES = {
    "reference": (Parabola(), 0.1, -0.1, 0.0, 0.09),
    "I-dependent, Fr > 0, asymmetric": (
        Polynomial(ASYMMETRIC), {"law": "linear", "a": 0.08, "b": 0.02},
        {"law": "linear", "a": -0.05, "b": -0.02}, 2.0, 0.1),
    "N1 = N2 = 0": (Parabola(), 0.0, 0.0, 0.5, 0.2),
}


@pytest.mark.parametrize("clustering", [0.0, 0.6])
@pytest.mark.parametrize("name", list(SCENES))
def test_kernel_residual_equals_numpy_reference(name, clustering, rng):
    channel, n1, n2, fr, eps = SCENES[name]
    rh = _rheology(n1, n2)
    ich = rh.characteristic_inertial_number(THETA)
    asym = solve_asymptotic(channel, rh, THETA, eps, ich)
    prob = FullProblem(channel, rh, THETA, eps, fr, ich, 4, 6, delta=1e-3,
                       clustering=clustering)
    x = _perturbed(prob, asym, rng)
    got = prob.blocks(x)
    f = prob.unpack(x)
    ref = reference_residual(f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"],
                             channel=channel, rheology=rh, theta=THETA, eps=eps, froude=fr,
                             i_char=ich, delta=1e-3, clustering=clustering)
    for key in ("x", "y", "z", "c", "edges"):
        scale = max(1.0, np.max(np.abs(ref[key])))
        np.testing.assert_allclose(got[key], ref[key], rtol=0, atol=1e-12 * scale, err_msg=key)
    assert got["constraint"] == pytest.approx(ref["constraint"], abs=1e-13)
    assert np.max(np.abs(ref["x"])) > 1e-3  # a perturbed state: the residual is not trivial


def test_coloured_jacobian_equals_dense_finite_differences(rng):
    channel, n1, n2, fr, eps = SCENES["I-dependent, Fr > 0, asymmetric"]
    rh = _rheology(n1, n2)
    ich = rh.characteristic_inertial_number(THETA)
    asym = solve_asymptotic(channel, rh, THETA, eps, ich)
    prob = FullProblem(channel, rh, THETA, eps, fr, ich, 6, 9)
    x = _perturbed(prob, asym, rng)
    r0 = prob.residual(x)
    jac = prob.jacobian(x, r0).toarray()
    scale = prob.scales(x)
    dense = np.empty_like(jac)
    for i in range(prob.size):
        xp = x.copy()
        xp[i] += 1e-7 * scale[i]
        dense[:, i] = (prob.residual(xp) - r0) / (1e-7 * scale[i])
    # the constraint row is exact in the coloured Jacobian: compare it separately
    crow = prob.row_slices()["c"].start
    others = np.arange(prob.size) != crow
    np.testing.assert_allclose(jac[others], dense[others], rtol=0,
                               atol=1e-9 * np.max(np.abs(dense)))
    np.testing.assert_allclose(jac[crow], dense[crow], rtol=0, atol=1e-6)


@pytest.mark.parametrize("clustering", [0.0, 0.7])
def test_well_balanced_rectilinear_state_on_an_asymmetric_base(rng, clustering):
    """Design fact 1: N2 = 0, I-dependent N1, Fr > 0, asymmetric base -> v = w = 0, s flat
    (uniform and clustered columns). N1 saturates (mu1/C >= tan(theta) at every I: an
    admissible law, design fact 8): N1 linear in I has no steady state, which the clustered
    columns' thin edge cells see and the uniform 16 columns do not."""
    rh = _rheology({"law": "saturating", "a": 0.08, "b": 0.02, "I_s": 2.0}, 0.0)
    ich = rh.characteristic_inertial_number(THETA)
    channel = Polynomial(ASYMMETRIC)
    eps = 0.1
    asym = solve_asymptotic(channel, rh, THETA, eps, ich)
    prob = FullProblem(channel, rh, THETA, eps, 1.5, ich, 8, 16, clustering=clustering)
    x0 = initial_state(prob, asym)
    f = prob.unpack(x0)  # start away from the answer: secondary flow and a tilted surface
    # perturbations in proportion to the local depth (fixed sizes would swamp or empty the
    # thin clustered edge cells)
    h = f["s"] - channel.b(prob.centres(f["yl"], f["yr"]))
    hf = 0.5 * (h[1:] + h[:-1]) / h.max()
    f["v"][:] = 0.1 * eps * hf * rng.standard_normal(f["v"].shape)
    f["w"][:] = 0.1 * eps**2 * h / h.max() * rng.standard_normal(f["w"].shape)
    f["s"][:] += 0.1 * h * np.linspace(-1, 1, prob.ny)
    sol = pseudo_time(prob, x0, tol=1e-12, max_iter=60)
    st = sol.state
    umax = st["u"].max()
    assert np.abs(st["v"]).max() < 1e-9 * umax
    assert np.abs(st["w"]).max() < 1e-9 * umax
    assert np.ptp(st["s"]) < 1e-12
    level = st["s"].mean()
    assert channel.b(st["yl"]) == pytest.approx(level, abs=1e-12)
    assert channel.b(st["yr"]) == pytest.approx(level, abs=1e-12)
    assert prob.flux(sol.x) == pytest.approx(1.0, abs=1e-12)
    # and the perturbation was real: the first residual was large
    assert max(prob.residual_norms(x0).values()) > 1e-3


def test_nonzero_n2_drives_a_secondary_flow_and_a_raised_centre():
    """The same scene with N2 < 0: vortices (v, w != 0) and a surface raised at the centre."""
    sol = solve_full(Parabola(), _rheology(), THETA, 0.05, ny=24, nsigma=8, tol=1e-10)
    st = sol.state
    assert np.abs(st["v"]).max() > 1e-2 * 0.05 * st["u"].max()
    s = st["s"]
    assert s[len(s) // 2] > s[0] and s[len(s) // 2] > s[-1]
    _, f = sol.fields()
    w_centre = f["w"][:, len(s) // 2 - 1: len(s) // 2 + 1].mean()
    assert w_centre < 0  # N2 < 0: the vortices go down at the centre (design fact 3)


def _mms_solve(m, n, ny, max_iter=40, a=0.0):
    from .mms_full import DELTA, EPS, FROUDE
    from .mms_full import THETA as MTHETA

    ex = m.exact_state(n, ny, a)
    prob = FullProblem(m.channel, m.rheology, MTHETA, EPS, FROUDE, 1.0, n, ny, DELTA,
                       flux_target=m.flux(), sources=m.sources(n, ny, a), clustering=a)
    # the strong secondary flow (max v = 0.35 max u) is out of reach from v = w = 0 in 40
    # tries: start at the exact fields, so the test measures the discrete fixed point
    x0 = prob.pack(ex["u"], ex["v"], ex["w"], ex["p"], ex["s"], ex["yl"], ex["yr"])
    sol = pseudo_time(prob, x0, tol=1e-11, max_iter=max_iter)
    st = sol.state
    err = {k: float(np.max(np.abs(st[k] - ex[k]))) for k in ("u", "v", "w", "p", "s")}
    err["contact lines"] = max(abs(st["yl"] - ex["yl"]), abs(st["yr"] - ex["yr"]))
    return err


MMS_GRIDS = ((16, 8), (32, 16), (64, 32))  # (ny, nsigma)


def mms_orders(m, max_iter=40, a=0.0) -> tuple[list, dict]:
    """Max-norm errors on MMS_GRIDS and the observed orders between successive grids
    (columns clustered toward the contact lines with strength ``a``)."""
    errs = [_mms_solve(m, n, ny, max_iter, a) for ny, n in MMS_GRIDS]
    orders = {key: [math.log2(errs[i][key] / errs[i + 1][key]) for i in range(2)]
              for key in errs[0]}
    return errs, orders


def test_manufactured_solution_converges_at_second_order():
    """Full steady residual with sources from the paper's stress, transcribed in sympy
    (tests/mms_full.py): max-norm order >= 1.75 between 16x8 and 32x16 (pre-asymptotic: v
    1.79) and >= 1.8 between 32x16 and 64x32, for u, v, w, p, s and the contact lines."""
    from .mms_full import manufactured

    errs, orders = mms_orders(manufactured())
    for key, (first, last) in orders.items():
        assert first >= 1.75 and last >= 1.8, (key, orders[key], [e[key] for e in errs])


def test_manufactured_solution_converges_at_second_order_on_clustered_columns():
    """The same on columns clustered toward the contact lines (a = 0.7: the edge columns
    0.18 times as wide as the central ones). Measured: every field's order >= 1.87 between
    32x16 and 64x32 except v, which is pre-asymptotic here (1.75, 1.79; on 32x16 ... 128x64
    1.79, 1.82: the slow test below holds the uniform grid's thresholds there)."""
    from .mms_full import manufactured

    errs, orders = mms_orders(manufactured(), a=0.7)
    for key, (first, last) in orders.items():
        assert first >= 1.7 and last >= 1.78, (key, orders[key], [e[key] for e in errs])
        if key != "v":
            assert first >= 1.75 and last >= 1.8, (key, orders[key], [e[key] for e in errs])


@pytest.mark.slow
def test_manufactured_solution_on_clustered_columns_finer_grids():
    """a = 0.7 on 32x16, 64x32, 128x64: order >= 1.75 then >= 1.8 for every field, v too."""
    from .mms_full import manufactured

    m = manufactured()
    errs = [_mms_solve(m, n, ny, 40, 0.7) for ny, n in ((32, 16), (64, 32), (128, 64))]
    for key in errs[0]:
        first, last = (math.log2(errs[i][key] / errs[i + 1][key]) for i in range(2))
        assert first >= 1.75 and last >= 1.8, (key, first, last)


def test_manufactured_solution_sees_every_term():
    """Each term of (3.6) and the inertia make at least 3 % of max |source| of every
    momentum equation on 64 x 32, and the fields keep continuity and the boundary values."""
    from .mms_full import TERMS, manufactured

    m = manufactured()
    shares = m.shares(32, 64)
    assert set(shares) == set(TERMS)
    for term in ("mu1", "N1/2+N2", "(u.grad)D", "DW-WD", "inertia"):
        assert min(shares[term]) >= 0.03, (term, shares[term])
    y, z = m.lattice_points(np.arange(9), np.arange(9), 4, 4)
    jet = dict(zip(m.jet_keys, m.jet(y, z)))
    from .mms_full import EPS

    np.testing.assert_allclose(EPS * jet[("v", 1, 0)] + jet[("w", 0, 1)], 0, atol=1e-13)
    for f in "uvw":  # no slip on the base (row 0) and at the contact lines (columns 0, 8)
        assert np.max(np.abs(jet[(f, 0, 0)][0])) < 1e-13
        assert np.max(np.abs(jet[(f, 0, 0)][:, [0, 8]])) < 1e-13
    assert np.max(np.abs(jet[("p", 0, 0)][-1])) < 1e-13  # p = 0 on the surface


def test_manufactured_cache_is_current():
    """tests/data/mms_full_generated.json is generated from this tests/mms_full.py; if this
    fails, run `PYTHONPATH=. python tests/data/make_mms_full.py`."""
    import json

    from .mms_full import CACHE, fingerprint

    assert json.loads(CACHE.read_text())["fingerprint"] == fingerprint()


@pytest.mark.slow
def test_manufactured_cache_equals_the_sympy_build():
    from .mms_full import Manufactured, manufactured

    cached, fresh = manufactured(), Manufactured(fresh=True)
    y, z = cached.lattice_points(np.arange(1, 16), np.arange(1, 16), 8, 8)
    np.testing.assert_array_equal(cached.momentum(y, z), fresh.momentum(y, z))
    np.testing.assert_array_equal(cached.stress(y, z), fresh.stress(y, z))


def test_paper_stress_equals_the_package_stress_with_every_term_on():
    """The sympy transcription of (3.6) against fvsolver.model.stress.stress_reference and the
    kernel, at the manufactured fields (advection, DW - WD, N1, N2 all non-zero): the only
    check of the stress with (u.grad)D on that does not share the package's code."""
    from fvsolver.kernels.stress import stress
    from fvsolver.model.stress import COMPONENTS, stress_reference, velocity_gradient

    from .mms_full import DELTA, EPS, manufactured

    m = manufactured()
    y, z = m.lattice_points(np.arange(1, 16, 2), np.arange(1, 16, 3), 8, 8)
    sig = m.stress(y, z)
    jet = dict(zip(m.jet_keys, m.jet(y, z)))
    args = []
    for law in (m.rheology.mu1, m.rheology.N1, m.rheology.N2):
        args += [law.code, law.packed]
    out = np.empty(6)
    adv_seen = 0.0
    for idx in np.ndindex(y.shape):
        def g(f, a, b, idx=idx):
            return float(jet[(f, a, b)][idx])
        first = [g(f, *o) for f in "uvw" for o in ((1, 0), (0, 1))]
        grad = velocity_gradient(*first, EPS)
        dy = velocity_gradient(*[g(f, a + 1, b) for f in "uvw" for a, b in ((1, 0), (0, 1))],
                               EPS)
        dz = velocity_gradient(*[g(f, a, b + 1) for f in "uvw" for a, b in ((1, 0), (0, 1))],
                               EPS)
        adv = EPS * g("v", 0, 0) * (dy + dy.T) / 2 + g("w", 0, 0) * (dz + dz.T) / 2
        adv_seen = max(adv_seen, float(np.max(np.abs(adv))))
        ref, _ = stress_reference(grad, adv, g("p", 0, 0), m.rheology, 1.0, DELTA)
        np.testing.assert_allclose(ref, sig[idx], rtol=0, atol=1e-14)
        stress(*first, EPS, np.array([adv[i, j] for i, j in COMPONENTS]), g("p", 0, 0),
               *args, 1.0, DELTA, out)
        np.testing.assert_allclose(out, [sig[idx][i, j] for i, j in COMPONENTS], rtol=0,
                                   atol=1e-14)
    assert adv_seen > 0.02  # max |(u.grad)D| at these points: 0.046 (max |D| about 0.5)


def test_n2_zero_agrees_with_the_independent_rectilinear_solver():
    """N2 = 0: the full solver against fvsolver.verification.rectilinear (its own discretisation and
    Newton on the x-momentum alone) at eps = 0.1 on 16x8, 32x16, 64x32: no secondary flow,
    a flat surface, and fill level and u agreeing better on each finer grid (measured: fill
    9.6e-4, 2.9e-4, 8.3e-5; max u 2.2 %, 0.85 %, 0.36 %)."""
    from fvsolver.verification.rectilinear.solver import solve_rectilinear

    rh = _rheology(0.1, 0.0)
    dfill, du = [], []
    for ny, n in MMS_GRIDS:
        full = solve_full(Parabola(), rh, THETA, 0.1, ny=ny, nsigma=n, tol=1e-11)
        rect = solve_rectilinear(Parabola(), rh, THETA, 0.1, ny=ny, nsigma=n)
        st = full.state
        assert np.abs(st["v"]).max() < 1e-14 and np.abs(st["w"]).max() < 1e-14
        assert np.ptp(st["s"]) < 1e-13
        dfill.append(abs(st["s"].mean() - rect.fill_level))
        du.append(float(np.max(np.abs(st["u"] - rect.u)) / np.max(np.abs(rect.u))))
    assert dfill[-1] < 2e-4 and du[-1] < 5e-3, (dfill, du)
    assert dfill[0] > 2.5 * dfill[1] > 6 * dfill[2] and du[0] > 2 * du[1] > 4 * du[2], (dfill,
                                                                                        du)


def test_converged_state_does_not_depend_on_the_pseudo_time_step_or_the_linear_solver():
    rh = _rheology()
    kw = dict(ny=16, nsigma=8, tol=1e-11, sequence=False)
    a = solve_full(Parabola(), rh, THETA, 0.09, dtau0=0.05, **kw)
    b = solve_full(Parabola(), rh, THETA, 0.09, dtau0=50.0, **kw)
    c = solve_full(Parabola(), rh, THETA, 0.09, dtau0=1.0, krylov=False, **kw)
    d = solve_full(Parabola(), rh, THETA, 0.09, ny=16, nsigma=8, tol=1e-11, sequence=True)
    assert a.iterations != b.iterations  # different paths in pseudo-time ...
    assert c.counts["krylov_iterations"] == 0 and b.counts["krylov_iterations"] > 0
    for other in (b, c, d):  # ... to the same fixed point
        np.testing.assert_allclose(other.x, a.x, rtol=0, atol=1e-9)


@pytest.mark.parametrize("clustering", [0.0, 0.7])
def test_conservation_cross_stream_flux_and_constraints(clustering):
    rh = _rheology()
    sol = solve_full(Parabola(), rh, THETA, 0.09, ny=16, nsigma=8, tol=1e-11,
                     clustering=clustering)
    prob = sol.problem
    st = sol.state
    q = prob.cross_stream_flux(sol.x)
    assert np.abs(q).max() < 1e-12 * st["u"].max()  # int v dz = 0 at every face
    assert prob.flux(sol.x) == pytest.approx(1.0, abs=1e-12)
    assert np.abs(st["v"]).max() > 1e-4  # ... while v itself is not zero
    # area control with the area of that solution returns the same state
    area = prob.area_of(sol.x)
    sol_a = solve_full(Parabola(), rh, THETA, 0.09, ny=16, nsigma=8, tol=1e-11,
                       control="area", area=area, clustering=clustering)
    assert sol_a.problem.area_of(sol_a.x) == pytest.approx(area, abs=1e-12)
    np.testing.assert_allclose(sol_a.x, sol.x, rtol=0, atol=1e-8)


@pytest.mark.parametrize("clustering", [0.0, 0.7])
def test_symmetric_channel_gives_a_mirror_symmetric_solution_and_the_half_domain_agrees(
        clustering):
    whole = solve_full(Parabola(), _rheology(), THETA, 0.09, ny=16, nsigma=8, tol=1e-11,
                       symmetry=False, clustering=clustering)
    half = solve_full(Parabola(), _rheology(), THETA, 0.09, ny=16, nsigma=8, tol=1e-11,
                      clustering=clustering)
    assert half.counts.get("half_domain") and not whole.counts.get("half_domain")
    st = whole.state  # the whole-domain solve finds the symmetry by itself ...
    assert st["yl"] == pytest.approx(-st["yr"], abs=1e-12)
    np.testing.assert_allclose(st["u"], st["u"][:, ::-1], atol=1e-10)
    np.testing.assert_allclose(st["p"], st["p"][:, ::-1], atol=1e-10)
    np.testing.assert_allclose(st["s"], st["s"][::-1], atol=1e-11)
    np.testing.assert_allclose(st["v"], -st["v"][:, ::-1], atol=1e-11)
    np.testing.assert_allclose(st["w"], st["w"][:, ::-1], atol=1e-11)
    # ... and the half-domain solve (exact mirror conditions) gives the same state
    np.testing.assert_allclose(half.x, whole.x, rtol=0, atol=1e-9)
    assert max(half.norms.values()) <= 1e-11  # the full residual, not only the half's


def test_asymmetric_channel_and_its_reflection():
    coeffs = ASYMMETRIC
    mirrored = [c * (-1) ** k for k, c in enumerate(coeffs)]
    rh = _rheology()
    a = solve_full(Polynomial(coeffs), rh, THETA, 0.09, ny=16, nsigma=8, tol=1e-11).state
    b = solve_full(Polynomial(mirrored), rh, THETA, 0.09, ny=16, nsigma=8, tol=1e-11).state
    assert a["yl"] == pytest.approx(-b["yr"], abs=1e-10)
    np.testing.assert_allclose(a["u"], b["u"][:, ::-1], atol=1e-9)
    np.testing.assert_allclose(a["s"], b["s"][::-1], atol=1e-10)
    np.testing.assert_allclose(a["v"], -b["v"][:, ::-1], atol=1e-10)
    assert abs(a["yl"] + a["yr"]) > 1e-3  # and the channel really is asymmetric


def test_flat_bed_limit_every_column_is_the_bagnold_column():
    """eps -> 0: each column is the 1-D column solution scaled by its depth (u ~ h^(3/2))."""
    rh = _rheology()
    n = 12
    eps = 1e-3
    sol = solve_full(Parabola(), rh, THETA, eps, ny=16, nsigma=n, tol=1e-11)
    st = sol.state
    ich = rh.characteristic_inertial_number(THETA)
    col = solve_column(rh, THETA, ich, n, delta=1e-6, tol=1e-12)
    g, _ = sol.fields()
    h = g.s - g.b
    scaled = st["u"] / h[None, :] ** 1.5
    centre = slice(4, 12)  # away from the contact lines, where eps b_y stays small
    np.testing.assert_allclose(scaled[:, centre], np.repeat(col.u[:, None], 8, axis=1),
                               rtol=2e-3)


def _asymptotic_errors(eps, ny=48, n=16):
    sol = solve_full(Parabola(), _rheology(), THETA, eps, ny=ny, nsigma=n, tol=1e-10)
    g, f = sol.fields()
    a = sol.asymptotic
    xi = (np.arange(ny) + 0.5) / ny
    ga = a.grid_at(a.y_left + a.width * xi, g.sigma)
    _, fa = a.fields_at(ga)

    def rel(x, y):
        return float(np.sqrt(np.mean((x - y) ** 2) / np.mean(y**2)))

    r_full = np.polyfit(g.b, g.s, 1)[0]
    return {"r": abs(r_full - a.r) / abs(a.r), "u": rel(f["u"], fa["u"]),
            "v": rel(f["v"], fa["v"]), "w": rel(f["w"], fa["w"])}


def test_asymptotic_limit_small_eps():
    """eps = 0.01 -> 0.02: every error against section 4 grows at least like eps."""
    e1, e2 = _asymptotic_errors(0.01, ny=32, n=12), _asymptotic_errors(0.02, ny=32, n=12)
    for key in e1:
        assert math.log2(e2[key] / e1[key]) >= 1.0, (key, e1[key], e2[key])
    assert e1["u"] < 0.01 and e1["v"] < 0.07 and e1["w"] < 0.08 and e1["r"] < 0.03


@pytest.mark.slow
def test_asymptotic_limit_over_the_paper_range():
    """eps = 0.02 ... 0.16 on a 48 x 16 grid: errors fall with eps, slope >= 1 below 0.08."""
    eps = [0.02, 0.04, 0.08, 0.16]
    errs = [_asymptotic_errors(e) for e in eps]
    for key in errs[0]:
        vals = [e[key] for e in errs]
        assert all(b > a for a, b in zip(vals, vals[1:])), (key, vals)
        assert math.log2(vals[2] / vals[0]) / 2 >= 1.0, (key, vals)


def test_half_problem_jacobian_equals_dense_finite_differences(rng):
    from fvsolver.solvers.full import HalfProblem

    rh = _rheology()
    ich = rh.characteristic_inertial_number(THETA)
    asym = solve_asymptotic(Parabola(), rh, THETA, 0.09, ich)
    full = FullProblem(Parabola(), rh, THETA, 0.09, 0.5, ich, 4, 8)
    half = HalfProblem(full)
    xh = half.restrict(_perturbed(full, asym, rng))
    r0 = half.residual(xh)
    assert r0.size == xh.size == half.size
    jac = half.jacobian(xh, r0).toarray()
    dense = np.empty_like(jac)
    for i in range(half.size):
        xp = xh.copy()
        dx = 1e-7 * (abs(xh[i]) + 1e-2)
        xp[i] += dx
        dense[:, i] = (half.residual(xp) - r0) / dx
    np.testing.assert_allclose(jac, dense, rtol=0, atol=2e-6 * np.max(np.abs(dense)))
    # the expansion is mirror-symmetric: u even, v odd
    f = half.unpack(xh)
    np.testing.assert_array_equal(f["u"], f["u"][:, ::-1])
    np.testing.assert_array_equal(f["v"], -f["v"][:, ::-1])


def test_continuation_in_eps_reaches_a_case_the_direct_start_cannot():
    """eps = 0.3, N2 > 0: the asymptotic start is too far; continuation from eps = 0.02."""
    rh = _rheology(0.1, 0.1)
    with pytest.raises(SolverError):
        solve_full(Parabola(), rh, THETA, 0.3, ny=32, nsigma=8, sequence=False, dtau0=1e3,
                   max_iter=30, x0=initial_state(
                       FullProblem(Parabola(), rh, THETA, 0.3, 0.0,
                                   rh.characteristic_inertial_number(THETA), 8, 32),
                       solve_asymptotic(Parabola(), rh, THETA, 0.3)))
    sol = solve_full(Parabola(), rh, THETA, 0.3, ny=32, nsigma=8)
    assert sol.counts.get("continuation")  # it needed the path ...
    assert sol.counts["continuation"][-1] == (0.3, 0.0)
    assert max(sol.norms.values()) <= 1e-8  # ... and converged at the target


def test_a_turning_point_in_the_froude_number_is_reported_clearly():
    """The reference scene has no steady state near its branch beyond Fr ~ 3.6."""
    with pytest.raises(SolverError) as info:
        solve_full(Parabola(), _rheology(), THETA, 0.09, froude=5.0, ny=16, nsigma=4)
    msg = str(info.value)
    assert "continuation" in msg and "no further" in msg
    # pseudo-arclength continuation goes on from where the natural one stalled and finds the
    # fold in Fr at the case's eps (tests/test_fold_message.py), beyond Fr = 3 where the
    # scene converges (below) and before the target
    assert "finds a fold of the steady branch at" in msg
    fold_fr = float(msg.split("finds a fold of the steady branch at (eps, Fr) = (")[1]
                    .split(",")[1].split(")")[0])
    assert 3.0 < fold_fr < 5.0
    assert info.value.solution is not None and np.all(np.isfinite(info.value.solution.x))
    # below the turning point it converges
    sol = solve_full(Parabola(), _rheology(), THETA, 0.09, froude=3.0, ny=16, nsigma=4)
    assert max(sol.norms.values()) <= 1e-8


def test_a_failing_arclength_fallback_is_a_stated_failure_not_a_traceback(monkeypatch):
    from fvsolver.solvers.full import fold_fallback

    def broken(*args, **kw):
        raise RuntimeError("failed to factorize matrix")

    monkeypatch.setattr(fold_fallback, "path_fallback", broken)
    with pytest.raises(SolverError, match="pseudo-arclength continuation failed: failed to "
                                          "factorize matrix"):
        solve_full(Parabola(), _rheology(), THETA, 0.09, froude=5.0, ny=16, nsigma=4)


def test_a_flux_q_state_is_the_flux_1_state_at_fr_q_and_i_char_q():
    """The scaling identity: the stress depends on u only through I = I_char 2|D|/sqrt(p)
    (and the regularisation |D|^2 + delta^2) and inertia enters as Fr^2 (u.grad)u, so
    u -> u/Q maps a steady state of flux Q at (Fr, I_char, delta) to one of flux 1 at
    (Fr Q, I_char Q, delta/Q) with the same p, surface and contact lines. Here the flux-Q
    state is the area-controlled one whose area is below the flux-1 state's (Q ~ 0.8)."""
    rh = _rheology()
    ich = rh.characteristic_inertial_number(THETA)
    eps, fr, delta = 0.09, 2.0, 1e-4
    kw = dict(ny=16, nsigma=4, tol=1e-11, clustering=0.5)
    a = solve_full(Parabola(), rh, THETA, eps, fr, I_char=ich, control="area", area=1.0,
                   delta=delta, **kw)
    q = a.problem.flux(a.x)
    assert 0.6 < q < 0.95
    b = solve_full(Parabola(), rh, THETA, eps, fr * q, I_char=ich * q, delta=delta / q, **kw)
    assert b.problem.flux(b.x) == pytest.approx(1.0, abs=1e-10)
    assert b.problem.area_of(b.x) == pytest.approx(1.0, abs=1e-9)
    (ga, fa), (gb, fb) = a.fields(), b.fields()
    for name in ("u", "v", "w"):
        scale = float(np.max(np.abs(fb[name])))
        np.testing.assert_allclose(fb[name], fa[name] / q, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(fb["p"], fa["p"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(gb.s, ga.s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(gb.y, ga.y, rtol=0, atol=1e-9)
    # and it is no identity of any two states: at (Fr, I_char) the flux-1 state differs
    c = solve_full(Parabola(), rh, THETA, eps, fr, I_char=ich, delta=delta, **kw)
    assert np.max(np.abs(c.fields()[1]["p"] - fa["p"])) > 1e-3
