"""Pseudo-arclength continuation (fvsolver/solvers/full/arclength.py): an exact fold, the
full problem's branch against natural continuation, and the eigensolver against dense QZ."""

import math

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.io.case import load_case
from fvsolver.model.rheology import make_law
from fvsolver.solvers.full import pseudo_time, solve_full
from fvsolver.solvers.full.arclength import Arclength, continue_arclength, state_weights
from fvsolver.solvers.full.families import family, scaled_law
from fvsolver.solvers.full.stability import lu_det_sign, stability

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


class Toy:
    """R0 = (x0 - 1)^2 + lam - 2, R1 = sin x0 - x1, R2 = 1 - x0 x1 - x2, R_i = x0/10 - i x_i.

    Branch x0 = 1 -+ sqrt(2 - lam): a fold at lam* = 2, x0 = 1. With M = I the eigenvalues
    are 2 (x0 - 1), -1, -1, -3, ..., -(n - 1): the lower branch stable, the upper unstable.
    """

    def __init__(self, lam, n=8):
        self.lam, self.size = lam, n

    def residual(self, x):
        r = np.empty(self.size)
        r[0] = (x[0] - 1) ** 2 + self.lam - 2
        r[1] = math.sin(x[0]) - x[1]
        r[2] = 1 - x[0] * x[1] - x[2]
        r[3:] = 0.1 * x[0] - np.arange(3, self.size) * x[3:]
        return r

    def jacobian(self, x, r=None):
        j = np.zeros((self.size, self.size))
        j[0, 0] = 2 * (x[0] - 1)
        j[1, 0], j[1, 1] = math.cos(x[0]), -1.0
        j[2, 0], j[2, 1], j[2, 2] = -x[1], -x[0], -1.0
        for i in range(3, self.size):
            j[i, 0], j[i, i] = 0.1, -float(i)
        return sp.csc_matrix(j)

    def mass(self):
        return np.ones(self.size)


def exact(lam, upper=False, n=8):
    x = np.empty(n)
    x[0] = 1 + (1 if upper else -1) * math.sqrt(2 - lam)
    x[1] = math.sin(x[0])
    x[2] = 1 - x[0] * x[1]
    x[3:] = 0.1 * x[0] / np.arange(3, n)
    return x


def test_toy_branch_goes_round_the_fold_and_locates_it():
    ac = Arclength(Toy, np.ones(8), tol=1e-12)
    br = ac.follow(exact(1.0), 1.0, ds=0.05, max_steps=80, lam_bounds=(0.9, 3.0))
    assert len(br.folds) == 1
    fold = br.folds[0]
    assert abs(fold.lam - 2.0) < 1e-9
    assert abs(fold.x[0] - 1.0) < 1e-4  # x0 - 1 ~ sqrt(2 - lam)
    # every point lies on the exact branch, first the lower part, then the upper one
    for p in br.points:
        assert np.max(np.abs(p.x - exact(p.lam, p.x[0] > 1))) < 1e-9
    assert br.points[-1].x[0] > 1.9 and br.points[-1].lam < 1.0
    assert "bounds" in br.reason
    # the tangent's lam component changes sign once; det of the bordered matrix never does
    signs = [p.tl > 0 for p in br.points]
    assert sum(a != b for a, b in zip(signs, signs[1:])) == 1
    assert {p.det_sign for p in br.points} == {br.points[0].det_sign}


def test_toy_fallback_reaches_a_target_or_names_the_fold():
    res = continue_arclength(Toy, 1.0, exact(1.0), 1.5, tol=1e-12)
    assert res.reached and res.lam == 1.5
    assert np.max(np.abs(res.x - exact(1.5))) < 1e-10
    res = continue_arclength(Toy, 1.0, exact(1.0), 3.0, tol=1e-12, diagnose=False)
    assert res.status == "fold" and not res.reached
    assert abs(res.fold_lam - 2.0) < 1e-9
    assert "fold" in res.message


def test_toy_stability_exchanges_at_the_fold():
    for lam in (1.0, 1.5, 1.9):
        for upper in (False, True):
            x = exact(lam, upper)
            mu = stability(Toy(lam), x, k=3)
            assert np.min(np.abs(mu - 2 * (x[0] - 1))) < 1e-8
            assert (mu.real.max() < 0) == (not upper)


def test_det_sign_of_the_sparse_lu(rng):
    for n in (5, 12, 30):
        for _ in range(5):
            a = sp.random(n, n, density=0.4, random_state=rng) + sp.eye(n) * rng.normal()
            a = a.tocsc()
            assert lu_det_sign(spla.splu(a)) == int(np.sign(np.linalg.det(a.toarray())))


def test_scaled_normal_stress_laws():
    i = np.array([0.1, 0.5, 2.0])
    for spec in ({"law": "constant", "value": -0.1}, {"law": "linear", "a": 0.1, "b": 0.3},
                 {"law": "saturating", "a": -0.05, "b": 0.2, "I_s": 0.7}):
        law = make_law(spec, "N2")
        for s in (0.0, 0.3, 1.0, 2.5):
            assert np.allclose(scaled_law(law, s)(i), s * law(i), rtol=1e-15, atol=0)


@pytest.fixture(scope="module")
def coarse():
    """The reference scene (eps 0.09, N1 = 0.1, N2 = -0.1) on 32 x 8 (ny x nsigma), Fr = 0."""
    case = load_case(ROOT / "cases" / "parabola-29deg")
    sol = solve_full(case.channel, case.rheology, case.theta, case.epsilon, 0.0, ny=32,
                     nsigma=8, tol=1e-10)
    return sol


def _close(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def test_full_branch_passes_through_the_natural_continuation_states(coarse):
    make = family(coarse.problem, "froude", half=True)
    hp = make(0.0)
    x0 = hp.restrict(coarse.x)
    ac = Arclength(make, state_weights(hp, x0), tol=1e-10)
    br = ac.follow(x0, 0.0, ds=0.4, max_steps=4)
    assert len(br.points) == 5 and not br.folds
    assert br.points[-1].lam > 2.0
    for p in br.points[1:]:
        # the same state by pseudo-time stepping at this Fr, from the Fr = 0 state
        nat = pseudo_time(make(p.lam), x0, tol=1e-10, max_iter=200).x
        assert _close(p.x, nat) < 1e-7
    # and the fallback at a target inside the branch
    res = continue_arclength(make, 0.0, x0, 2.0, tol=1e-10)
    assert res.reached
    nat = pseudo_time(make(2.0), x0, tol=1e-10, max_iter=200).x
    assert _close(res.x, nat) < 1e-7


def test_eigensolver_matches_dense_qz(coarse):
    prob = family(coarse.problem, "froude")(1.0)
    x = pseudo_time(prob, coarse.x, tol=1e-10, max_iter=200).x
    mu_dense = stability(prob, x, dense=True)
    mu = stability(prob, x, k=6)
    nearest = mu_dense[np.argsort(np.abs(mu_dense))][:6]
    for m in mu:
        assert np.min(np.abs(mu_dense - m)) < 1e-6 * max(1.0, abs(m))
    for m in nearest:
        assert np.min(np.abs(mu - m)) < 1e-6 * max(1.0, abs(m))
    # the slow spectrum (|mu| < 1e3) lies in Re mu < 0; the dense pencil also has three
    # eigenvalues with Re mu > 0 at |mu| ~ 4e4, constraint modes (p, s and the contact lines,
    # |M v| ~ 1e-4 |v|) that are there at Fr = 0 too (docs/fold-study.md)
    slow = mu_dense[np.abs(mu_dense) < 1e3]
    assert slow.size > 50 and slow.real.max() < 0
    assert abs(mu.real.max() - slow.real.max()) < 1e-9
