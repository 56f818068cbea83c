"""The full solver's settings object: defaults, changes by name, refusals."""

import pytest

from fvsolver.errors import InputError
from fvsolver.solvers.full import SolverSettings


def test_changes_by_name_make_a_new_frozen_object():
    s = SolverSettings()
    t = s.replace(tol=1e-10, sequence=False)
    assert (t.tol, t.sequence, s.tol, s.sequence) == (1e-10, False, 1e-8, True)
    with pytest.raises(AttributeError):
        t.tol = 1.0  # frozen


def test_an_unknown_setting_lists_the_allowed_ones():
    with pytest.raises(TypeError, match="unknown solver setting.*'tolerance'.*allowed.*'tol'"):
        SolverSettings().replace(tolerance=1e-9)


@pytest.mark.parametrize("bad", [dict(control="volume"), dict(tol=0.0), dict(max_iter=0),
                                 dict(dtau0=-1.0), dict(delta=-1e-6)])
def test_out_of_range_settings_are_refused(bad):
    with pytest.raises(InputError):
        SolverSettings(**bad)


def test_multigrid_linear_back_end_reaches_the_lu_solution(tmp_path):
    """[solver] linear = "multigrid" (method = "full"): the implicit steps solved by GMRES
    preconditioned by the column-block multigrid; it reaches the coupled (LU) solution."""
    from pathlib import Path

    import numpy as np

    from fvsolver.io.case import load_case
    from fvsolver.solvers.full import solve_full

    root = Path(__file__).resolve().parents[1] / "cases" / "parabola-29deg"
    sets = ["grid.ny=16", "grid.nsigma=4", "solver.tolerance=1e-11"]
    proj = load_case(root, sets + ["solver.linear=multigrid"])
    lu = load_case(root, sets + ["solver.linear=superlu"])
    assert proj.method == "full" and proj.solver_settings().linear == "multigrid"
    args = (proj.channel, proj.rheology, proj.theta, proj.epsilon, proj.froude)
    a = solve_full(*args, ny=16, nsigma=4, I_char=proj.I_char, settings=proj.solver_settings())
    b = solve_full(*args, ny=16, nsigma=4, I_char=lu.I_char, settings=lu.solver_settings())
    assert "half_domain" not in a.counts  # the multigrid solves the whole domain
    assert np.max(np.abs(a.x - b.x)) <= 1e-8 * np.max(np.abs(b.x))


def test_an_unknown_linear_solver_is_refused():
    with pytest.raises(InputError, match="linear solver 'umfpack'.*allowed"):
        SolverSettings(linear="umfpack")


def test_method_projection_runs_the_pressure_correction_linear_solver():
    """method = "projection" is the full solver with the projection sweep for its steps
    (docs/projection.md); another linear back-end with it is refused, naming the key."""
    from pathlib import Path

    from fvsolver.io.case import load_case

    root = Path(__file__).resolve().parents[1] / "cases" / "parabola-29deg"
    case = load_case(root, ["solver.method=projection"])
    assert case.method == "full" and case.solver_settings().linear == "projection"
    with pytest.raises(InputError, match="allowed: 'auto'") as err:
        load_case(root, ["solver.method=projection", "solver.linear=superlu"])
    assert err.value.key == "solver.linear"
