"""The block preconditioner of the coupled Newton-Krylov step
(fvsolver/solvers/full/block_preconditioner.py, docs/projection.md section 4)."""


import numpy as np
import pytest
import scipy.sparse as sp

from fvsolver.solvers.full import pseudo_time
from fvsolver.solvers.full.block_preconditioner import (
    BlockPreconditioner,
    krylov_iterations,
    solve_block,
    split,
)

from .scenes import SCENES, scene_problem

_problem = scene_problem


def _step_matrix(ny, n, dtau=1.0):
    prob, x0 = _problem("reference", ny, n)
    return (sp.diags(prob.mass() / dtau) - prob.jacobian(x0)).tocsr()


@pytest.mark.parametrize("name", list(SCENES))
def test_block_newton_krylov_reaches_the_coupled_solution(name):
    prob, x0 = _problem(name, 32, 8)
    coupled = pseudo_time(prob, x0, tol=1e-11, max_iter=100)
    sol, lin = solve_block(prob, x0, tol=1e-11, max_iter=100)
    assert sol.residual <= 1e-11
    assert lin.krylov_iterations > 0 and lin.factorisations >= 1
    assert np.max(np.abs(sol.x - coupled.x)) <= 1e-8 * np.max(np.abs(coupled.x))


def test_split_is_a_permutation_and_the_border_is_exact():
    """V, Q, y_l, y_r cover every unknown once, the rows likewise; with the bulk factorised
    (kind "exact") the bordered block LU is the exact inverse."""
    n, ny = 4, 16
    V, Q, Mr, Cr, bu, br = split(n, ny)
    prob, _ = _problem("reference", ny, n)
    assert np.array_equal(np.sort(np.concatenate([V, Q, bu])), np.arange(prob.size))
    assert np.array_equal(np.sort(np.concatenate([Mr, Cr, br])), np.arange(prob.size))
    assert V.size == Mr.size and Q.size == Cr.size
    A = _step_matrix(ny, n)
    r = np.random.default_rng(1).standard_normal(A.shape[0])
    z = BlockPreconditioner(A, n, ny, kind="exact")(r)
    assert np.linalg.norm(A @ z - r) <= 1e-9 * np.linalg.norm(r)


def test_lsc_schur_complement_grows_slower_than_simple():
    """With F and the Schur approximations factorised, the iterations from 16 x 4 to 32 x 8
    (asymptotic start, dtau = 1) grow x1.9 for SIMPLE's diag(F)^-1 Schur complement
    (mesh-dependent: an h^2 Laplacian, not the mass-like Stokes Schur complement) and x1.4
    for LSC (measured 27 -> 52 and 17 -> 24): LSC is better, and neither is bounded."""
    its = {}
    for ny, n in ((16, 4), (32, 8)):
        A = _step_matrix(ny, n)
        b = np.random.default_rng(0).standard_normal(A.shape[0])
        for kind in ("simple-exact", "lsc-exact"):
            k, res = krylov_iterations(A, b, BlockPreconditioner(A, n, ny, kind=kind))
            assert res <= 1e-6
            its[kind, ny] = k
    simple = its["simple-exact", 32] / its["simple-exact", 16]
    lsc = its["lsc-exact", 32] / its["lsc-exact", 16]
    assert simple >= 1.6, its
    assert lsc <= 0.8 * simple, its


def test_preconditioner_storage_per_unknown_saturates():
    """O(N) memory and work per application: the stored entries (hierarchy matrices and block
    factors; one application touches each a bounded number of times) per unknown grow by
    less from 32 x 8 to 64 x 16 than from 16 x 4 to 32 x 8 (the Galerkin stencils widen
    towards a limit), and by less than 20 % in the last step."""
    per = []
    for ny, n in ((16, 4), (32, 8), (64, 16)):
        A = _step_matrix(ny, n)
        per.append(BlockPreconditioner(A, n, ny).nnz / A.shape[0])
    assert per[2] - per[1] < per[1] - per[0], per
    assert per[2] < 1.2 * per[1], per


# ---- the surface (lubrication) coarse space (docs/projection.md section 5) -----------------
SURFACE = dict(kind="lsc", coarse=dict(colours=16))


@pytest.mark.parametrize("name", list(SCENES))
def test_surface_coarse_newton_krylov_reaches_the_coupled_solution(name):
    prob, x0 = _problem(name, 32, 8)
    coupled = pseudo_time(prob, x0, tol=1e-11, max_iter=100)
    sol, lin = solve_block(prob, x0, tol=1e-11, max_iter=100, linear_options=SURFACE)
    assert sol.residual <= 1e-11
    assert np.max(np.abs(sol.x - coupled.x)) <= 1e-8 * np.max(np.abs(coupled.x))


def test_coarse_basis_has_no_momentum_residual_and_probing_with_every_colour_is_exact():
    """With exact F-solves A0 [-F^-1 G z_j; z_j] vanishes on the momentum rows (derivation),
    and the probed coarse matrix with colours >= ny equals W^T A0 Phi from the stored basis."""
    import scipy.sparse.linalg as spla

    from fvsolver.solvers.full.surface_coarse import coarse_matrix, modes, responses, tests

    n, ny = 4, 16
    A = _step_matrix(ny, n)
    V, Q, Mr, Cr, _, _ = split(n, ny)
    A0 = A[np.concatenate([Mr, Cr])][:, np.concatenate([V, Q])].tocsr()
    nV = V.size
    F, G = A0[:nV, :nV], A0[:nV, nV:]
    fsolve = spla.splu(F.tocsc()).solve
    Z = modes(n, ny, ("s", "p", "ps"))
    W = tests(n, ny, ("sum", "moment", "moment2")).T.tocsr()
    Phi = sp.vstack([responses(F, G, Z, n, ny, fsolve), Z]).tocsr()
    APhi = (A0 @ Phi).toarray()
    assert np.max(np.abs(APhi[:nV])) <= 1e-9 * np.max(np.abs(APhi[nV:]))
    stored = W @ APhi[nV:]
    probed = coarse_matrix(A0, nV, Z, W, ny, fsolve, ny)
    assert np.allclose(probed, stored, rtol=0, atol=1e-9 * np.max(np.abs(stored)))
    assert np.linalg.cond(stored) < 1e10
    assert not np.allclose(coarse_matrix(A0, nV, Z, W, ny, fsolve, 4), stored,
                           rtol=0, atol=1e-3 * np.max(np.abs(stored)))


def test_exact_surface_coarse_space_removes_most_lsc_iterations():
    """LSC with exact inner solves on 32 x 8 (asymptotic start, dtau = 1e12): the coarse
    space of three modes per column with exact responses cuts the iterations at least in
    half (measured 26 -> 7 at the converged state)."""
    ny, n = 32, 8
    A = _step_matrix(ny, n, dtau=1e12)
    b = np.random.default_rng(0).standard_normal(A.shape[0])
    k0, r0 = krylov_iterations(A, b, BlockPreconditioner(A, n, ny, kind="lsc-exact"))
    m = BlockPreconditioner(A, n, ny, kind="lsc-exact",
                            coarse=dict(response="exact", prolong="exact", colours=None))
    k1, r1 = krylov_iterations(A, b, m)
    assert r0 <= 1e-6 and r1 <= 1e-6
    assert 2 * k1 <= k0, (k0, k1)
