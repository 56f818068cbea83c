"""linear = "multigrid" (fvsolver/solvers/full/column_multigrid.py): the column-multigrid-
preconditioned Newton-Krylov steps reach the coupled solver's discrete solution; the block
layout and the transfer operators."""


import numpy as np
import pytest
import scipy.sparse.linalg as spla

from fvsolver.solvers.full import pseudo_time
from fvsolver.solvers.full.column_multigrid import (
    ColumnMultigrid,
    MultigridLinear,
    _blocks,
    _columns,
    interp_1d,
    solve_column_multigrid,
)

from .scenes import SCENES, scene_problem

_problem = scene_problem


@pytest.mark.parametrize("name", list(SCENES))
def test_column_multigrid_reaches_the_coupled_solution(name):
    prob, x0 = _problem(name, 32, 8)
    coupled = pseudo_time(prob, x0, tol=1e-11, max_iter=100)
    sol, rep = solve_column_multigrid(prob, x0, tol=1e-11, max_iter=100)
    assert sol.residual <= 1e-11
    assert rep.inner_iterations > 0 and rep.preconditioners >= 1
    assert rep.residual_history[-1] == sol.residual
    scale = np.max(np.abs(coupled.x))
    assert np.max(np.abs(sol.x - coupled.x)) <= 1e-8 * scale
    # a solution of the same equations, not of a neighbouring problem: the coupled solver's
    # state has the column multigrid's residual
    assert np.max(np.abs(prob.residual(coupled.x))) <= 1e-11


def test_every_column_block_is_square():
    for n, ny in ((3, 8), (8, 32), (4, 5)):
        un, rw = _blocks(n, ny)
        ucol, rcol = _columns(n, ny)
        size = sum(s[0] * s[1] for s, _ in un.values())
        assert ucol.size == size == rcol.size
        for j in range(ny):
            assert np.sum(ucol == j) == np.sum(rcol == j), (n, ny, j)


def test_interpolation_is_exact_for_linear_fields_and_conserves_constants():
    nyc = 6
    pc, pf = interp_1d(nyc, False), interp_1d(nyc, True)
    xc = (np.arange(nyc) + 0.5) / nyc
    xf = (np.arange(2 * nyc) + 0.5) / (2 * nyc)
    fine = pc @ (1 + 2 * xc)
    np.testing.assert_allclose(fine[1:-1], (1 + 2 * xf)[1:-1], rtol=0, atol=1e-14)
    np.testing.assert_allclose(pc @ np.ones(nyc), np.ones(2 * nyc), rtol=0, atol=1e-15)
    faces_c, faces_f = np.arange(1, nyc) / nyc, np.arange(1, 2 * nyc) / (2 * nyc)
    g = np.sin(3 * faces_c)
    got = pf @ g
    np.testing.assert_allclose(got[1::2], g, rtol=0, atol=1e-15)  # coincident faces
    inner = got[2:-1:2]  # fine faces midway between two coarse faces
    np.testing.assert_allclose(inner, 0.5 * (g[:-1] + g[1:]), rtol=0, atol=1e-15)
    assert faces_f.size == got.size


def test_without_coarsening_the_preconditioner_is_the_exact_inverse():
    """ny = 4 is already the coarsest level: one cycle is the sparse LU solve, and GMRES
    converges in one iteration."""
    prob, x0 = _problem("reference", 4, 4)
    r = prob.residual(x0)
    lin = MultigridLinear(prob, prob.mass(), rtol=1e-12)
    lin.refresh(x0, r, 10.0)
    assert len(lin.lu.levels) == 1
    a = lin.lu.levels[0].A
    z = lin.lu(r)
    np.testing.assert_allclose(a @ z, r, rtol=0, atol=1e-10 * np.max(np.abs(r)))


def test_the_w_cycle_alone_converges_on_the_step_equation():
    """Richardson iterations with the W-cycle alone (no Krylov) converge on the step matrix
    of a 32 x 8 problem (measured error 0.38, 0.15, 0.085, ..., 0.003 after 8 cycles), so
    the block step and the coarse grids form a convergent iteration; a wrong transfer or
    block breaks it. (The V-cycle, the default, diverges as a stationary iteration, factor
    about 1.7: it is used only inside GMRES, docs/projection.md.)"""
    prob, x0 = _problem("reference", 32, 8)
    r = prob.residual(x0)
    lin = MultigridLinear(prob, prob.mass(), cycle="W")
    lin.refresh(x0, r, 1.0)
    mg: ColumnMultigrid = lin.lu
    A = mg.levels[0].A
    exact = spla.spsolve(A.tocsc(), r)
    x = np.zeros_like(r)
    errs = []
    for _ in range(8):
        x = x + mg(r - A @ x)
        errs.append(np.linalg.norm(x - exact) / np.linalg.norm(exact))
    assert errs[-1] < 1e-2 * errs[0], errs
