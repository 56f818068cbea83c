"""Parameter sweeps: the product of --vary values, validated first, one row per run."""

import csv
import math

import pytest

from fvsolver.cli import main
from fvsolver.rheology import make_rheology
from fvsolver.sweep import split_values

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
    from fvsolver import netcdf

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
