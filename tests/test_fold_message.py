"""Exit 3 at a fold names the fold of the case's own eps, where its mode lives and what may
move it (issue 15, item 3)."""

import re
from pathlib import Path

import numpy as np
import pytest

from fvsolver.errors import SolverError
from fvsolver.front.cli import main
from fvsolver.io.case import load_case
from fvsolver.solvers.full import FullProblem, solve_full
from fvsolver.solvers.full.continuation import path_legs
from fvsolver.solvers.full.diagnostics import column_bands, mode_shares
from fvsolver.solvers.full.families import family, natural_limit

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "parabola-29deg"
FOLD = re.compile(r"finds a fold of the steady branch at \(eps, Fr\) = \(([0-9.]+), ([0-9.]+)\)")
#: the fold located by pseudo-arclength continuation (|dFr/ds| <= 1e-6 by regula falsi)
#: against the bracket of natural continuation (bisected to 1e-5)
SLACK = 1e-5


def _case(ny, n, froude=0.0):
    return load_case(CASE, [f"grid.ny={ny}", f"grid.nsigma={n}", f"flow.froude={froude}"])


def _fold(case, froude):
    with pytest.raises(SolverError) as info:
        solve_full(case.channel, case.rheology, case.theta, case.epsilon, froude, ny=case.ny,
                   nsigma=case.nsigma, I_char=case.I_char)
    msg = str(info.value)
    m = FOLD.search(msg)
    assert m is not None, msg
    return (float(m.group(1)), float(m.group(2))), msg, info.value.solution


def test_the_path_reaches_the_target_eps_before_it_moves_fr():
    assert path_legs((0.02, 0.0, None), (0.09, 4.0, None)) == [
        ((0.02, 0.0, None), (0.09, 0.0, None)), ((0.09, 0.0, None), (0.09, 4.0, None))]
    assert path_legs((0.09, 3.6, None), (0.09, 4.0, None)) == [
        ((0.09, 3.6, None), (0.09, 4.0, None))]
    assert path_legs((0.02, 0.0, 1.2), (0.3, 0.0, 1.5)) == [((0.02, 0.0, 1.2), (0.3, 0.0, 1.5))]


def test_exit_3_names_the_fold_at_the_cases_eps_whatever_the_target():
    case = _case(16, 4)
    (e5, f5), msg, sol = _fold(case, 5.0)
    (e4, f4), _, _ = _fold(case, 4.0)
    # at the case's own eps, and the same for both targets (on the old diagonal path in
    # (eps, Fr) the reported fold moved with the target)
    assert e5 == e4 == case.epsilon
    assert abs(f5 - f4) < 1e-5
    assert sol.counts["fold"][0] == case.epsilon and abs(sol.counts["fold"][1] - f5) < 1e-5
    # natural continuation in Fr at eps = 0.09 (Newton from the previous state), run here
    # from a converged Fr = 3 state, converges up to that fold and not beyond it
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, 3.0,
                       case.I_char, case.nsigma, case.ny)
    x3 = solve_full(case.channel, case.rheology, case.theta, case.epsilon, 3.0, ny=16,
                    nsigma=4, I_char=case.I_char).x
    last, failed, _ = natural_limit(family(prob, "froude"), 3.0, x3, 5.0, 0.05, 1e-5)
    assert failed is not None and failed - last < 2e-5
    assert last - SLACK <= f5 <= failed + SLACK, (last, failed, f5)
    # what the message says about the fold
    assert "in Fr at eps = 0.09" in msg
    for part in ("null vector", "by column, all unknowns", "by column, u alone", "by unknown",
                 "peaks in the cell", "I = ", "mu_2", "what may move the fold", "the grid",
                 "the law", "the regularisation"):
        assert part in msg, part
    lines = msg.split("\n")
    assert len(lines[0]) + len("fvsolver: solver error: ") < 120
    assert all(len(line) < 120 for line in lines), max(lines, key=len)
    # the mode lives at the contact lines (measured: 95 % of u's share in the 2 columns
    # next to each contact line on 16 x 4, 25 % of the columns)
    u_edge = float(re.search(r"u alone: the 2 next to each contact line ([0-9.]+) %",
                             msg).group(1))
    assert u_edge > 50.0


def test_the_exit_3_message_on_the_terminal_keeps_its_lines_short(tmp_path, capsys):
    assert main(["run", str(CASE), "--out", str(tmp_path), "--quiet", "--set", "grid.ny=16",
                 "--set", "grid.nsigma=4", "--set", "flow.froude=5",
                 "--set", "output.figures=false"]) == 3
    err = capsys.readouterr().err
    assert "fvsolver: solver error: " in err and FOLD.search(err)
    saved = str(tmp_path / "restart.nc")
    assert f"the last good state is saved in (resume with --resume)\n  {saved}\n" in err
    ours = [line for line in err.splitlines() if line.strip() != saved]  # not the path
    assert all(len(line) < 120 for line in ours), max(ours, key=len)


def test_mode_shares_count_each_unknown_in_its_column_band():
    case = _case(16, 4)
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, 0.0,
                       case.I_char, case.nsigma, case.ny)
    x = np.ones(prob.size)
    band, few = column_bands(16)
    assert few == 2 and list(band[:5]) == [0, 0, 1, 1, 2] and list(band[-3:]) == [1, 0, 0]
    a, _ = prob.offsets["u"]
    dx = np.zeros(prob.size)
    dx[a + 3 * 16 + 1] = 1.0  # u in the top row, column 2 of 16
    m = mode_shares(prob, x, dx)
    assert m["bands"] == [1.0, 0.0, 0.0] and m["blocks"]["u"] == 1.0
    assert m["peak"] == (3, 1) and m["peak_u"] == (3, 1)
    dx[:] = 0.0
    a, _ = prob.offsets["v"]
    dx[a + 15 + 1] = 1.0  # v on the face between columns 2 and 3 (row 2 of 4)
    m = mode_shares(prob, x, dx)
    np.testing.assert_allclose(m["bands"], [0.5, 0.5, 0.0])
    assert m["blocks"]["v"] == 1.0 and m["peak"][0] == 1
    dx[:] = 0.0
    dx[prob.offsets["yr"][0]] = 2.0  # the right contact line
    m = mode_shares(prob, x, dx)
    assert m["bands"] == [1.0, 0.0, 0.0] and m["blocks"]["contact lines"] == 1.0


@pytest.mark.slow
def test_reference_scene_64x16_exit_3_at_the_fold_natural_continuation_finds():
    """Issue 15's done-when: 64 x 16, Fr = 4: exit 3 at the fold of eps = 0.09 (3.6885 on
    the uniform grid, measured by natural continuation; scripts/fold_fixed_eps.py)."""
    case = _case(64, 16)
    (eps, fold), msg, _ = _fold(case, 4.0)
    assert eps == 0.09
    x = solve_full(case.channel, case.rheology, case.theta, case.epsilon, 3.6, ny=64,
                   nsigma=16, I_char=case.I_char).x
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, 3.6,
                       case.I_char, case.nsigma, case.ny)
    last, failed, _ = natural_limit(family(prob, "froude"), 3.6, x, 4.0, 0.02, 1e-5)
    assert failed is not None and failed - last < 2e-5
    assert last - SLACK <= fold <= failed + SLACK, (last, failed, fold)
