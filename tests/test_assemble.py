"""The one-pass numba assembly of the Jacobian against the NumPy assembly (COO, tocsc)."""

import math

import numpy as np
import pytest

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.kernels.assemble import coloured_layout
from fvsolver.model.channel import Parabola, Polynomial
from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.full import FullProblem, HalfProblem, initial_state

from .conftest import GLASS_BEADS

THETA = math.radians(29.0)

SCENES = {
    "reference, flux": (Parabola(), 0.1, -0.1, 0.0, 0.09, "flux"),
    "I-dependent, Fr > 0, asymmetric, flux": (
        Polynomial([0.0, 0.3, 4.0, 1.0]), {"law": "linear", "a": 0.08, "b": 0.02},
        {"law": "linear", "a": -0.05, "b": -0.02}, 2.0, 0.1, "flux"),
    "N1 = N2 = 0, area": (Parabola(), 0.0, 0.0, 0.5, 0.2, "area"),
}


def _problem(name, rng, n=5, ny=8):
    channel, n1, n2, fr, eps, control = SCENES[name]
    rh = make_rheology({"mu1": GLASS_BEADS, "N1": n1, "N2": n2})
    ich = rh.characteristic_inertial_number(THETA)
    asym = solve_asymptotic(channel, rh, THETA, eps, ich)
    prob = FullProblem(channel, rh, THETA, eps, fr, ich, n, ny, delta=1e-3, control=control,
                       area=0.3 if control == "area" else None)
    x = initial_state(prob, asym)
    return prob, x * (1 + 0.01 * rng.standard_normal(x.size))


@pytest.mark.parametrize("name", list(SCENES))
def test_numba_assembly_is_the_numpy_assembly_entry_for_entry(name, rng):
    prob, x = _problem(name, rng)
    r0 = prob.residual(x)
    ref = prob.jacobian(x, r0, assembly="numpy")
    for _ in range(2):  # the second call reuses the cached layout
        got = prob.jacobian(x, r0, assembly="numba")
        assert got.shape == ref.shape
        assert got.has_canonical_format and ref.has_canonical_format
        np.testing.assert_array_equal(got.indptr, ref.indptr)
        np.testing.assert_array_equal(got.indices, ref.indices)
        np.testing.assert_array_equal(got.data, ref.data)  # bit for bit
    # the constraint row is there, with entries on both sides of the diagonal block
    crow = prob.row_slices()["c"].start
    assert np.count_nonzero(ref.getrow(crow).toarray()) > prob.ny
    assert np.all(got.data != 0.0)


def test_default_jacobian_is_the_numba_assembly_and_the_half_problem_follows(rng):
    prob, x = _problem("reference, flux", rng, n=4, ny=8)
    r0 = prob.residual(x)
    a = prob.jacobian(x, r0)
    b = prob.jacobian(x, r0, assembly="numpy")
    assert (a != b).nnz == 0
    half = HalfProblem(prob)
    xh = half.restrict(x)
    jh = half.jacobian(xh).toarray()
    full = prob.jacobian(half.expand(xh), assembly="numpy")
    ref = (full.tocsr()[half.rows] @ half.E).toarray()
    np.testing.assert_array_equal(jh, ref)


@pytest.mark.parametrize("name", list(SCENES))
def test_counting_layout_is_the_argsort_layout(name, rng):
    prob, _ = _problem(name, rng, n=6, ny=10)
    crow = prob.row_slices()["c"].start
    ref = coloured_layout(prob.pattern(), prob.size, crow, sort="argsort")
    got = coloured_layout(prob.pattern(), prob.size, crow, sort="counting")
    for a, b in zip(ref, got, strict=True):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)


def test_counting_layout_sorts_unordered_groups_and_finds_duplicates(rng):
    """Groups whose rows are not increasing and whose columns span several groups (not the
    colouring's structure) take the insertion-sort branch: still the argsort's order."""
    size, crow = 40, 7
    flat = rng.choice(size * size, size=600, replace=False)
    r, c = flat % size, flat // size
    cut = np.sort(rng.choice(np.arange(1, 600), size=5, replace=False))
    groups = [(None, rr, cc) for rr, cc in zip(np.split(r, cut), np.split(c, cut), strict=True)]
    groups.insert(2, (None, np.zeros(0, dtype=int), np.zeros(0, dtype=int)))  # skipped
    ref = coloured_layout(groups, size, crow, sort="argsort")
    got = coloured_layout(groups, size, crow, sort="counting")
    assert np.any(np.diff(r[c == c[0]]) < 0)  # the branch is exercised
    for a, b in zip(ref, got, strict=True):
        np.testing.assert_array_equal(a, b)
    dup = groups + [(None, r[:1], c[:1])] if r[0] != crow else groups + [(None, r[1:2], c[1:2])]
    for sort in ("argsort", "counting"):
        with pytest.raises(ValueError, match="same Jacobian entry"):
            coloured_layout(dup, size, crow, sort=sort)
