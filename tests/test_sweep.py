"""Parameter sweeps: the product of --vary values, validated first, one row per run."""

import csv
import math

import pytest

from fvsolver.front.cli import main
from fvsolver.front.sweep import run_one, split_values
from fvsolver.model.rheology import make_rheology

from .conftest import GLASS_BEADS
from .test_cli import make_case


def test_split_values_respects_brackets():
    assert split_values("1,2, 3") == ["1", "2", "3"]
    assert split_values("[0, 1, 4],[0, 0.5, 4]") == ["[0, 1, 4]", "[0, 0.5, 4]"]


def test_sweep_writes_one_row_per_run(tmp_path):
    d = make_case(tmp_path)
    assert main(["sweep", str(d), "--vary", "rheology.N2.value=-0.05,-0.1,-0.2",
                 "--vary", "flow.theta_deg=27.0,29.0"]) == 0
    table = d / "output" / "sweep" / "sweep.csv"
    rows = list(csv.DictReader(table.open()))
    assert len(rows) == 6
    assert {r["run"] for r in rows} == {f"run-{i:04d}" for i in range(6)}
    for r in rows:
        n2, theta = float(r["rheology.N2.value"]), float(r["flow.theta_deg"])
        c = 1 + (0.1 - n2) / 3
        assert float(r["surface_ratio"]) == pytest.approx(5 * n2 / (5 * n2 + 4 * c))
        rh = make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": n2})
        assert float(r["I0"]) == pytest.approx(
            rh.steady_inertial_number(math.radians(theta)).I0, rel=1e-12)
        assert (table.parent / r["run"] / "asymptotic.nc").is_file()


def test_sweep_rejects_a_bad_value_before_running(tmp_path, capsys):
    d = make_case(tmp_path)
    assert main(["sweep", str(d), "--vary", "flow.theta_deg=29.0,95.0"]) == 2
    assert "flow.theta_deg" in capsys.readouterr().err
    assert not (d / "output" / "sweep").exists()


def test_sweep_with_the_full_solver_compares_with_the_asymptotics(tmp_path):
    from fvsolver.io import netcdf

    d = make_case(tmp_path)
    assert main(["sweep", str(d), "--set", "solver.method=\"full\"",
                 "--vary", "flow.epsilon=0.01,0.09"]) == 0
    table = d / "output" / "sweep" / "sweep.csv"
    rows = list(csv.DictReader(table.open()))
    assert len(rows) == 2
    for r in rows:
        full, attrs = netcdf.read(table.parent / r["run"] / "solution.nc")
        assert float(r["full_width"]) == pytest.approx(attrs["width"])
        assert float(r["full_surface_ratio_fit"]) == pytest.approx(attrs["surface_ratio_fit"])
        assert float(r["full_residual"]) <= 1e-8
    small, large = rows
    # the full solution approaches the asymptotic one as eps -> 0
    assert (float(small["full_rms_relative_difference_u"])
            < float(large["full_rms_relative_difference_u"]) / 5)
    assert abs(float(small["full_psi_over_eps_max_right"])
               / float(small["asymptotic_psi1_max_right"]) - 1) < 0.1


# ---- failures, resume, Ctrl-C (issue 9) ---------------------------------------------------
def read_rows(d):
    with (d / "output" / "sweep" / "sweep.csv").open(newline="") as fh:
        return list(csv.DictReader(fh))


def counting_runner(monkeypatch, fail=None):
    """Replace the sweep's runner by one that records its calls and, for the overrides
    containing a key of ``fail``, raises the matching exception (or does so on the n-th
    call for an integer key)."""
    from fvsolver.front import sweep as sweep_mod

    calls = []

    def runner(case_dir, overrides, out):
        calls.append(list(overrides))
        for trigger, exc in (fail or {}).items():
            if trigger == len(calls) or (isinstance(trigger, str) and trigger in overrides):
                raise exc
        return run_one(case_dir, overrides, out)

    monkeypatch.setattr(sweep_mod, "run_one", runner)
    return calls


def test_a_run_failing_while_solving_does_not_stop_the_sweep(tmp_path, capsys):
    """A cosine channel of wavelength 1.01 overflows: found only while solving (exit 2)."""
    d = make_case(tmp_path)
    rc = main(["sweep", str(d), "--set", 'channel.shape="cosine"',
               "--vary", "channel.wavelength=4.0,1.01,3.0"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "1 of 3 sweep runs failed" in err and "run-0001" in err and "overflow" in err
    assert "Traceback" not in err
    rows = read_rows(d)
    assert [r["run"] for r in rows] == ["run-0000", "run-0001", "run-0002"]
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert [r["exit_code"] for r in rows] == ["0", "2", "0"]
    assert rows[1]["channel.wavelength"] == "1.01"
    assert "overflow" in rows[1]["error"] and "case.toml" in rows[1]["error"]
    assert rows[1]["I0"] == "" and rows[0]["error"] == ""
    assert float(rows[0]["I0"]) > 0 and float(rows[2]["I0"]) > 0


def test_the_table_is_written_as_the_runs_finish(tmp_path, monkeypatch, capsys):
    from fvsolver.front import sweep as sweep_mod

    d = make_case(tmp_path)
    table = d / "output" / "sweep" / "sweep.csv"
    seen = []
    real = sweep_mod.run_one

    def runner(case_dir, overrides, out):
        seen.append(len(read_rows(d)) if table.exists() else 0)
        return real(case_dir, overrides, out)

    monkeypatch.setattr(sweep_mod, "run_one", runner)
    assert main(["sweep", str(d), "--vary", "flow.theta_deg=27.0,28.0,29.0"]) == 0
    capsys.readouterr()
    assert seen == [0, 1, 2]  # each run starts with the rows of the runs before it written
    assert not list(table.parent.glob(".*.tmp"))


def test_resume_runs_only_the_failed_and_missing_runs(tmp_path, monkeypatch, capsys):
    from fvsolver.errors import SolverError

    d = make_case(tmp_path)
    vary = ["--vary", "flow.theta_deg=27.0,28.0,29.0"]
    calls = counting_runner(monkeypatch, {"flow.theta_deg=28.0": SolverError(
        "x-momentum residual 3.2e-2 at step 40 (made up)")})
    assert main(["sweep", str(d), *vary]) == 3  # a solver error only: exit 3
    err = capsys.readouterr().err
    assert "1 of 3 sweep runs failed" in err and "x-momentum" in err
    assert len(calls) == 3
    rows = read_rows(d)
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert rows[1]["exit_code"] == "3" and rows[1]["error"].startswith("solver error:")
    i0_first = rows[0]["I0"]

    calls = counting_runner(monkeypatch)  # the problem is fixed
    assert main(["sweep", str(d), *vary, "--resume"]) == 0
    assert "1 to run" in capsys.readouterr().err  # progress: the log, on stderr
    assert calls == [["flow.theta_deg=28.0"]]
    rows = read_rows(d)
    assert [r["status"] for r in rows] == ["ok", "ok", "ok"]
    assert rows[0]["I0"] == i0_first and float(rows[1]["I0"]) > 0

    calls = counting_runner(monkeypatch)
    assert main(["sweep", str(d), *vary, "--resume"]) == 0  # nothing left to do
    assert calls == []
    # a changed value is a different run: it runs again; the unchanged ones do not
    assert main(["sweep", str(d), "--vary", "flow.theta_deg=27.0,28.5,29.0", "--resume"]) == 0
    assert calls == [["flow.theta_deg=28.5"]]
    assert read_rows(d)[1]["flow.theta_deg"] == "28.5"
    capsys.readouterr()


def test_resume_reads_a_table_without_status_columns(tmp_path, monkeypatch, capsys):
    """sweep.csv from before the status columns (written only when every run succeeded)."""
    d = make_case(tmp_path)
    assert main(["sweep", str(d), "--vary", "flow.theta_deg=27.0,29.0"]) == 0
    table = d / "output" / "sweep" / "sweep.csv"
    rows = read_rows(d)
    with table.open("w", newline="") as fh:
        cols = [c for c in rows[0] if c not in ("status", "exit_code", "error")]
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    calls = counting_runner(monkeypatch)
    assert main(["sweep", str(d), "--vary", "flow.theta_deg=27.0,29.0", "--resume"]) == 0
    assert calls == []
    assert [r["status"] for r in read_rows(d)] == ["ok", "ok"]
    capsys.readouterr()


def test_ctrl_c_keeps_the_finished_rows_and_exits_130(tmp_path, monkeypatch, capsys):
    d = make_case(tmp_path)
    vary = ["--vary", "flow.theta_deg=26.0,27.0,28.0,29.0"]
    counting_runner(monkeypatch, {3: KeyboardInterrupt()})
    assert main(["sweep", str(d), *vary]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "2 of 4 runs finished" in err and "--resume" in err
    assert "Traceback" not in err
    rows = read_rows(d)
    assert [(r["run"], r["status"]) for r in rows] == [("run-0000", "ok"), ("run-0001", "ok")]
    calls = counting_runner(monkeypatch)
    assert main(["sweep", str(d), *vary, "--resume"]) == 0
    assert calls == [["flow.theta_deg=28.0"], ["flow.theta_deg=29.0"]]
    assert len(read_rows(d)) == 4
    capsys.readouterr()


def test_an_unexpected_error_is_a_failed_row_with_its_traceback(tmp_path, monkeypatch, capsys):
    d = make_case(tmp_path)
    counting_runner(monkeypatch, {"flow.theta_deg=27.0": ZeroDivisionError("boom")})
    assert main(["sweep", str(d), "--vary", "flow.theta_deg=27.0,29.0"]) == 1
    capsys.readouterr()
    rows = read_rows(d)
    assert [r["status"] for r in rows] == ["failed", "ok"]
    assert "internal error: boom" in rows[0]["error"]
    tb = d / "output" / "sweep" / "run-0000" / "traceback.txt"
    assert "ZeroDivisionError" in tb.read_text()
