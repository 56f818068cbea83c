"""method = "multigrid" on the half domain of a symmetric channel, and its Jacobian action
(fvsolver/solvers/full/newton_multigrid.py, grid_transfer.half_transfers, HalfProblem's
layout): the half transfers are the whole-domain ones on mirrored states, the half cycle's
solve is the whole domain's solution, and the central-difference action is the derivative."""

import dataclasses

import numpy as np
import pytest

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.io.case import load_case
from fvsolver.solvers.full import initial_state, pseudo_time
from fvsolver.solvers.full.gmres import step_action
from fvsolver.solvers.full.grid_transfer import half_transfers, transfers
from fvsolver.solvers.full.half import HalfProblem
from fvsolver.solvers.full.newton_multigrid import coarse_problem, layout, solve_multigrid

from .scenes import scene_problem
from .test_newton_multigrid import ROOT, assert_reference_residual_holds


@pytest.fixture(scope="module")
def half_state():
    """(HalfProblem, a mirror-symmetric state that is not steady) on 32x8, reference."""
    prob, x0 = scene_problem("reference", 32, 8)
    x = pseudo_time(prob, x0, tol=1e-3).x
    hp = HalfProblem(prob)
    return hp, hp.restrict(x)


def test_row_mirror_maps_the_half_residual_to_the_whole_one(half_state):
    hp, xh = half_state
    full, n, ny = hp.full, hp.full.nsigma, hp.full.ny
    r = full.residual(hp.expand(xh))
    m = hp.row_mirror()
    mapped = np.asarray(abs(m).sum(axis=1)).ravel() > 0
    assert np.max(np.abs(r)) > 1e-4  # not a steady state: the check has something to see
    assert np.max(np.abs((m @ hp.residual(xh) - r)[mapped])) <= 1e-10 * np.max(np.abs(r))
    # left out: the n centreline y-momentum rows (zero there), the continuity row of cell
    # (0, ny - 1) (its mirror holds the constraint) and the right contact line's row
    rs = full.row_slices()
    left_out = set(np.nonzero(~mapped)[0])
    expected = {rs["y"].start + k * (ny - 1) + ny // 2 - 1 for k in range(n)}
    expected |= {rs["c"].start + ny - 1, rs["edges"].start + 1}
    assert left_out == expected


def test_half_transfers_are_the_whole_domain_maps_on_mirrored_states(half_state, rng):
    hp, xh = half_state
    hc = coarse_problem(hp)
    assert isinstance(hc, HalfProblem) and hc.full.ny == hp.full.ny // 2
    p, r, q = half_transfers(hc, hp)
    pf, rf, qf = transfers(hc.full, hp.full)
    xc = rng.standard_normal(hc.size)
    np.testing.assert_allclose(hp.expand(p @ xc), pf @ hc.expand(xc), atol=1e-13)
    np.testing.assert_allclose(hc.expand(q @ xh), qf @ hp.expand(xh), atol=1e-13)
    rh = rng.standard_normal(hp.size)
    np.testing.assert_allclose(r @ rh, (rf @ (hp.row_mirror() @ rh))[hc.rows], atol=1e-13)
    # and on the residual of the mirrored state itself
    rr = hp.full.residual(hp.expand(xh))
    np.testing.assert_allclose(r @ hp.residual(xh), (rf @ rr)[hc.rows], atol=1e-13)


def test_half_layout_is_the_whole_layout_of_the_left_columns(half_state):
    hp, _ = half_state
    ucol, rcol = layout(hp)
    assert ucol.size == rcol.size == hp.size
    assert ucol.max() == rcol.max() == hp.columns - 1
    a, b = hp.offsets["s"]
    np.testing.assert_array_equal(ucol[a:b], np.arange(hp.columns))


def test_an_odd_half_is_not_coarsened():
    prob, _ = scene_problem("reference", 12, 4)  # 6 columns, coarse 6: a half of 3
    hc = coarse_problem(HalfProblem(prob))
    assert hc is not None and hc.columns == 3 and coarse_problem(hc) is None


@pytest.mark.parametrize("name", ["reference", "reference, Fr = 1"])
def test_half_domain_multigrid_reaches_the_whole_domain_solution(name):
    prob, x0 = scene_problem(name, 32, 8)
    whole = pseudo_time(prob, x0, tol=1e-11, max_iter=100)
    hp = HalfProblem(prob)
    sol, lin = solve_multigrid(hp, hp.restrict(x0), tol=1e-11, max_iter=100)
    assert sol.residual <= 1e-11 and lin.krylov_iterations > 0
    assert len(lin.mg.grids) >= 3 and all(isinstance(g.prob, HalfProblem)
                                          for g in lin.mg.grids)
    x = hp.expand(sol.x)
    assert np.max(np.abs(x - whole.x)) <= 1e-8 * np.max(np.abs(whole.x))
    assert_reference_residual_holds(prob, x, name)


def test_central_action_is_the_derivative_where_the_forward_one_is_not():
    """On the clustered columns the forward difference (1e-7 of the scale) is wrong by
    1.8e-6 relative here (5e-5 at 128x32), the central one (1e-6) agrees with a
    Richardson-extrapolated derivative (central differences at 1e-5 and 5e-6) to 5e-10."""
    prob, _ = scene_problem("reference", 32, 8)
    prob = dataclasses.replace(prob, clustering=0.7)
    case = load_case(ROOT / "parabola-29deg")
    x0 = initial_state(prob, solve_asymptotic(case.channel, case.rheology, case.theta,
                                              case.epsilon, case.I_char))
    x = pseudo_time(prob, x0, tol=1e-9).x
    mass = prob.mass()
    rng = np.random.default_rng(3)
    v = rng.standard_normal(prob.size) * prob.scales(x)
    scale = prob.scales(x)
    big = float(np.max(np.abs(v) / scale))

    def central(c):
        h = c / big
        return (prob.residual(x + h * v) - prob.residual(x - h * v)) / (2 * h)

    truth = (4 * central(5e-6) - central(1e-5)) / 3  # error O(h^4)
    exact = mass * v - truth
    err = {c: np.linalg.norm(step_action(prob, mass, x, 1.0, central=c)(v) - exact)
           / np.linalg.norm(truth) for c in (True, False)}
    assert err[True] < 1e-8 and err[False] > 100 * err[True], err


def test_auto_takes_the_multigrid_where_the_lu_does_not_fit(monkeypatch):
    from fvsolver.solvers import memory
    from fvsolver.solvers.full.linear import Linear
    from fvsolver.solvers.full.newton_multigrid import NewtonMultigridLinear, auto_linear

    prob, _ = scene_problem("reference", 32, 8)
    hp = HalfProblem(prob)
    odd = HalfProblem(scene_problem("reference", 12, 4)[0])  # 6 columns: coarsens once only
    monkeypatch.setattr(memory, "available_memory_bytes", lambda: 64e9)
    assert type(auto_linear(hp, hp.mass())) is Linear  # the LU fits
    monkeypatch.setattr(memory, "available_memory_bytes", lambda: 1e6)
    assert isinstance(auto_linear(hp, hp.mass()), NewtonMultigridLinear)
    assert isinstance(auto_linear(prob, prob.mass()), NewtonMultigridLinear)
    assert type(auto_linear(odd, odd.mass())) is Linear
    assert not memory.multigrid_coarsens(12, True) and memory.multigrid_coarsens(32, True)
    assert memory.multigrid_coarsens(16, False) and not memory.multigrid_coarsens(12, True)


def test_check_accepts_a_grid_only_the_multigrid_fits(monkeypatch):
    from fvsolver.errors import InputError
    from fvsolver.io import resources

    lu = resources.full_memory_bytes_for(1024, 256, False, True)
    mg = resources.full_memory_bytes_for(1024, 256, False, False, multigrid=True)
    assert mg < lu
    monkeypatch.setattr(resources, "available_memory_bytes", lambda: (lu + mg) / 2)
    kw = dict(full=True, transient=False, symmetric=False)
    resources.refuse_oversized(1024, 256, linear="auto", **kw)  # auto: the multigrid
    with pytest.raises(InputError, match="would need about"):
        resources.refuse_oversized(1024, 256, linear="pardiso", **kw)
    with pytest.raises(InputError):  # the transient solves with an LU
        resources.refuse_oversized(1024, 256, linear="auto", full=True, transient=True,
                                   symmetric=False)
