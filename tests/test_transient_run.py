"""`run` with method = "transient": exit 0, transient.nc with a time axis, solution.nc when
steady, --resume continuing the time axis."""

import netCDF4
import numpy as np
import pytest

from fvsolver.front.cli import main

SETS = ["--set", "solver.method=transient", "--set", "flow.froude=2", "--set", "grid.ny=16",
        "--set", "grid.nsigma=4", "--set", "output.figures=false", "--quiet"]


def test_transient_run_to_t_end_then_resume_to_steady(tmp_path):
    out = tmp_path / "out"
    rc = main(["run", "cases/parabola-29deg", *SETS, "--set", "flow.t_end=5", "--out",
               str(out)])
    assert rc == 0
    assert not (out / "solution.nc").exists()  # not steady at t = 5
    with netCDF4.Dataset(out / "transient.nc") as ds:
        assert ds.Conventions == "CF-1.11"
        assert ds.dimensions["t"].isunlimited()  # the time axis (dimensionless: not "time")
        t1 = np.array(ds["t"][:])
        assert ds["t"].cartesian_axis == "T" and ds["t"].units == "1"
        assert ds["u"].dimensions == ("t", "sigma", "xi")
    assert t1[0] == 0.0 and t1[-1] == pytest.approx(5.0, rel=1e-12)
    _cf_clean(out / "transient.nc")
    assert np.all(np.diff(t1) > 0)
    rc = main(["run", "cases/parabola-29deg", *SETS, "--out", str(out), "--resume"])
    assert rc == 0
    with netCDF4.Dataset(out / "transient.nc") as ds:
        t2 = np.array(ds["t"][:])
        res = np.array(ds["residual"][:])
    assert np.array_equal(t2[: t1.size], t1) and t2[-1] > 5.0
    assert res[-1] <= 1e-8
    with netCDF4.Dataset(out / "solution.nc") as ds:
        assert ds.solver.startswith("transient")


def _cf_clean(path):
    """Every check of every weight of the CF-1.11 checker passes: no error, no warning."""
    runner = pytest.importorskip("compliance_checker.runner")
    suite = runner.CheckSuite()
    suite.load_all_available_checkers()
    groups, errors = suite.run_all(suite.load_dataset(str(path)), ["cf:1.11"],
                                   skip_checks=[])["cf:1.11"]
    assert not errors, errors
    failed = [(r.weight, r.name, r.msgs) for r in groups
              if (r.value[0] < r.value[1] if isinstance(r.value, tuple) else not r.value)]
    assert failed == [], failed


def test_transient_resume_without_a_file_is_exit_2(tmp_path):
    assert main(["run", "cases/parabola-29deg", *SETS, "--out", str(tmp_path),
                 "--resume"]) == 2


def test_the_error_norm_is_a_case_key_and_both_reach_the_same_steady_state(tmp_path, capsys):
    """[solver] transient_error_norm: "max" (the default) and "rms" end at one steady state;
    the max norm, blind to nothing, takes at least as many steps; a bad value is exit 2."""
    steps, widths = {}, {}
    for norm in ("max", "rms"):
        out = tmp_path / norm
        assert main(["run", "cases/parabola-29deg", *SETS, "--set",
                     f"solver.transient_error_norm='{norm}'", "--out", str(out)]) == 0
        import re
        done = re.search(r"steady at t = \S+ after (\d+) steps", (out / "log.txt").read_text())
        steps[norm] = int(done.group(1))
        with netCDF4.Dataset(out / "solution.nc") as ds:
            widths[norm] = float(ds.y_right - ds.y_left)
    assert widths["max"] == pytest.approx(widths["rms"], rel=1e-6)
    assert steps["max"] >= steps["rms"]
    capsys.readouterr()
    assert main(["run", "cases/parabola-29deg", *SETS, "--set",
                 "solver.transient_error_norm='l2'", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err
    assert "transient_error_norm" in err and "rms" in err


def test_the_transient_runs_on_the_cases_columns(tmp_path):
    """The case's clustered columns (the default), as every other file of the run: the
    transient's solution.nc and transient.nc share asymptotic.nc's xi (a transient that
    ignored [grid] clustering wrote uniform xi under column_clustering = 0.7)."""
    from fvsolver.io.schema import SCHEMA

    out = tmp_path / "out"
    assert main(["run", "cases/parabola-29deg", *SETS, "--set", "flow.t_end=1",
                 "--out", str(out)]) == 0
    with netCDF4.Dataset(out / "asymptotic.nc") as ds:
        xi = np.array(ds["xi"][:])
    with netCDF4.Dataset(out / "transient.nc") as ds:
        assert np.array_equal(np.array(ds["xi"][:]), xi)
        assert ds.column_clustering == SCHEMA["grid"]["clustering"].default > 0
    assert not np.allclose(np.diff(xi), np.diff(xi)[0])  # clustered, not uniform


def test_an_ill_posed_transient_says_so_and_a_regularised_law_does_not(tmp_path, capsys):
    """The reference scene (Jop, I0 = 1.13): Barker-Gray's criterion fails in most cells of
    the start state, so the run warns in one line with the share and the I range; the
    barker-gray law of the shipped validity case (well-posed for every I) gives no warning."""
    rc = main(["run", "cases/parabola-29deg", *SETS, "--set", "flow.t_end=0.05", "--out",
               str(tmp_path / "jop")])
    assert rc == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "ill-posed in" in ln]
    assert len(lines) == 1 and "% of the cells of the start state" in lines[0]
    share = float(lines[0].split("ill-posed in ")[1].split(" %")[0])
    assert 50 < share <= 100
    rc = main(["run", "cases/validity-barker-gray", *SETS, "--set", "flow.t_end=0.05",
               "--out", str(tmp_path / "bg")])
    assert rc == 0
    assert "ill-posed in" not in capsys.readouterr().err
