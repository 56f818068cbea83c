"""method = "projection" (fvsolver/solvers/full/projection.py, projection_surface.py): the
pressure-correction sweep (line predictor, surface 1-D solve, pressure multigrid) as the
preconditioner of the pseudo-time steps reaches the coupled solution; its pieces against
dense solves."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from fvsolver.solvers.full import pseudo_time
from fvsolver.solvers.full.pressure_multigrid import stencil_matrix
from fvsolver.solvers.full.projection import ProjectionSweep, solve_projection, velocity_layout
from fvsolver.solvers.full.projection_surface import SurfaceSolve
from fvsolver.verification.reference import reference_residual

from .scenes import SCENES, scene_problem


@pytest.fixture(scope="module")
def converged():
    """The reference scene at 32 x 8: the coupled steady state and its step matrix."""
    prob, x0 = scene_problem("reference", 32, 8)
    x = pseudo_time(prob, x0, tol=1e-11, max_iter=100).x
    A = (sp.diags(prob.mass() / 1.0) - prob.jacobian(x)).tocsr()
    return prob, x, A, ProjectionSweep(prob, x, A)


@pytest.mark.parametrize("name", list(SCENES))
def test_projection_reaches_the_coupled_solution(name):
    prob, x0 = scene_problem(name, 32, 8)
    coupled = pseudo_time(prob, x0, tol=1e-11, max_iter=100)
    sol, rep = solve_projection(prob, x0, tol=1e-11, max_iter=100)
    assert sol.residual <= 1e-11
    assert rep.inner_iterations > 0 and rep.preconditioners >= 1
    assert rep.residual_history[-1] == sol.residual
    scale = np.max(np.abs(coupled.x))
    assert np.max(np.abs(sol.x - coupled.x)) <= 1e-8 * scale
    # the NumPy reference residual (its own transcription of the scheme) of the state
    f = prob.unpack(sol.x)
    ref = reference_residual(f["u"], f["v"], f["w"], f["p"], f["s"], f["yl"], f["yr"],
                             channel=prob.channel, rheology=prob.rheology, theta=prob.theta,
                             eps=prob.epsilon, froude=prob.froude, i_char=prob.I_char,
                             delta=prob.delta)
    rc = ref["c"].copy()
    rc[0, 0] = 0.0
    worst = max(np.max(np.abs(ref[k])) for k in ("x", "y", "z", "edges"))
    assert max(worst, np.max(np.abs(rc)), abs(ref["constraint"])) <= 1e-10


def test_predictor_is_the_dense_solve_of_each_column_line(converged):
    """Every line block (one field, one column: u with the x-rows, v with the y-rows, w and
    the top p with the z-rows), cut from the dense step matrix by the state layout, solved
    densely, equals the predictor's banded solve."""
    prob, x, A, sweep = converged
    n, ny = prob.nsigma, prob.ny
    Ad = A.toarray()
    rs = prob.row_slices()
    r = np.random.default_rng(1).standard_normal(prob.size)
    got = sweep.pred.solve(r)
    want = np.zeros(prob.size)
    off = prob.offsets
    for j in range(ny):
        lines = [([off["u"][0] + k * ny + j for k in range(n)],
                  [rs["x"].start + k * ny + j for k in range(n)]),
                 ([off["w"][0] + k * ny + j for k in range(n - 1)]
                  + [off["p"][0] + (n - 1) * ny + j],
                  [rs["z"].start + k * ny + j for k in range(n)])]
        if j < ny - 1:
            lines.append(([off["v"][0] + k * (ny - 1) + j for k in range(n)],
                          [rs["y"].start + k * (ny - 1) + j for k in range(n)]))
        for cols, rows in lines:
            want[cols] = np.linalg.solve(Ad[np.ix_(rows, cols)], r[rows])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * np.max(np.abs(want)))
    assert np.count_nonzero(want) == sweep.pred.cols.size  # every velocity and p_top


def test_surface_problem_is_the_dense_schur_complement_and_solves_it(converged):
    """T = W A (Z - P Fl^-1 A_V Z), probed with 15 colours on 32 columns, equals the same
    product computed densely (Fl inverted densely); its solve satisfies the 1-D problem."""
    prob, x, A, sweep = converged
    surf = sweep.surface
    Ad = A.toarray()
    Z, W = surf.Z.toarray(), surf.W.toarray()
    cols, rows = sweep.pred.cols, sweep.pred.rows
    F = Ad[np.ix_(rows, cols)]
    fid = np.repeat([0, 1, 2], [prob.nsigma * prob.ny, prob.nsigma * (prob.ny - 1),
                                prob.nsigma * prob.ny])
    Fl = np.where(fid[:, None] == fid[None, :], F, 0.0)  # the fields decoupled
    _, _, _, jid = velocity_layout(prob)
    Fl = np.where(jid[:, None] == jid[None, :], Fl, 0.0)  # and the columns
    resp = np.zeros_like(Z)
    resp[cols] = np.linalg.solve(Fl, (Ad @ Z)[rows])
    T = W @ Ad @ (Z - resp)
    np.testing.assert_allclose(surf.T, T, rtol=0, atol=1e-9 * np.max(np.abs(T)))
    assert np.count_nonzero(np.abs(T[1:-2, :-2]) > 1e-12 * np.max(np.abs(T))) > 3 * prob.ny
    rhs = np.random.default_rng(2).standard_normal(prob.ny + 2)
    a = surf.lu.solve(rhs)
    np.testing.assert_allclose(T @ a, rhs, rtol=0, atol=1e-9 * np.max(np.abs(rhs)))
    exact = SurfaceSolve(prob, x, A, sweep.pred, exact=True)
    np.testing.assert_allclose(exact.T, surf.T, rtol=0, atol=1e-12 * np.max(np.abs(T)))


def test_pressure_operator_is_the_schur_complement_with_the_predictor_diagonal(converged):
    """The pressure multigrid's operator (kappa = 1/diag of the lines) against the algebraic
    D K G = -A_cV K A_Vp of the step matrix: the same sign and, on the interior rows, the
    same diagonal within 10 % (the geometric operator is the continuous one rediscretised;
    measured 5 %)."""
    prob, x, A, sweep = converged
    n, ny = prob.nsigma, prob.ny
    pc = np.arange(*prob.offsets["p"])
    cr = np.arange(prob.row_slices()["c"].start, prob.row_slices()["c"].stop)
    pr = sweep.pred
    K = sp.diags(1.0 / pr.diag)
    S = -(A[cr][:, pr.cols] @ K @ A[pr.rows][:, pc]).toarray()
    G = stencil_matrix(sweep.poisson.levels[0].C)
    inner = [k * ny + j for k in range(1, n - 1) for j in range(2, ny - 2)]
    ds, dg = np.diag(S)[inner], np.diag(G)[inner]
    assert np.all(ds < 0) and np.all(dg < 0)
    assert np.max(np.abs(dg / ds - 1.0)) < 0.1


def test_the_sweep_preconditions_gmres(converged):
    """GMRES on the step matrix with the sweep converges to 1e-8 in at most 100 iterations
    (measured 50); without a preconditioner it does not in 300 (1018 unknowns)."""
    prob, x, A, sweep = converged
    r = np.random.default_rng(0).standard_normal(prob.size)
    counts = []
    for M in (sweep, None):
        count = [0]
        op = spla.LinearOperator(A.shape, matvec=lambda v, M=M: A @ (M(v) if M else v))
        y, _ = spla.gmres(op, r, rtol=1e-8, atol=0, restart=300, maxiter=1,
                          callback=lambda _, c=count: c.__setitem__(0, c[0] + 1),
                          callback_type="pr_norm")
        z = sweep(y) if M else y
        counts.append((count[0], np.linalg.norm(A @ z - r) / np.linalg.norm(r)))
    assert counts[0][0] <= 100 and counts[0][1] < 1e-7, counts
    assert counts[1][1] > 1e-3, counts


def test_cli_method_projection_equals_full(tmp_path):
    """`fvsolver run --set solver.method=projection` exits 0 and writes the solution of
    method = "full" (both at tolerance 1e-11, 16 x 4, the reference case)."""
    from pathlib import Path

    from fvsolver.front.cli import main
    from fvsolver.io import netcdf

    case = Path(__file__).resolve().parents[1] / "cases" / "parabola-29deg"
    out = {}
    for m in ("full", "projection"):
        args = ["run", str(case), "--out", str(tmp_path / m), "--quiet", "--set",
                f"solver.method={m!r}".replace("'", '"'), "--set", "grid.ny=16", "--set",
                "grid.nsigma=4", "--set", "output.figures=false", "--set",
                "solver.tolerance=1e-11"]
        assert main(args) == 0
        out[m] = netcdf.read(tmp_path / m / "solution.nc")[0]
    for key in ("u", "v", "w", "p", "s"):
        a, b = np.asarray(out["full"][key]), np.asarray(out["projection"][key])
        assert np.max(np.abs(a - b)) <= 1e-8 * np.max(np.abs(out["full"]["u"])), key
