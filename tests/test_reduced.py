"""N1 = N2 = 0: the reduced problem (u and the fill level) solves the full solver's own
equations; its expanded state satisfies every full row, and it equals the full solve."""

import numpy as np
import pytest

from fvsolver.solvers.full import FullProblem, continuation, solve_full
from fvsolver.solvers.full.reduced import ReducedProblem, reducible

from .scenes import scene_problem


def _no_normal_stresses(prob):
    from fvsolver.model.rheology import Rheology, make_law

    rh = Rheology(prob.rheology.mu1, make_law(0.0, "N1"), make_law(0.0, "N2"))
    return FullProblem(prob.channel, rh, prob.theta, prob.epsilon, prob.froude, prob.I_char,
                       prob.nsigma, prob.ny)


def test_only_laws_without_normal_stresses_are_reduced():
    prob, _ = scene_problem("asymmetric, I-dependent laws", 16, 4)
    assert not reducible(prob)
    assert reducible(_no_normal_stresses(prob))
    with pytest.raises(ValueError, match="N1 = N2 = 0"):
        ReducedProblem(prob)


@pytest.mark.parametrize("name", ["asymmetric, I-dependent laws", "reference, Fr = 1"])
def test_the_reduced_solve_is_the_full_solve(name, monkeypatch):
    base, _ = scene_problem(name, 24, 6)
    prob = _no_normal_stresses(base)
    args = (prob.channel, prob.rheology, prob.theta, prob.epsilon, prob.froude)
    red = solve_full(*args, ny=24, nsigma=6, I_char=prob.I_char, tol=1e-11)
    assert red.counts.get("reduced") is True
    # every row of the full problem holds at the expanded state, not only the kept ones
    assert max(red.problem.residual_norms(red.x).values()) <= 1e-11
    monkeypatch.setattr(continuation, "reducible", lambda p: False)
    full = solve_full(*args, ny=24, nsigma=6, I_char=prob.I_char, tol=1e-11)
    assert "reduced" not in full.counts
    assert np.max(np.abs(red.x - full.x)) <= 1e-8 * np.max(np.abs(full.x))


def test_the_reduced_jacobian_is_the_dense_difference():
    base, _ = scene_problem("asymmetric, I-dependent laws", 8, 3)
    rp = ReducedProblem(_no_normal_stresses(base))
    xr = np.concatenate([np.full(rp.nu, 0.8), [0.6]])
    xr[:-1] += 0.05 * np.sin(np.arange(rp.nu))
    jac = rp.jacobian(xr).toarray()
    r0 = rp.residual(xr)
    dense = np.empty_like(jac)
    for k in range(rp.size):
        h = 1e-7 * max(1.0, abs(xr[k]))
        xp = xr.copy()
        xp[k] += h
        dense[:, k] = (rp.residual(xp) - r0) / h
    assert np.max(np.abs(jac - dense)) <= 1e-5 * np.max(np.abs(dense))
