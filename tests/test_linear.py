"""Sparse direct back-ends (fvsolver.solvers.direct): the same answers as SuperLU, and the
fallback."""

import math

import numpy as np
import pytest
import scipy.sparse as sp

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.model.channel import Parabola
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers import direct as linear
from fvsolver.solvers.full import FullProblem, HalfProblem, initial_state

from .conftest import GLASS_BEADS

THETA = math.radians(29.0)


@pytest.fixture(scope="module")
def step_matrices():
    """A = M/dtau - dR/dx of the reference scene (whole and half section), and b = R."""
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1})
    ich = rh.characteristic_inertial_number(THETA)
    asym = solve_asymptotic(Parabola(), rh, THETA, 0.09, ich)
    prob = FullProblem(Parabola(), rh, THETA, 0.09, 0.0, ich, 6, 12)
    x = initial_state(prob, asym)
    out = []
    for p, xx in ((prob, x), (HalfProblem(prob), HalfProblem(prob).restrict(x))):
        r = p.residual(xx)
        for dtau in (1.0, 1e3):
            out.append(((sp.diags(p.mass() / dtau) - p.jacobian(xx, r)).tocsc(), r))
    return out


def test_superlu_is_always_there_and_auto_names_an_available_backend():
    avail = linear.available_backends()
    assert "superlu" in avail
    assert linear.resolve("auto") in avail
    assert linear.resolve("auto") == next(b for b in linear.AUTO_ORDER if b in avail)
    with pytest.raises(ValueError, match="back-end"):
        linear.factorize(sp.identity(3, format="csc"), "umfpack")


@pytest.mark.parametrize("backend", linear.available_backends())
def test_each_backend_recovers_a_known_solution_of_a_project_jacobian(backend, step_matrices,
                                                                      rng):
    for a, _ in step_matrices:
        x_true = rng.standard_normal(a.shape[0])
        f = linear.factorize(a, backend)
        assert f.backend == backend
        x = f.solve(a @ x_true)
        np.testing.assert_allclose(x, x_true, rtol=0, atol=1e-8 * np.max(np.abs(x_true)))


@pytest.mark.parametrize("backend", linear.available_backends())
def test_each_backend_solves_as_superlu_on_the_step(backend, step_matrices):
    for a, b in step_matrices:
        ref = linear.factorize(a, "superlu").solve(b)
        x = linear.factorize(a, backend).solve(b)
        np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
        assert np.max(np.abs(a @ x - b)) <= 1e-9 * np.max(np.abs(b))


def test_auto_falls_back_to_superlu_without_pypardiso(monkeypatch, step_matrices):
    monkeypatch.setattr(linear, "_import_pypardiso", lambda: None)
    assert linear.available_backends() == ["superlu"]
    assert linear.resolve("auto") == "superlu"
    a, b = step_matrices[0]
    f = linear.factorize(a)
    assert f.backend == "superlu"
    np.testing.assert_allclose(a @ f.solve(b), b, rtol=0, atol=1e-10 * np.max(np.abs(b)))
    with pytest.raises(ValueError, match="pypardiso"):
        linear.factorize(a, "pardiso")


def test_a_singular_matrix_raises_singular_matrix():
    a = sp.csc_matrix(np.array([[1.0, 2.0], [2.0, 4.0]]))
    with pytest.raises(linear.SingularMatrix):
        linear.factorize(a, "superlu")
    assert issubclass(linear.SingularMatrix, RuntimeError)


@pytest.mark.skipif("pardiso" not in linear.available_backends(), reason="needs pypardiso")
def test_pardiso_on_a_singular_matrix_gives_no_step():
    # PARDISO perturbs the zero pivot; the residual check sends the solve to SuperLU, which
    # finds the matrix singular: NaN, as the pseudo-time loop reads a failed solve
    a = sp.csc_matrix(np.array([[1.0, 2.0, 0.0], [2.0, 4.0, 0.0], [0.0, 0.0, 1.0]]))
    try:
        f = linear.factorize(a, "pardiso")
    except linear.SingularMatrix:
        return
    assert np.all(np.isnan(f.solve(np.array([1.0, 0.0, 1.0]))))


def test_auto_takes_superlu_for_small_matrices_without_loading_pardiso(monkeypatch):
    def no_import():
        raise AssertionError("pypardiso imported for a small matrix")

    monkeypatch.setattr(linear, "_import_pypardiso", no_import)
    a = sp.identity(linear.AUTO_PARDISO_MIN_SIZE - 1, format="csc")
    assert linear.factorize(a).backend == "superlu"
    assert linear.resolve("auto", linear.AUTO_PARDISO_MIN_SIZE - 1) == "superlu"


NEEDS_PARDISO = pytest.mark.skipif("pardiso" not in linear.available_backends(),
                                   reason="needs pypardiso")


@NEEDS_PARDISO
def test_pardiso_keeps_its_analysis_for_a_pattern_it_holds(step_matrices):
    """A second matrix of the same pattern (another dtau) and one with fewer entries (two
    entries made exact zeros) are factorised with the first analysis; one with an entry
    outside it is analysed on the union, which the first pattern then fits. Every checked
    solve equals SuperLU's."""
    a1, b = step_matrices[0]
    a2, _ = step_matrices[1]
    fewer = a2.tolil()
    fewer[3, 3] = 0.0
    fewer[5, 4] = 0.0
    fewer = fewer.tocsc()
    fewer.eliminate_zeros()
    more = a1.tolil()
    more[0, a1.shape[0] - 3] = 1e-3  # outside the pattern
    more = more.tocsc()
    f = None
    for a, reused in ((a1, False), (a2, True), (fewer, True), (more, False), (a1, True)):
        f = linear.factorize(a, "pardiso", reuse=f)
        assert f._impl.reused is reused
        x = f.solve(b)
        ref = linear.factorize(a, "superlu").solve(b)
        np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
        # the preconditioner's solve: no check, no refinement, still a close solve
        xu = f.solve(b, check=False)
        assert np.max(np.abs(a @ xu - b)) <= 1e-4 * np.max(np.abs(b))


@NEEDS_PARDISO
def test_a_failed_check_after_a_kept_analysis_analyses_afresh_then_falls_back(
        monkeypatch, step_matrices):
    (a1, b), (a2, _) = step_matrices[0], step_matrices[1]
    calls = []
    impl = linear._Pardiso

    def watch(self, *args, **kw):
        calls.append(self.reused)
        return original(self, *args, **kw)

    original = impl._checked
    monkeypatch.setattr(impl, "_checked", watch)
    f = linear.factorize(a2, "pardiso", reuse=linear.factorize(a1, "pardiso"))
    assert f._impl.reused
    monkeypatch.setattr(linear, "PARDISO_CHECK_RTOL", -1.0)  # every check fails
    x = f.solve(b)
    # kept analysis, fresh analysis, more refinement; then SuperLU
    assert calls == [True, False, False]
    assert isinstance(f._impl.fallback, linear._SuperLU)
    np.testing.assert_allclose(a2 @ x, b, rtol=0, atol=1e-10 * np.max(np.abs(b)))


@NEEDS_PARDISO
@pytest.mark.parametrize("scene", ["reference", "asymmetric, I-dependent laws",
                                   "reference, Fr = 1"])
def test_unrefined_pardiso_preconditioner_gives_the_superlu_state(scene):
    """The Newton-Krylov steps with PARDISO's unchecked, unrefined preconditioner solves
    reach SuperLU's state to 1e-12 relative, with as many Krylov iterations."""
    from fvsolver.io.case import load_case
    from fvsolver.solvers.full import solve_full

    from .scenes import CASES, SCENES

    folder, fr = SCENES[scene]
    sets = ["grid.ny=32", "grid.nsigma=8"] + ([] if fr is None else [f"flow.froude={fr}"])
    out = {}
    for backend in ("pardiso", "superlu"):
        case = load_case(CASES / folder, sets + [f"solver.linear={backend}"])
        out[backend] = solve_full(case.channel, case.rheology, case.theta, case.epsilon,
                                  case.froude, ny=32, nsigma=8, I_char=case.I_char,
                                  settings=case.solver_settings())
    a, b = out["pardiso"], out["superlu"]
    assert np.max(np.abs(a.x - b.x)) <= 1e-12 * np.max(np.abs(b.x))
    assert a.counts["krylov_iterations"] == b.counts["krylov_iterations"]
