"""The command line: outputs of a run, the resolved case, and every kind of bad input."""

import math
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from fvsolver.front.cli import main
from fvsolver.io import netcdf
from fvsolver.io.case import load_case

ROOT = Path(__file__).resolve().parents[1]
GOOD = textwrap.dedent("""\
    title = "test case"
    [channel]
    shape = "parabola"
    [flow]
    theta_deg = 29.0
    epsilon = 0.09
    [rheology]
    mu1 = { law = "jop", mu_s = 0.382, mu_2 = 0.643, I_0 = 0.279 }
    N1 = { law = "constant", value = 0.1 }
    N2 = { law = "constant", value = -0.1 }
    [grid]
    ny = 24
    nsigma = 8
    [solver]
    method = "asymptotic"
    [output]
    figures = false
    """)


def make_case(tmp_path, text=GOOD, name="case"):
    d = tmp_path / name
    d.mkdir()
    (d / "case.toml").write_text(text)
    return d


def test_asymptotic_writes_everything_and_attributes_match(tmp_path, capsys):
    d = make_case(tmp_path)
    assert main(["asymptotic", str(d), "--set", "output.figures=true", "--quiet"]) == 0
    out = d / "output"
    for name in ("asymptotic.nc", "case.resolved.toml", "log.txt",
                 "figures/asymptotic_u0.png", "figures/asymptotic_secondary.png"):
        assert (out / name).is_file(), name
    _, attrs = netcdf.read(out / "asymptotic.nc")
    # independent evaluation: the parabola in closed form
    c = 1 + 0.2 / 3
    t = c * math.tan(math.radians(29))
    i0 = 0.279 * (t - 0.382) / (0.643 - t)
    i_char = 0.279 * (math.tan(math.radians(29)) - 0.382) / (0.643 - math.tan(math.radians(29)))
    r = 5 * -0.1 / (5 * -0.1 + 4 * c)
    fill = (16 * math.sqrt(c) / (math.pi * (i0 / i_char) * (1 - r) ** 2.5)) ** (1 / 3)
    expected = {"I0": i0, "I_char": i_char, "C": c, "surface_ratio": r, "width": math.sqrt(fill),
                "y_left": -math.sqrt(fill) / 2, "y_right": math.sqrt(fill) / 2, "flux": 1.0,
                "epsilon": 0.09, "theta_deg": 29.0, "froude": 0.0}
    for key, value in expected.items():
        assert attrs[key] == pytest.approx(value, rel=1e-11), key
    assert "fvsolver" in attrs["history"] and attrs["title"] == "test case"
    assert capsys.readouterr().err == ""  # --quiet


def test_resolved_case_reproduces_the_run(tmp_path):
    d = make_case(tmp_path)
    assert main(["asymptotic", str(d), "--set", "grid.ny=16", "--quiet"]) == 0
    resolved = (d / "output" / "case.resolved.toml").read_text()
    data = tomllib.loads(resolved)
    assert data["grid"]["ny"] == 16
    assert data["solver"]["tolerance"] == 1e-8  # defaults written out
    # the resolved file is itself a valid case giving the same numbers
    e = make_case(tmp_path, resolved, name="again")
    assert load_case(e).numbers() == load_case(d, ["grid.ny=16"]).numbers()


def test_check_prints_the_numbers(tmp_path, capsys):
    d = make_case(tmp_path)
    assert main(["check", str(d)]) == 0
    out = capsys.readouterr().out
    for key in ("epsilon", "froude", "I_char", "I0", "C", "surface_ratio"):
        assert key in out
    assert "1.1284837" in out  # I0 of design fact 4


def test_run_with_asymptotic_method(tmp_path):
    d = make_case(tmp_path)
    assert main(["run", str(d), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    assert (tmp_path / "o" / "asymptotic.nc").is_file()


def _full_case(tmp_path, name="full", extra=""):
    return make_case(tmp_path, GOOD.replace('method = "asymptotic"', 'method = "full"' + extra),
                     name=name)


def test_run_full_writes_solution_checkpoint_log_and_figure_6(tmp_path):
    d = _full_case(tmp_path)
    assert main(["run", str(d), "--quiet", "--set", "output.figures=true"]) == 0
    out = d / "output"
    for name in ("solution.nc", "asymptotic.nc", "restart.nc", "log.txt",
                 "figures/full_vs_asymptotic.png", "case.resolved.toml"):
        assert (out / name).is_file(), name
    full, attrs = netcdf.read(out / "solution.nc")
    asym, _ = netcdf.read(out / "asymptotic.nc")
    assert full["u"].shape == asym["u"].shape == (8, 24)
    for key in ("u", "v", "w", "p", "inertial_number"):
        assert np.all(np.isfinite(full[key])), key
    assert attrs["residual"] <= 1e-8 and attrs["iterations"] >= 1
    assert attrs["flux"] == pytest.approx(1.0, abs=1e-8)
    assert attrs["width"] == pytest.approx(attrs["y_right"] - attrs["y_left"])
    # the first centre sits at xi[0] of the wetted width (clustered columns: xi[0] < 1/48)
    assert attrs["y_left"] == pytest.approx(full["y"][0] - attrs["width"] * full["xi"][0])
    assert 0 < full["xi"][0] < 1 / 48
    np.testing.assert_allclose(full["b"][[0, -1]], 4 * full["y"][[0, -1]] ** 2)
    assert np.abs(full["v"]).max() > 0 and full["s"][12] > full["s"][0]
    log = (out / "log.txt").read_text()
    assert "step   1" in log and " x=" in log and " mass=" in log


def test_resume_continues_from_the_checkpoint(tmp_path, capsys):
    d = _full_case(tmp_path)
    assert main(["run", str(d), "--resume", "--quiet"]) == 2  # nothing to resume yet
    err = capsys.readouterr().err
    assert "--resume" in err and "restart.nc" in err
    assert main(["run", str(d), "--quiet"]) == 0
    first, _ = netcdf.read(d / "output" / "solution.nc")
    assert main(["run", str(d), "--resume", "--quiet"]) == 0
    again, attrs = netcdf.read(d / "output" / "solution.nc")
    assert attrs["iterations"] == 0  # the checkpoint is already steady
    np.testing.assert_allclose(again["u"], first["u"], rtol=0, atol=1e-12)
    # a checkpoint for another grid is refused
    assert main(["run", str(d), "--resume", "--quiet", "--set", "grid.ny=32"]) == 2
    assert "grid" in capsys.readouterr().err


def test_a_run_that_does_not_converge_exits_3_and_keeps_the_last_good_state(tmp_path, capsys):
    d = _full_case(tmp_path)
    assert main(["run", str(d), "--quiet", "--set", "solver.max_iterations=2",
                 "--set", "solver.tolerance=1e-14"]) == 3
    err = capsys.readouterr().err
    assert "residual" in err and "restart.nc" in err and "steps" in err
    out = d / "output"
    assert not (out / "solution.nc").exists()
    from fvsolver.io.restart import read_restart
    from fvsolver.solvers.full import FullProblem

    case = load_case(d)
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                       case.I_char, case.nsigma, case.ny, clustering=case.clustering)
    x, attrs = read_restart(out / "restart.nc", prob)
    assert np.all(np.isfinite(x)) and attrs["iteration"] >= 1
    # and the run can be resumed to convergence from there
    assert main(["run", str(d), "--quiet", "--resume"]) == 0


def test_area_control_reproduces_the_flux_controlled_state(tmp_path):
    d = _full_case(tmp_path)
    assert main(["run", str(d), "--quiet"]) == 0
    full, attrs = netcdf.read(d / "output" / "solution.nc")
    e = _full_case(tmp_path, "area", f'\ncontrol = "area"\narea = {float(attrs["area"])!r}')
    assert main(["run", str(e), "--quiet"]) == 0
    other, attrs_a = netcdf.read(e / "output" / "solution.nc")
    assert attrs_a["area"] == pytest.approx(attrs["area"], abs=1e-12)
    assert attrs_a["flux"] == pytest.approx(1.0, abs=1e-7)
    np.testing.assert_allclose(other["u"], full["u"], atol=1e-7)


def test_compare_writes_the_differences(tmp_path):
    d = _full_case(tmp_path)
    assert main(["compare", str(d), "--quiet"]) == 0
    diff, attrs = netcdf.read(d / "output" / "difference.nc")
    full, _ = netcdf.read(d / "output" / "solution.nc")
    asym, _ = netcdf.read(d / "output" / "asymptotic.nc")
    # the asymptotic file shares (xi, sigma) with the full one: the difference is direct
    np.testing.assert_allclose(diff["u"], full["u"] - asym["u"], atol=1e-12)
    assert 0 < attrs["rms_relative_difference_u"] < 1
    assert attrs["surface_ratio_difference"] == pytest.approx(
        attrs["surface_ratio_fit"] - attrs["surface_ratio"])


@pytest.mark.parametrize("shape", ['shape = "cosine"\nwavelength = 2.0',
                                   'shape = "power"\nexponent = 4.0',
                                   'shape = "polynomial"\ncoefficients = [0.1, -0.4, 4.0, 2.0]'])
def test_full_solver_converges_on_every_channel_family(tmp_path, shape):
    d = make_case(tmp_path, GOOD.replace('shape = "parabola"', shape).replace(
        'method = "asymptotic"', 'method = "full"'))
    assert main(["run", str(d), "--quiet"]) == 0
    full, attrs = netcdf.read(d / "output" / "solution.nc")
    assert attrs["residual"] <= 1e-8 and attrs["flux"] == pytest.approx(1.0, abs=1e-8)


def _replace(old, new):
    assert old in GOOD
    return GOOD.replace(old, new)


BAD = [
    ("unknown section", GOOD + "[grdi]\nny = 3\n", "grdi", "did you mean 'grid'"),
    ("unknown key", _replace("ny = 24", "nyy = 24"), "grid.nyy", "did you mean 'ny'"),
    ("wrong type", _replace("ny = 24", 'ny = "24"'), "grid.ny", "not an integer"),
    ("float for int", _replace("ny = 24", "ny = 24.5"), "grid.ny", "not an integer"),
    ("theta range", _replace("theta_deg = 29.0", "theta_deg = 95.0"), "flow.theta_deg",
     "(0, 90)"),
    ("theta missing", _replace("theta_deg = 29.0\n", ""), "flow.theta_deg", "missing"),
    ("epsilon negative", _replace("epsilon = 0.09", "epsilon = -0.1"), "flow.epsilon",
     "too small"),
    ("both modes", _replace("epsilon = 0.09", "epsilon = 0.09\nflux_kg_s = 0.1"),
     "flow.epsilon", "not both"),
    ("incomplete dimensional", _replace("epsilon = 0.09", "flux_kg_s = 0.1"),
     "flow.grain_diameter_m", "needs"),
    ("neither mode", _replace("epsilon = 0.09\n", ""), "flow.epsilon", "missing"),
    ("bad shape", _replace('shape = "parabola"', 'shape = "parabol"'), "channel.shape",
     "did you mean 'parabola'"),
    ("shape parameter", _replace('shape = "parabola"', 'shape = "parabola"\nexponent = 3.0'),
     "channel.exponent", "not a parameter of shape 'parabola'"),
    ("dimensional parameter in dimensionless", _replace('shape = "parabola"',
     'shape = "parabola"\nradius_m = 0.1'), "channel.radius_m", "dimensionless"),
    ("power exponent", _replace('shape = "parabola"', 'shape = "power"\nexponent = 1.5'),
     "channel.exponent", ">= 2"),
    ("polynomial degree", _replace('shape = "parabola"',
     'shape = "polynomial"\ncoefficients = [0.0, 1.0]'), "channel.coefficients", "at least 3"),
    ("polynomial without well", _replace('shape = "parabola"',
     'shape = "polynomial"\ncoefficients = [0.0, 1.0, -1.0]'), "channel.coefficients",
     "no local minimum"),
    ("table missing", _replace('shape = "parabola"', 'shape = "table"\nfile = "none.csv"'),
     "channel.file", "no such file"),
    ("missing mu1", _replace('mu1 = { law = "jop", mu_s = 0.382, mu_2 = 0.643, I_0 = 0.279 }\n',
                             ""), "rheology.mu1", "missing"),
    ("bad law", _replace('law = "jop"', 'law = "jopp"'), "rheology.mu1", "did you mean 'jop'"),
    ("unknown rheology key", _replace("N2 =", "N3 = 0.0\nN2 ="), "rheology.N3",
     "did you mean"),
    ("N2 too negative", _replace("value = -0.1", "value = -1.2").replace(
        "theta_deg = 29.0", "theta_deg = 20.0"), "rheology.N2", "5 N2 + 4 C"),
    ("too steep", _replace("theta_deg = 29.0", "theta_deg = 40.0"), "flow.theta_deg",
     "no steady uniform flow"),
    ("too gentle", _replace("theta_deg = 29.0", "theta_deg = 10.0"), "flow.theta_deg",
     "no steady uniform flow"),
    ("ny too small", _replace("ny = 24", "ny = 2"), "grid.ny", "ny >= 4"),
    ("area without value", _replace('method = "asymptotic"',
     'method = "asymptotic"\ncontrol = "area"'), "solver.area", "needs"),
    ("method", _replace('method = "asymptotic"', 'method = "exact"'), "solver.method",
     "one of 'full', 'projection', 'auto', 'asymptotic'"),
    ("figures type", _replace("figures = false", "figures = 1"), "output.figures",
     "true or false"),
    ("froude in dimensional", _replace("epsilon = 0.09", "flux_kg_s = 0.085\n"
     "grain_diameter_m = 1.5e-4\nparticle_density_kg_m3 = 2500.0\nvolume_fraction = 0.6\n"
     "froude = 1.0"), "flow.froude", "follows from the scales"),
    ("not toml", GOOD + "x = = 1\n", "case.toml", "not valid TOML"),
]


@pytest.mark.parametrize("label, text, key, fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_case_exits_2_naming_file_and_key(tmp_path, capsys, label, text, key, fragment):
    d = make_case(tmp_path, text)
    assert main(["check", str(d)]) == 2
    err = capsys.readouterr().err
    assert "case.toml" in err
    assert key in err
    assert fragment in err


@pytest.mark.parametrize("override, key", [("grid.ny", "--set"), ("grid.nx=3", "grid.nx"),
                                           ("grid.ny=abc", "grid.ny")])
def test_bad_overrides(tmp_path, capsys, override, key):
    d = make_case(tmp_path)
    assert main(["check", str(d), "--set", override]) == 2
    assert key in capsys.readouterr().err


def test_missing_case_directory(tmp_path, capsys):
    assert main(["check", str(tmp_path / "nothing")]) == 2
    assert "no case.toml" in capsys.readouterr().err


def test_exit_code_of_the_real_process(tmp_path):
    d = make_case(tmp_path, _replace("ny = 24", "ny = -1"))
    proc = subprocess.run([sys.executable, "-m", "fvsolver", "check", str(d)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "grid.ny" in proc.stderr and "-1" in proc.stderr


@pytest.mark.parametrize("case_dir", sorted(p.parent.name for p in (ROOT / "cases").glob(
    "*/case.toml")))
def test_every_shipped_case_solves(tmp_path, case_dir):
    src = ROOT / "cases" / case_dir
    assert main(["asymptotic", str(src), "--out", str(tmp_path), "--quiet",
                 "--set", "output.figures=false", "--set", "grid.ny=16",
                 "--set", "grid.nsigma=6"]) == 0
    _, attrs = netcdf.read(tmp_path / "asymptotic.nc")
    if attrs["channel_shape"] != "flat":  # the flat bed has no flux constraint
        assert attrs["flux"] == pytest.approx(1.0, rel=1e-9)
    if "flux_kg_s" in attrs:
        assert attrs["width_m"] == pytest.approx(attrs["width"] * attrs["W_m"])
    # and the full solver (the shipped method) on a small grid
    assert load_case(src).method == "full"
    assert main(["run", str(src), "--out", str(tmp_path / "full"), "--quiet",
                 "--set", "output.figures=false", "--set", "grid.ny=16",
                 "--set", "grid.nsigma=6"]) == 0
    _, attrs = netcdf.read(tmp_path / "full" / "solution.nc")
    assert attrs["residual"] <= load_case(src).resolved["solver"]["tolerance"]
    if "flux_kg_s" in attrs:
        assert attrs["width_m"] == pytest.approx(attrs["width"] * attrs["W_m"])


def test_I_char_falls_back_to_I0_when_mu1_never_reaches_tan_theta(tmp_path, capsys):
    # tan(20 deg) = 0.364 < mu_s, but C = 4/3 makes mu1/C = tan(theta) solvable
    d = make_case(tmp_path, _replace("value = -0.1", "value = -1.0").replace(
        "theta_deg = 29.0", "theta_deg = 20.0"))
    assert main(["check", str(d)]) == 0
    out = capsys.readouterr().out
    assert "I0 of (4.13)" in out
    case = load_case(d)
    assert case.I_char == case.steady.I0


def test_full_run_on_the_flat_bed_is_the_exact_bagnold_column(tmp_path):
    """solution.nc (full solver) against asymptotic.nc, which is exact on a flat bed."""
    errors = []
    for n in (16, 32):
        out = tmp_path / f"n{n}"
        assert main(["run", str(ROOT / "cases" / "flat-bagnold"), "--out", str(out), "--quiet",
                     "--set", f"grid.nsigma={n}", "--set", "output.figures=false"]) == 0
        full, attrs = netcdf.read(out / "solution.nc")
        asym, _ = netcdf.read(out / "asymptotic.nc")
        np.testing.assert_array_equal(full["sigma"], asym["sigma"])
        np.testing.assert_array_equal(full["v"], 0)
        np.testing.assert_array_equal(full["w"], 0)
        np.testing.assert_allclose(full["p"], asym["p"], rtol=1e-12, atol=1e-14)
        errors.append(np.abs(full["u"] - asym["u"]).max() / asym["u"].max())
        assert attrs["residual"] < 1e-11 and attrs["iterations"] > 0
        assert "wall_time_s" in attrs
        np.testing.assert_allclose(full["inertial_number"], attrs["I0"], rtol=2e-3)
    assert errors[1] < errors[0] / 2.5  # converging at about order 1.5 in max norm


def test_resolved_case_of_a_table_case_and_an_odd_title_is_valid(tmp_path):
    src = ROOT / "cases" / "measured-section"
    d = tmp_path / "table-case"
    d.mkdir()
    (d / "channel.csv").write_text((src / "channel.csv").read_text())
    text = (src / "case.toml").read_text().replace(
        'title = "', 'title = "line one\\nline two \\"quoted\\" \\u00e9 ')
    (d / "case.toml").write_text(text)
    assert main(["asymptotic", str(d), "--quiet", "--set", "output.figures=false"]) == 0
    resolved = d / "output" / "case.resolved.toml"
    data = tomllib.loads(resolved.read_text())
    assert data["title"].startswith("line one\nline two \"quoted\" \u00e9")
    assert main(["check", str(resolved)]) == 0  # the table is found from the output folder


def test_unreadable_inputs_and_outputs_exit_2(tmp_path, capsys):
    d = tmp_path / "binary"
    d.mkdir()
    (d / "case.toml").write_bytes(b"\xff\xfe\x00")
    assert main(["check", str(d)]) == 2
    assert "UTF-8" in capsys.readouterr().err
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main(["asymptotic", str(make_case(tmp_path)), "--out", str(blocker)]) == 2
    assert "a-file" in capsys.readouterr().err


def test_area_control_needs_an_area_and_a_bounded_channel(tmp_path, capsys):
    d = make_case(tmp_path, _replace('method = "asymptotic"',
                                     'method = "full"\ncontrol = "area"'))
    assert main(["check", str(d)]) == 2
    assert "solver.area" in capsys.readouterr().err
    flat = (ROOT / "cases" / "flat-bagnold" / "case.toml").read_text().replace(
        'tolerance = 1e-12', 'tolerance = 1e-12\ncontrol = "area"\narea = 1.0')
    e = make_case(tmp_path, flat, name="flat")
    assert main(["check", str(e)]) == 2
    assert "solver.control" in capsys.readouterr().err


def test_errors_found_while_solving_name_the_file(tmp_path, capsys):
    d = make_case(tmp_path, _replace('shape = "parabola"', 'shape = "cosine"\nwavelength = 1.01'))
    assert main(["asymptotic", str(d), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "case.toml" in err and "channel" in err and "overflow" in err


def test_resume_refuses_malformed_checkpoints(tmp_path, capsys):
    import netCDF4

    d = _full_case(tmp_path)
    assert main(["run", str(d), "--quiet"]) == 0
    path = d / "output" / "restart.nc"
    good = path.read_bytes()
    with netCDF4.Dataset(path, "a") as ds:  # a state of zero depth
        ds["s"][:] = -1.0
    assert main(["run", str(d), "--resume", "--quiet"]) == 2
    assert "usable state" in capsys.readouterr().err
    path.write_bytes(good)
    with netCDF4.Dataset(path, "a") as ds:  # the right grid attributes, no variables
        ds.renameVariable("u", "not_u")
    assert main(["run", str(d), "--resume", "--quiet"]) == 2
    assert "restart.nc" in capsys.readouterr().err
    path.write_text("not netCDF at all")
    assert main(["run", str(d), "--resume", "--quiet"]) == 2


def test_area_far_from_the_flux_controlled_one_is_reached_by_continuation(tmp_path):
    d = _full_case(tmp_path, "area", '\ncontrol = "area"\narea = 2.0')
    assert main(["run", str(d), "--quiet"]) == 0
    _, attrs = netcdf.read(d / "output" / "solution.nc")
    assert attrs["area"] == pytest.approx(2.0, abs=1e-10)
    assert attrs["flux"] > 1.5  # more grains in the section carry more than the unit flux


def test_a_failed_run_removes_the_old_solution_and_labels_the_checkpoint(tmp_path, capsys):
    d = _full_case(tmp_path)
    assert main(["run", str(d), "--quiet"]) == 0
    assert (d / "output" / "solution.nc").is_file()
    assert main(["run", str(d), "--quiet", "--set", "flow.froude=5.0"]) == 3
    err = capsys.readouterr().err
    assert "continuation" in err and "no further" in err
    assert not (d / "output" / "solution.nc").exists()
    import netCDF4

    with netCDF4.Dataset(d / "output" / "restart.nc") as ds:
        assert "continuation" in ds.note and np.isfinite(ds.residual)


def test_compare_on_the_flat_bed_writes_no_nan(tmp_path):
    assert main(["compare", str(ROOT / "cases" / "flat-bagnold"), "--out", str(tmp_path),
                 "--quiet", "--set", "output.figures=false"]) == 0
    _, attrs = netcdf.read(tmp_path / "difference.nc")
    for k, v in attrs.items():
        if isinstance(v, float):
            assert math.isfinite(v), k
    assert "rms_relative_difference_u" in attrs and "rms_relative_difference_v" not in attrs


def test_help_has_descriptions_examples_and_exit_codes(capsys):
    """`fvsolver --help` and each main command's: what it does, examples, the exit codes."""
    for argv in (["--help"], ["run", "--help"], ["check", "--help"], ["diff", "--help"],
                 ["compare", "--help"]):
        with pytest.raises(SystemExit) as done:
            main(argv)
        assert done.value.code == 0
        text = capsys.readouterr().out
        assert "examples:" in text and "exit codes:" in text, argv
        assert "  3    no result" in text and "  2    invalid input" in text
        if argv != ["--help"]:
            usage, description = text.split("\n\n")[:2]
            assert len(description.split()) >= 12, argv  # a description, not just usage


@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["run", "--help"],
                                  ["dem", "--help"], ["infer", "--help"], ["diff", "--help"]])
def test_version_and_help_load_no_solver_module(argv):
    """The lean start: parsing imports neither numpy, scipy, numba, netCDF4, matplotlib nor
    xarray, nor any module of the solver (the laws, the case, the solvers)."""
    code = ("import sys\nfrom fvsolver.front.cli import main\ntry:\n"
            f"    main({argv!r})\nexcept SystemExit:\n    pass\n"
            "heavy = ('numpy', 'numba', 'scipy', 'netCDF4', 'xarray', 'matplotlib')\n"
            "mine = [m for m in sys.modules if m.startswith('fvsolver.') and m.split('.')[1]\n"
            "        in ('laws', 'model', 'solvers', 'kernels', 'asymptotic', 'io', 'dem')]\n"
            "print(sorted(m for m in heavy if m in sys.modules), sorted(mine), file=sys.stderr)\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": ""})
    assert run.stderr.strip().splitlines()[-1] == "[] []"
