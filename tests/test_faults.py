"""Issue 9 on `fvsolver run`: progress on every stage, bounded time, checkpoints that say
what they hold, SIGINT/SIGTERM, and grids refused before solving."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import netCDF4
import numpy as np
import pytest

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.errors import SolverError
from fvsolver.front.cli import main
from fvsolver.front.progress import Progress
from fvsolver.io import resources
from fvsolver.io.case import load_case
from fvsolver.solvers import full as fvfull
from fvsolver.solvers.full import stepping

from .test_cli import GOOD, make_case

ROOT = Path(__file__).resolve().parents[1]
FULL = GOOD.replace('method = "asymptotic"', 'method = "full"').replace(
    "ny = 24", "ny = 32")  # 32 x 8: the sequence 16 x 4 -> 32 x 8


def _case(tmp_path, name="case", text=FULL):
    return make_case(tmp_path, text, name=name)


def _attrs(path):
    with netCDF4.Dataset(path) as ds:
        return {k: ds.getncattr(k) for k in ds.ncattrs()}


def test_every_stage_reports_its_steps_in_the_log(tmp_path, capsys):
    d = _case(tmp_path)
    assert main(["run", str(d), "--quiet"]) == 0
    assert capsys.readouterr().err == ""  # --quiet: nothing on the terminal
    log = (d / "output" / "log.txt").read_text()
    coarse = "coarse grid 16 x 4 (ny x nsigma, 1 of 2)"
    assert f"{coarse}: solving from max residual" in log
    assert f"{coarse}: converged in" in log
    assert "final grid 32 x 8 (ny x nsigma, 2 of 2): converged in" in log
    # the coarse grid's steps are in log.txt too (before the final grid starts)
    head = log.split("final grid 32 x 8")[0]
    assert "  step   1  dtau=" in head
    # on the terminal: one line per stage, and the final grid's steps
    assert main(["run", str(d)]) == 0
    err = capsys.readouterr().err
    assert f"{coarse}: converged in" in err and "  step   1" in err.split("final grid")[1]


def test_an_eta_only_when_the_residual_falls():
    p = Progress(tol=1e-8)
    p.points = [(0.0, -2.0), (1.0, -2.0), (2.0, -2.0)]
    assert p._eta(1e-2) == ", stalled"
    p.points = [(0.0, -2.0), (1.0, -2.01), (2.0, -2.02)]
    assert p._eta(1e-2) == ", slow"
    p.points = [(0.0, -2.0), (1.0, -3.0), (2.0, -4.0)]
    assert p._eta(1e-4) == ", ETA 4.0 s"  # 4 decades to go at one a second


@pytest.mark.parametrize("method", ["full", "transient"])
def test_a_step_that_does_not_end_is_ended_by_the_wall_time(tmp_path, capsys, monkeypatch,
                                                            method):
    """A residual evaluation that hangs (a sleep of 600 s at the 40th call): the run
    ends inside it, at max_wall_time_s + GRACE_S, with exit 3, the state saved; and it
    resumes. The hanging call never returns (no timing threshold needed: the count says
    the stop came from inside the step)."""
    from fvsolver.front.signals import GRACE_S
    from fvsolver.solvers.full.problem import FullProblem

    d = _case(tmp_path)
    original = FullProblem.residual
    calls = {"n": 0, "returned_after_hang": 0}

    def hanging(self, x):
        calls["n"] += 1
        if calls["n"] == 40:  # once (saving the state evaluates the residual too)
            time.sleep(600)
            calls["returned_after_hang"] += 1
        return original(self, x)

    monkeypatch.setattr(FullProblem, "residual", hanging)
    sets = ["--set", "solver.max_wall_time_s=1", "--set", f"solver.method={method}",
            "--set", "flow.froude=2", "--set", "output.figures=false"]
    t0 = time.perf_counter()
    assert main(["run", str(d), "--quiet", *sets]) == 3
    assert time.perf_counter() - t0 < 600  # (the sleep was cut short, by construction)
    assert calls["n"] >= 40 and calls["returned_after_hang"] == 0
    err = capsys.readouterr().err
    assert "the wall-time limit (solver.max_wall_time_s = 1 s)" in err and "resume" in err
    assert GRACE_S <= 10
    saved = d / "output" / ("restart.nc" if method == "full" else "transient.nc")
    assert saved.is_file()
    monkeypatch.setattr(FullProblem, "residual", original)
    more = ["--set", "solver.max_wall_time_s=600"] + (["--set", "flow.t_end=20"]
                                                      if method == "transient" else [])
    assert main(["run", str(d), "--quiet", "--resume", *sets, *more]) == 0


def test_max_wall_time_is_validated(tmp_path, capsys):
    d = _case(tmp_path)
    for bad in ("0", "-1", "'long'"):
        assert main(["check", str(d), "--set", f"solver.max_wall_time_s={bad}"]) == 2
        assert "solver.max_wall_time_s" in capsys.readouterr().err
    assert load_case(d).resolved["solver"]["max_wall_time_s"] == 86400.0


def test_the_wall_time_limit_ends_the_run_with_exit_3_and_a_labelled_checkpoint(tmp_path,
                                                                                capsys):
    d = _case(tmp_path)
    assert main(["run", str(d), "--quiet", "--set", "solver.max_wall_time_s=1e-9"]) == 3
    err = capsys.readouterr().err
    assert "max_wall_time_s" in err and "coarse grid 16 x 4" in err
    assert "worst residual" in err and "pseudo-time step" in err and "restart.nc" in err
    a = _attrs(d / "output" / "restart.nc")
    assert a["stage"] == "coarse" and "note" in a and a["converged"] == 0
    assert (a["nsigma"], a["ny"]) == (8, 32)  # interpolated to the requested grid
    # and it resumes from there, saying what the checkpoint holds
    assert main(["run", str(d), "--quiet", "--resume"]) == 0
    log = (d / "output" / "log.txt").read_text()
    assert "resuming from" in log and "stage coarse" in log


def test_max_iterations_counts_rejected_steps_too():
    """A bounded number of tries (accepted + rejected steps), whatever the tolerance."""
    case = load_case(ROOT / "cases" / "parabola-29deg", ["grid.ny=16", "grid.nsigma=4"])
    prob = fvfull.FullProblem(case.channel, case.rheology, case.theta, case.epsilon, 0.0,
                              case.I_char, 4, 16)
    x0 = fvfull.initial_state(prob, solve_asymptotic(
        case.channel, case.rheology, case.theta, case.epsilon, case.I_char))
    seen = {"step": 0, "rejected": 0}

    class Count(fvfull.Monitor):
        def step(self, label, p, x, rep):
            seen["step"] += 1

        def rejected(self, label, it, dtau, why):
            seen["rejected"] += 1

    with pytest.raises(SolverError) as info:
        fvfull.pseudo_time(prob, x0, tol=1e-30, max_iter=25, dtau0=1e6, monitor=Count())
    assert seen["rejected"] > 0  # at roundoff every step is rejected ...
    assert seen["step"] + seen["rejected"] <= 25  # ... and counted
    assert info.value.solution is not None


def test_a_stalled_solve_names_the_block_the_step_and_the_stage(tmp_path, monkeypatch,
                                                                 capsys):
    monkeypatch.setattr(stepping, "STALL_TRIES", 2)
    monkeypatch.setattr(stepping, "STALL_FACTOR", 1e-12)  # nothing falls that fast
    d = _case(tmp_path, text=FULL.replace("ny = 32", "ny = 16").replace("nsigma = 8",
                                                                         "nsigma = 4"))
    assert main(["run", str(d), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "stalled" in err and "final grid 16 x 4" in err and "worst residual" in err
    assert "step" in err and "restart.nc" in err
    assert "note" in _attrs(d / "output" / "restart.nc")


def test_resume_refuses_another_case_and_says_what_changed(tmp_path, capsys):
    d = _case(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(d), "--quiet", "--out", str(out)]) == 0
    a = _attrs(out / "restart.nc")
    assert a["stage"] == "final" and a["converged"] == 1
    assert a["case_path"] == str((d / "case.toml").resolve()) and a["case_title"] == "test case"
    assert set(json.loads(a["case_values"])) >= {"flow.epsilon", "grid.ny", "rheology.N2"}
    other = _case(tmp_path, name="other")  # the same values, another case
    assert main(["run", str(other), "--quiet", "--resume", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "another case" in err and "other" in err and "--resume" in err
    # changed values of the same case: allowed (continuation), and said
    assert main(["run", str(d), "--quiet", "--resume", "--out", str(out),
                 "--set", "flow.froude=0.5", "--set", "solver.tolerance=1e-9"]) == 0
    log = (out / "log.txt").read_text().split("resuming from")[-1]
    assert "flow.froude: 0.0 in the checkpoint, 0.5 now" in log
    assert "tolerance" not in log.split("full:")[0]  # a volatile key is not a difference
    a2 = _attrs(out / "restart.nc")
    assert a2["case_hash"] != a["case_hash"]


def _start(d, out, *extra):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "fvsolver", "run", str(d), "--out", str(out),
                             "--quiet", *extra], stderr=subprocess.PIPE, text=True, env=env)


def _wait_for(path, text, proc, after=0, timeout=120.0):
    """Poll ``path`` until ``text`` appears past byte ``after`` (bounded)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if path.exists() and text in path.read_text()[after:]:
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.02)
    return False


# a run that is still going when the signal comes: a tolerance it never reaches
SLOW = ("--set", "grid.ny=64", "--set", "grid.nsigma=16", "--set", "solver.tolerance=1e-30")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_saves_the_current_state_and_exits_cleanly(tmp_path, sig, code):
    d = _case(tmp_path)
    out = tmp_path / "out"
    proc = _start(d, out, *SLOW)
    try:
        assert _wait_for(out / "log.txt", "  step   1", proc), "no progress line"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
    assert proc.returncode == code, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and f"interrupted by {signal.Signals(sig).name}" in lines[0]
    assert "restart.nc" in lines[0] and "grid" in lines[0]
    a = _attrs(out / "restart.nc")
    assert "interrupted" in a["note"] and a["stage"] in ("coarse", "continuation", "final")
    assert (a["nsigma"], a["ny"]) == (16, 64)
    assert not list(out.glob(".*.tmp"))  # no half-written file left


def test_a_kill_before_the_first_solve_leaves_this_runs_checkpoint(tmp_path):
    d = _case(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(d), "--quiet", "--out", str(out)]) == 0
    old = _attrs(out / "restart.nc")
    size = (out / "log.txt").stat().st_size
    proc = _start(d, out, "--set", "flow.froude=0.5", "--set", "solver.tolerance=1e-30")
    try:
        assert _wait_for(out / "log.txt", "solving from", proc, after=size)
        proc.kill()  # SIGKILL: nothing can be saved on the way out
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    new = _attrs(out / "restart.nc")
    assert new["case_hash"] != old["case_hash"]  # not the earlier run's state
    assert new["stage"] in ("initial", "coarse", "continuation", "final")
    assert main(["run", str(d), "--quiet", "--resume", "--out", str(out)]) == 0
    log = (out / "log.txt").read_text().split("resuming from")[-1]
    assert "flow.froude: 0.5 in the checkpoint, 0.0 now" in log


def test_grids_beyond_the_memory_are_refused_before_solving(tmp_path, capsys, monkeypatch):
    d = _case(tmp_path)
    for ny in ("1000000", "100000000000000000000"):  # absurd: the schema refuses them
        assert main(["check", str(d), "--set", f"grid.ny={ny}"]) == 2
        assert "grid.ny" in capsys.readouterr().err
    monkeypatch.setattr(resources, "available_memory_bytes", lambda: 1e9)
    assert main(["check", str(d), "--set", "grid.ny=1024", "--set", "grid.nsigma=256"]) == 2
    err = capsys.readouterr().err
    assert "grid.ny = 1024" in err and "grid.nsigma = 256" in err and "1 GB" in err
    assert main(["run", str(d), "--quiet", "--set", "grid.ny=1024",
                 "--set", "grid.nsigma=256"]) == 2
    assert not (d / "output").exists()  # refused before anything was written
    assert main(["check", str(d)]) == 0  # 32 x 8 fits


def test_the_memory_estimate_knows_the_half_domain_and_pardiso():
    f = resources.full_memory_bytes_for
    # calibrated at the whole-domain 256 x 64 PARDISO run (1.69 GB above the imports)
    assert f(256, 64, False, True) == pytest.approx(resources.BASE_BYTES + 1.69e9, rel=1e-9)
    assert f(256, 64, False, False) == pytest.approx(resources.full_memory_bytes(256, 64))
    for grid in ((128, 32), (512, 128), (1024, 256)):
        assert f(*grid, True, True) < f(*grid, False, True)  # half the unknowns
    for grid in ((512, 128), (1024, 256)):  # nested dissection's fill grows more slowly
        assert f(*grid, True, True) < f(*grid, True, False)
    # the measured 1024 x 256 half-domain PARDISO run (11.7 GB peak) lies under its estimate
    assert 11.7e9 < f(1024, 256, True, True) < 2 * 11.7e9


def test_the_memory_estimate_knows_the_multigrid():
    f = resources.full_memory_bytes_for
    # measured peaks (docs/performance.md): 1.65 and 6.05 GB (reference, half domain,
    # 512x128 and 1024x256), 1.77 GB (asymmetric, whole, 512x128): under the estimate by
    # less than 25 %
    for grid, peak in (((512, 128), 1.65e9), ((1024, 256), 6.05e9), ((512, 128), 1.77e9)):
        assert peak < f(*grid, True, True, multigrid=True) < 1.25 * peak
    # and linear in N: 4x the unknowns, 4x the bytes above the imports
    a = f(512, 128, True, False, multigrid=True) - resources.BASE_BYTES
    b = f(1024, 256, True, False, multigrid=True) - resources.BASE_BYTES
    assert b / a == pytest.approx(resources.full_unknowns(1024, 256)
                                  / resources.full_unknowns(512, 128))


def test_the_memory_estimate_grows_like_the_lu_fill():
    small, big = resources.full_memory_bytes(64, 16), resources.full_memory_bytes(128, 32)
    assert 5.0 < (big - resources.BASE_BYTES) / (small - resources.BASE_BYTES) < 7.0
    assert resources.full_memory_bytes(256, 64) == pytest.approx(
        resources.BASE_BYTES + 32 * 6.82e7, rel=1e-9)
    assert resources.available_memory_bytes() is None or resources.available_memory_bytes() > 0
    assert np.isfinite(resources.full_memory_bytes(100_000, 10_000))
