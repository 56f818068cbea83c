"""method = "multigrid" (fvsolver/solvers/full/newton_multigrid.py): GMRES steps preconditioned
by a cycle over rediscretised coarse grids reach the coupled solution; the transfers; the
two-grid cycle contracts on the step matrix."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from fvsolver.errors import InputError
from fvsolver.io.case import load_case
from fvsolver.solvers.full import prolong, pseudo_time, solve_full
from fvsolver.solvers.full.grid_transfer import (
    interp_matrix,
    prolongation,
    row_restriction,
    state_restriction,
)
from fvsolver.solvers.full.newton_multigrid import (
    NewtonMultigrid,
    contraction,
    solve_multigrid,
)
from fvsolver.verification.reference import reference_residual

from .scenes import SCENES, scene_problem

ROOT = Path(__file__).resolve().parents[1] / "cases"


def _pair(ny=16, n=8, nyc=8, nc=4):
    fine, _ = scene_problem("reference", ny, n)
    return fine, dataclasses.replace(fine, ny=nyc, nsigma=nc)


@pytest.mark.parametrize("coarse", [(8, 4), (8, 8)])
def test_prolongation_is_the_matrix_of_prolong(coarse, rng):
    fine, pc = _pair(nyc=coarse[0], nc=coarse[1])
    P = prolongation(pc, fine)
    for _ in range(3):
        z = rng.standard_normal(pc.size)
        np.testing.assert_allclose(P @ z, prolong(pc, z, fine), rtol=0, atol=1e-13)


def test_transfers_are_exact_on_linear_fields():
    fine, pc = _pair()
    a, b, c = 0.7, -0.4, 1.3

    def fields(prob):
        n = prob.nsigma
        sc, sf = (np.arange(n) + 0.5) / n, np.arange(1, n) / n
        xc, xf = prob.xi_centres, prob.xi_faces

        def lin(sg, xi):
            return a + b * sg[:, None] + c * xi[None, :]

        return dict(u=lin(sc, xc), v=lin(sc, xf), w=lin(sf, xc),
                    p=(1 - sc)[:, None] * (a + c * xc)[None, :], s=a + c * xc)

    f, g = fields(fine), fields(pc)
    xf = fine.pack(f["u"], f["v"], f["w"], f["p"], f["s"], -1.1, 0.9)
    xc = pc.pack(g["u"], g["v"], g["w"], g["p"], g["s"], -1.1, 0.9)
    # cell averages / injection: exact for linear fields (uniform columns)
    np.testing.assert_allclose(state_restriction(pc, fine) @ xf, xc, rtol=0, atol=1e-14)
    # the prolongation: p (zero at the surface, extrapolated in xi), s and the contact lines
    # exactly; u, v, w (zero at the base and the contact lines) exactly between the
    # outermost coarse points
    up = fine.unpack(prolongation(pc, fine) @ xc)
    np.testing.assert_allclose(up["p"], f["p"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(up["s"], f["s"], rtol=0, atol=1e-14)
    assert (up["yl"], up["yr"]) == (-1.1, 0.9)
    inner = (fine.xi_centres > pc.xi_centres[0]) & (fine.xi_centres < pc.xi_centres[-1])
    n = fine.nsigma
    above = (np.arange(n) + 0.5) / n > 0.5 / pc.nsigma
    np.testing.assert_allclose(up["u"][np.ix_(above, inner)], f["u"][np.ix_(above, inner)],
                               rtol=0, atol=1e-14)
    # 1-D: interpolation with a fixed zero end point is the straight line through it
    m = interp_matrix([0.25, 0.75], [0.1, 0.5, 0.9], lo=0.0)
    np.testing.assert_allclose(m @ [0.25, 0.75], [0.1, 0.5, 0.9], rtol=0, atol=1e-15)


def test_row_restriction_is_a_weighted_mean_with_the_constraint_injected():
    fine, pc = _pair()
    R = row_restriction(pc, fine)
    np.testing.assert_allclose(np.asarray(R.sum(axis=1)).ravel(), 1.0, rtol=0, atol=1e-14)
    c0, cf = pc.row_slices()["c"].start, fine.row_slices()["c"].start
    row = R.getrow(c0).toarray().ravel()
    assert row[cf] == 1.0 and np.count_nonzero(row) == 1
    assert R[:, cf].nnz == 1  # the fine constraint feeds the coarse constraint only
    e0, ef = pc.row_slices()["edges"].start, fine.row_slices()["edges"].start
    assert R[e0, ef] == 1.0 and R[e0 + 1, ef + 1] == 1.0


@pytest.mark.parametrize("dtau", [1.0, 1e12])
def test_two_grid_cycle_contracts_on_the_step_matrix(dtau):
    """Measured (docs/projection.md section 6): error reduction 0.22-0.32 per two-grid cycle
    on 16x4 ... 128x32, while the column-block smoother alone does not converge (factor
    0.9-1.3); a wrong transfer or coarse operator breaks it."""
    prob, x0 = scene_problem("reference", 32, 8)
    x = pseudo_time(prob, x0, tol=1e-10).x
    mg = NewtonMultigrid(prob, x, levels=2).factor(dtau)
    f = contraction(mg, cycles=10)
    assert np.exp(np.mean(np.log(f[4:]))) < 0.45, f
    alone = NewtonMultigrid(prob, x, levels=2).factor(dtau)
    alone.grids[0].P = alone.grids[0].P * 0.0  # no coarse correction: the smoother alone
    g = contraction(alone, cycles=10)
    assert np.exp(np.mean(np.log(g[4:]))) > 0.8, g


@pytest.mark.parametrize("name", list(SCENES))
def test_multigrid_reaches_the_coupled_solution_and_the_reference_residual(name):
    prob, x0 = scene_problem(name, 32, 8)
    coupled = pseudo_time(prob, x0, tol=1e-11, max_iter=100)
    sol, lin = solve_multigrid(prob, x0, tol=1e-11, max_iter=100)
    assert sol.residual <= 1e-11 and lin.krylov_iterations > 0
    assert len(lin.mg.grids) >= 3  # a multigrid cycle, not a two-grid or an LU
    assert np.max(np.abs(sol.x - coupled.x)) <= 1e-8 * np.max(np.abs(coupled.x))
    assert_reference_residual_holds(prob, sol.x, name)


def assert_reference_residual_holds(prob, x, name, tol=1e-9):
    """The NumPy transcription of the discrete equations holds at the whole state x."""
    f = prob.unpack(x)
    case = load_case(ROOT / SCENES[name][0])
    ref = reference_residual(f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"],
                             channel=case.channel, rheology=case.rheology, theta=case.theta,
                             eps=case.epsilon, froude=prob.froude, i_char=case.I_char,
                             delta=prob.delta)
    for key in ("x", "y", "z", "c", "edges"):
        assert np.max(np.abs(ref[key])) <= tol, key
    assert abs(ref["constraint"]) <= tol


def test_method_multigrid_in_a_case_solves_the_half_domain_to_the_lu_solution():
    root = ROOT / "parabola-29deg"
    sets = ["grid.ny=16", "grid.nsigma=4", "solver.tolerance=1e-11", "grid.clustering=0"]
    mg = load_case(root, sets + ["solver.method=multigrid"])
    lu = load_case(root, sets + ["solver.linear=superlu"])
    assert mg.method == "full" and mg.solver_settings().linear == "newton-multigrid"
    args = (mg.channel, mg.rheology, mg.theta, mg.epsilon, mg.froude)
    a = solve_full(*args, ny=16, nsigma=4, I_char=mg.I_char, settings=mg.solver_settings())
    b = solve_full(*args, ny=16, nsigma=4, I_char=lu.I_char, settings=lu.solver_settings())
    assert a.counts.get("half_domain") and b.counts.get("half_domain")  # symmetric channel
    assert np.max(np.abs(a.x - b.x)) <= 1e-8 * np.max(np.abs(b.x))
    whole = solve_full(*args, ny=16, nsigma=4, I_char=mg.I_char,
                       settings=mg.solver_settings().replace(symmetry=False))
    assert "half_domain" not in whole.counts
    assert np.max(np.abs(whole.x - b.x)) <= 1e-8 * np.max(np.abs(b.x))


def test_method_multigrid_refuses_another_linear_solver():
    with pytest.raises(InputError, match="method = 'multigrid'") as err:
        load_case(ROOT / "parabola-29deg", ["solver.method=multigrid", "solver.linear=superlu"])
    assert err.value.key == "solver.linear"


def test_column_layout_is_the_column_multigrids():
    from fvsolver.solvers.full.column_multigrid import _columns
    from fvsolver.solvers.full.newton_multigrid import columns_of

    for n, ny in ((3, 8), (8, 32), (4, 5)):
        for a, b in zip(columns_of(n, ny), _columns(n, ny)):
            np.testing.assert_array_equal(a, b)


def test_gmres_with_the_cycle_converges_at_small_dtau():
    """Measured (docs/projection.md section 6, small dtau): at dtau = 1e-4 from the asymptotic
    start the continuity rows' direct dependence on the surface and the contact lines, O(1)
    against the O(dtau) lubrication path through which a column block controls its surface,
    made the column-block smoother diverge (sweep radius 1.5e3 at 16x4) and GMRES stall at a
    residual 0.95 after 150 iterations; the cycle built without those terms (GMRES still on
    the whole step matrix) converges in 35. The default; geometry=True is the old cycle."""
    from fvsolver.solvers.full.gmres import right_gmres

    prob, x0 = scene_problem("reference", 16, 4)
    jac = prob.jacobian(x0)
    A = (sp.diags(prob.mass() / 1e-4) - jac).tocsr()  # the whole step matrix
    b = np.random.default_rng(1).standard_normal(prob.size)
    its = {}
    for geometry in (False, True):
        mg = NewtonMultigrid(prob, x0, jac=jac, geometry=geometry, woodbury_below=0.0)
        mg.factor(1e-4)
        z, res, k = right_gmres(lambda v: A @ v, mg, b, 1e-7, 60)
        its[geometry] = k if res <= 1e-7 else None
        if its[geometry] is not None:  # the true residual, not only GMRES's own
            assert np.linalg.norm(A @ z - b) <= 1e-6 * np.linalg.norm(b)
    assert its[False] is not None and its[False] <= 45, its
    assert its[True] is None, its  # the old cycle: the failure this guards against
    # the default cycle is the one without the geometry terms
    assert not NewtonMultigrid(prob, x0, jac=jac, levels=2).geometry


def test_woodbury_correction_for_the_dropped_geometry_terms_keeps_gmres_flat():
    """The dropped terms are nonzero in the ny + 2 geometry columns only, so the cycle for the
    reduced matrix leaves GMRES about ny + 2 extra iterations at small dtau (measured 35, 53,
    86, 150 at 16x4 ... 128x32, dtau = 1e-4); corrected exactly by Sherman-Morrison-Woodbury
    (ny + 2 cycles per factorisation) 23, 24, 27."""
    from fvsolver.solvers.full.gmres import right_gmres

    prob, x0 = scene_problem("reference", 32, 8)
    jac = prob.jacobian(x0)
    A = (sp.diags(prob.mass() / 1e-4) - jac).tocsr()
    b = np.random.default_rng(1).standard_normal(prob.size)
    its = {}
    for below in (0.0, 1e-3):
        mg = NewtonMultigrid(prob, x0, jac=jac, woodbury_below=below).factor(1e-4)
        z, res, k = right_gmres(lambda v: A @ v, mg, b, 1e-7, 80)
        assert res <= 1e-7 and np.linalg.norm(A @ z - b) <= 1e-6 * np.linalg.norm(b)
        its[below] = k
    assert its[1e-3] <= 32 and its[0.0] >= 40, its


def test_without_geometry_drops_only_the_continuity_rows_geometry_terms():
    from fvsolver.solvers.full.newton_multigrid import without_geometry

    prob, x0 = scene_problem("reference", 16, 4)
    jac = sp.csr_matrix(prob.jacobian(x0))
    d = (jac - without_geometry(jac, prob)).tocoo()
    rs, a, b = prob.row_slices()["c"], prob.offsets["s"][0], prob.offsets["yr"][1]
    assert d.nnz > 0
    assert np.all((d.row > rs.start) & (d.row < rs.stop) & (d.col >= a) & (d.col < b))
    # every such entry is gone; the constraint row (c[0, 0]) keeps its d/ds
    kept = without_geometry(jac, prob).tocsr()
    assert kept[rs.start + 1 : rs.stop, a:b].nnz == 0 and kept[rs.start, a:b].nnz > 0
