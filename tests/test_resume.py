"""`run --resume` keeps what it has (issue 15, item 4) and refuses another case's checkpoint
by its identity first (issue 21).

The reference scene on 16 x 4 (ny x nsigma) folds in Fr at Fr* = 3.4532 at its eps = 0.09
(tests/test_fold_message.py checks that against natural continuation)."""

import re
import shutil
from pathlib import Path

import netCDF4
import pytest

from fvsolver.errors import SolverError
from fvsolver.front.cli import main
from fvsolver.solvers.full import driver

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["--set", "grid.ny=16", "--set", "grid.nsigma=4", "--set", "output.figures=false"]
FOLD = re.compile(r"finds a fold of the steady branch at \(eps, Fr\) = \(([0-9.]+), ([0-9.]+)\)")


def _case(tmp_path, name="parabola"):
    d = tmp_path / name
    d.mkdir()
    shutil.copy(ROOT / "cases" / "parabola-29deg" / "case.toml", d / "case.toml")
    return d


def _attrs(path):
    with netCDF4.Dataset(path) as ds:
        return {k: ds.getncattr(k) for k in ds.ncattrs()}


def _run(d, out, froude, *extra):
    return main(["run", str(d), "--out", str(out), "--quiet", *SMALL,
                 "--set", f"flow.froude={froude}", *extra])


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A converged Fr = 3 checkpoint of the reference scene on 16 x 4."""
    tmp = tmp_path_factory.mktemp("resume")
    d = _case(tmp)
    assert _run(d, tmp / "fr3", 3.0) == 0
    a = _attrs(tmp / "fr3" / "restart.nc")
    assert a["converged"] == 1 and a["stage"] == "final"
    assert (a["state_epsilon"], a["state_froude"]) == (0.09, 3.0)  # where the state is steady
    return d, tmp / "fr3"


def _copy(src, dst):
    shutil.copytree(src, dst)
    return dst


def test_a_resume_with_a_changed_froude_number_continues_from_the_checkpoint(
        checkpoint, tmp_path, capsys):
    d, fr3 = checkpoint
    out = _copy(fr3, tmp_path / "near")
    assert _run(d, out, 3.44, "--resume") == 0  # below the fold: converges
    log = (out / "log.txt").read_text().split("resuming from")[-1]
    assert "flow.froude: 3.0 in the checkpoint, 3.44 now" in log
    assert "continuing from its state at (eps, Fr) = (0.09, 3)" in log
    assert "starting afresh" not in log and "(eps, Fr) = (0.02, 0)" not in log
    a = _attrs(out / "restart.nc")
    assert a["converged"] == 1 and a["state_froude"] == 3.44
    capsys.readouterr()
    # beyond the fold: exit 3 at the fold of the case's eps, reached from the checkpoint
    out = _copy(fr3, tmp_path / "far")
    assert _run(d, out, 5.0, "--resume") == 3
    err = capsys.readouterr().err
    log = (out / "log.txt").read_text().split("resuming from")[-1]
    assert "natural continuation from the checkpoint's state at (eps, Fr) = (0.09, 3)" in err
    assert "starting afresh" not in err and "(eps, Fr) = (0.02, 0)" not in log
    eps, fold = (float(v) for v in FOLD.search(err).groups())
    assert eps == 0.09
    # the same fold as a fresh run finds (which walks from (eps, Fr) = (0.02, 0))
    assert _run(d, tmp_path / "fresh", 5.0) == 3
    err = capsys.readouterr().err
    assert "natural continuation from the asymptotic solution at (eps, Fr) = (0.02, 0)" in err
    e2, fold2 = (float(v) for v in FOLD.search(err).groups())
    assert e2 == 0.09 and abs(fold - fold2) < 1e-5
    # the checkpoint of the failed run is the last steady state of the path, below the fold
    a = _attrs(out / "restart.nc")
    assert a["stage"] == "continuation" and a["state_epsilon"] == 0.09
    assert fold - 0.02 < a["state_froude"] < fold


def test_a_resume_that_cannot_continue_starts_afresh_with_a_warning(
        checkpoint, tmp_path, monkeypatch, capsys):
    d, fr3 = checkpoint
    out = _copy(fr3, tmp_path / "out")
    real = driver._solve_full_at

    def no_path_from_the_checkpoint(*args, x0=None, **kw):
        if x0 is not None:
            raise SolverError("pseudo-time step 3: no step reduces the residual (a test)")
        return real(*args, x0=x0, **kw)

    monkeypatch.setattr(driver, "_solve_full_at", no_path_from_the_checkpoint)
    assert _run(d, out, 3.2, "--resume") == 0
    err = capsys.readouterr().err  # --quiet: only warnings reach the terminal
    assert all(len(line) < 120 for line in err.splitlines())
    err = " ".join(err.split())
    assert "warning: the checkpoint's state led nowhere" in err
    assert "no step reduces the residual (a test)" in err and "starting afresh" in err


def test_a_fold_reached_from_the_checkpoint_is_not_followed_by_a_fresh_start(
        checkpoint, tmp_path, monkeypatch, capsys):
    d, fr3 = checkpoint
    out = _copy(fr3, tmp_path / "out")
    calls = []
    real = driver._solve_full_at

    def counted(*args, x0=None, **kw):
        calls.append(x0 is not None)
        return real(*args, x0=x0, **kw)

    monkeypatch.setattr(driver, "_solve_full_at", counted)
    assert _run(d, out, 4.0, "--resume") == 3
    assert calls == [True]  # one solve, from the checkpoint; no fresh start after the fold
    assert "starting afresh" not in capsys.readouterr().err


# ---- identity first (issue 21) -------------------------------------------------------------
def test_resume_refuses_another_cases_checkpoint_before_looking_at_its_state(
        checkpoint, tmp_path, capsys):
    d, fr3 = checkpoint
    out = _copy(fr3, tmp_path / "out")
    other = ROOT / "cases" / "asymmetric-polynomial"
    capsys.readouterr()
    # on the checkpoint's grid, and on the other case's own grid (the grid check comes later)
    for grid in (SMALL, []):
        assert main(["run", str(other), "--out", str(out), "--quiet", "--resume", *grid]) == 2
        err = capsys.readouterr().err
        assert "belongs to another case" in err
        assert str((d / "case.toml").resolve()) in err
        assert str((other / "case.toml").resolve()) in err
        assert "not a usable state" not in err and "nsigma x ny" not in err


def test_resume_refuses_a_checkpoint_of_the_same_file_with_another_channel(
        checkpoint, tmp_path, capsys):
    d, fr3 = checkpoint
    out = _copy(fr3, tmp_path / "out")
    path = d / "case.toml"
    text = path.read_text()
    try:
        path.write_text(text.replace('shape = "parabola"', 'shape = "polynomial"\n'
                                     "coefficients = [0.0, 0.5, 4.0, 1.0]"))
        assert _run(d, out, 3.0, "--resume") == 2
    finally:
        path.write_text(text)
    err = capsys.readouterr().err
    assert "belongs to another case" in err and "the channel changed" in err
    assert "channel.shape = 'parabola'" in err and "channel.shape = 'polynomial'" in err
    assert "not a usable state" not in err
