"""CF netCDF output: round trip, xarray, atomic writes."""

import math
from pathlib import Path

import numpy as np
import pytest

from fvsolver.asymptotic.solution import solve_asymptotic
from fvsolver.io import netcdf
from fvsolver.model.channel import Polynomial
from fvsolver.model.rheology import make_rheology

from .conftest import GLASS_BEADS

REQUIRED_ATTRS = ("Conventions", "fvsolver_version", "epsilon", "width", "y_left", "y_right",
                  "flux", "I_char", "I0", "C", "surface_ratio")


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    sol = solve_asymptotic(Polynomial([0.0, 0.5, 4.0, 1.0]),
                           make_rheology({"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1}),
                           math.radians(29), 0.09)
    g, fields = sol.fields(24, 8)
    attrs = {"title": "test", "history": netcdf.history_line(["test"]), "epsilon": 0.09,
             "theta_deg": 29.0, "froude": 0.0, **sol.summary()}
    path = tmp_path_factory.mktemp("nc") / "asymptotic.nc"
    netcdf.write_fields(path, g.y, g.sigma, g.b, g.s, fields, attrs)
    return path, g, fields, sol


def test_round_trip(written):
    path, g, fields, sol = written
    data, attrs = netcdf.read(path)
    for name, arr in fields.items():
        np.testing.assert_array_equal(data[name], arr)
    np.testing.assert_array_equal(data["z"], g.z)
    np.testing.assert_array_equal(data["y"], g.y)
    np.testing.assert_array_equal(data["s"], g.s)
    assert attrs["Conventions"] == "CF-1.11"
    for key in REQUIRED_ATTRS:
        assert key in attrs, key
    assert attrs["y_left"] == sol.y_left and attrs["surface_ratio"] == sol.r


def test_cf_metadata(written):
    import netCDF4

    path = written[0]
    with netCDF4.Dataset(path) as ds:
        for name in ("u", "v", "w", "p", "inertial_number", "u0", "p0", "v1", "w2", "psi"):
            var = ds[name]
            assert var.dimensions == ("sigma", "xi")
            assert var.coordinates == "z y"
            assert var.units == "1" and var.long_name
        assert ds["z"].dimensions == ("sigma", "xi")
        assert ds["y"].dimensions == ("xi",) and ds["xi"].dimensions == ("xi",)
        # xi: the exact centres of the uniform wetted-width grid, shared by every file
        ny = ds.dimensions["xi"].size
        np.testing.assert_array_equal(ds["xi"][:], (np.arange(ny) + 0.5) / ny)
        np.testing.assert_allclose(ds["y"][:], ds.y_left + ds["xi"][:] * ds.width, atol=1e-14)


def test_xarray_opens_it_and_plots_u_over_z(written):
    xr = pytest.importorskip("xarray")
    path = written[0]
    with xr.open_dataset(path) as ds:
        assert "z" in ds["u"].coords and "y" in ds["u"].coords and ds["u"].dims == ("sigma", "xi")
        mesh = ds["u"].plot(x="y", y="z")
        assert mesh is not None
        np.testing.assert_allclose(ds["v"].values, ds.attrs["epsilon"] * ds["v1"].values)


def test_failed_write_leaves_no_file_and_keeps_the_old_one(tmp_path, written):
    _, g, fields, _ = written
    path = tmp_path / "x.nc"
    netcdf.write_fields(path, g.y, g.sigma, g.b, g.s, fields, {"title": "old"})
    bad = dict(fields, u=np.full_like(fields["u"], np.nan))
    with pytest.raises(ValueError, match="NaN"):
        netcdf.write_fields(path, g.y, g.sigma, g.b, g.s, bad, {"title": "new"})
    assert netcdf.read(path)[1]["title"] == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.nc"]


def test_column_xi_snaps_to_the_uniform_centres_only_where_y_is_uniform():
    y = -0.4 + 0.8 * (np.arange(16) + 0.5) / 16 * (1 + 1e-15)
    np.testing.assert_array_equal(netcdf.column_xi(y, -0.4, 0.4), (np.arange(16) + 0.5) / 16)
    y2 = np.sort(np.random.default_rng(1).uniform(-0.4, 0.4, 16))
    np.testing.assert_allclose(netcdf.column_xi(y2, -0.4, 0.4), (y2 + 0.4) / 0.8)


# ---- the files of one run, written by the pipeline called from Python ----------------------
OVERRIDES = ["grid.ny=24", "grid.nsigma=8", 'solver.method="full"', "output.figures=false"]


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """``compare`` run from Python (no command line): the four files it writes."""
    from fvsolver.front.compare import run_compare
    from fvsolver.io.case import load_case

    root = Path(__file__).resolve().parents[1]
    case = load_case(root / "cases" / "parabola-29deg", OVERRIDES)
    assert case.overrides == tuple(OVERRIDES)
    out = tmp_path_factory.mktemp("compare")
    run_compare(case, out)
    return out


def test_full_minus_asymptotic_with_xarray_keeps_the_full_grid(compared):
    xr = pytest.importorskip("xarray")
    with (xr.open_dataset(compared / "solution.nc") as full,
          xr.open_dataset(compared / "asymptotic.nc") as asym,
          xr.open_dataset(compared / "difference.nc") as diff):
        assert not np.array_equal(full["y"], asym["y"])  # own contact lines, own y
        du = full["u"] - asym["u"]
        assert du.sizes == {"sigma": 8, "xi": 24} == full["u"].sizes
        np.testing.assert_allclose(du.values, diff["u"].values, atol=1e-12)
        np.testing.assert_allclose((full["v"] - asym["v"]).values, diff["v"].values, atol=1e-12)
        assert float(np.abs(du).max()) > 0


def test_the_files_are_found_by_cf_xarray(compared):
    pytest.importorskip("cf_xarray")
    xr = pytest.importorskip("xarray")
    for name in ("solution.nc", "asymptotic.nc", "difference.nc"):
        with xr.open_dataset(compared / name) as ds:
            assert ds.cf.axes == {"X": ["xi"], "Z": ["sigma"]}, name
            assert ds.cf["X"].name == "xi" and ds.cf["Z"].name == "sigma"


def test_history_records_the_overrides_whoever_calls(compared):
    import shlex
    import sys

    for name in ("solution.nc", "asymptotic.nc", "difference.nc", "restart.nc"):
        attrs = netcdf.read(compared / name)[1]
        words = shlex.split(attrs["history"].split(" ", 1)[1])
        assert words[0] == "fvsolver" and words[2].endswith("parabola-29deg"), name
        sets = [words[i + 1] for i, w in enumerate(words) if w == "--set"]
        assert sets == OVERRIDES, name
        assert sys.argv[0] not in attrs["history"], name  # not pytest's own command line
    assert netcdf.read(compared / "difference.nc")[1]["history"].split()[2] == "compare"
    assert netcdf.read(compared / "asymptotic.nc")[1]["history"].split()[2] == "asymptotic"


def test_every_file_passes_the_cf_1_11_checker_without_an_error_or_a_warning(compared):
    """Every check of every weight passes, in every file a compare run writes."""
    runner = pytest.importorskip("compliance_checker.runner")
    suite = runner.CheckSuite()
    suite.load_all_available_checkers()
    for name in ("solution.nc", "asymptotic.nc", "difference.nc", "restart.nc"):
        groups, errors = suite.run_all(suite.load_dataset(str(compared / name)), ["cf:1.11"],
                                       skip_checks=[])["cf:1.11"]
        assert not errors, (name, errors)
        failed = [(r.weight, r.name, r.msgs) for r in groups
                  if (r.value[0] < r.value[1] if isinstance(r.value, tuple) else not r.value)]
        assert failed == [], (name, failed)


def test_z_is_rebuilt_from_its_recorded_formula_terms(compared):
    """z's ``formula_terms`` names the variables of ``z = b + sigma * (s - b)``."""
    for name in ("solution.nc", "asymptotic.nc", "difference.nc", "restart.nc"):
        data, _ = netcdf.read(compared / name)
        import netCDF4

        with netCDF4.Dataset(compared / name) as ds:
            assert ds["z"].formula == "z = b + sigma * (s - b)"
            words = ds["z"].formula_terms.split()
        terms = dict(zip([w.rstrip(":") for w in words[::2]], words[1::2]))
        assert set(terms) == {"sigma", "b", "s"}
        sigma, b, s = (data[terms[k]] for k in ("sigma", "b", "s"))
        z = b[None, :] + sigma[:, None] * (s - b)[None, :]
        np.testing.assert_allclose(z, data["z"], rtol=0, atol=1e-12)
        assert float(np.max(np.abs(data["z"][0] - b))) > 0 or sigma[0] == 0  # not trivial


def test_restart_has_the_dimensions_and_coordinates_of_the_solution(compared):
    sol, _ = netcdf.read(compared / "solution.nc")
    rst, attrs = netcdf.read(compared / "restart.nc")
    import netCDF4

    with netCDF4.Dataset(compared / "solution.nc") as a, \
            netCDF4.Dataset(compared / "restart.nc") as r:
        assert {k: d.size for k, d in a.dimensions.items()} == {
            k: d.size for k, d in r.dimensions.items() if k in ("sigma", "xi")}
        for name in ("u", "p"):
            assert r[name].dimensions == a[name].dimensions == ("sigma", "xi")
            assert r[name].coordinates == a[name].coordinates == "z y"
        assert r["v"].dimensions == ("sigma", "xi_face")
        assert r["w"].dimensions == ("sigma_face", "xi")
    assert attrs["stage"] == "final" and attrs["converged"] == 1
    for name in ("xi", "sigma", "y", "z", "b", "s"):  # the same state: the same grid
        np.testing.assert_array_equal(rst[name], sol[name], err_msg=name)
    np.testing.assert_allclose(rst["u"], sol["u"], rtol=0, atol=1e-12)
    ny = sol["xi"].size  # the faces of the case's (clustered) columns, exactly
    from fvsolver.model import columns

    a = float(attrs["column_clustering"])
    np.testing.assert_allclose(rst["xi_face"], columns.faces(ny, a), rtol=0, atol=1e-15)
    np.testing.assert_allclose(rst["xi"], columns.centres(ny, a), rtol=0, atol=1e-15)


def test_restart_files_of_the_old_layout_are_still_read(tmp_path):
    """The layout before issue 21: dimensions y, y_face, sigma_face, no coordinates."""
    import netCDF4

    from fvsolver.io.case import load_case
    from fvsolver.io.restart import read_restart
    from fvsolver.solvers.full import FullProblem
    from fvsolver.solvers.full.starts import initial_state

    root = Path(__file__).resolve().parents[1]
    case = load_case(root / "cases" / "parabola-29deg", ["grid.ny=16", "grid.nsigma=4"])
    prob = FullProblem(case.channel, case.rheology, case.theta, case.epsilon, case.froude,
                       case.I_char, 4, 16, 1e-6, "flux", None)
    x = initial_state(prob, solve_asymptotic(case.channel, case.rheology, case.theta,
                                             case.epsilon, case.I_char))
    f = prob.unpack(x)
    path = tmp_path / "restart.nc"
    with netCDF4.Dataset(path, "w") as ds:
        ds.Conventions = "CF-1.11"
        ds.nsigma, ds.ny = 4, 16
        for dim, size in (("sigma", 4), ("sigma_face", 3), ("y", 16), ("y_face", 15)):
            ds.createDimension(dim, size)
        for name, dims in (("u", ("sigma", "y")), ("p", ("sigma", "y")),
                           ("v", ("sigma", "y_face")), ("w", ("sigma_face", "y")),
                           ("s", ("y",))):
            ds.createVariable(name, "f8", dims)[:] = f[name]
        for name, key in (("y_left", "yl"), ("y_right", "yr")):
            ds.createVariable(name, "f8", ()).assignValue(f[key])
    x2, _ = read_restart(path, prob)
    np.testing.assert_array_equal(x2, x)


# ---- the one table of variables (fvsolver/io/variables.py) --------------------------------
def test_every_variable_written_is_described_by_its_one_entry(written):
    import netCDF4

    from fvsolver.io.variables import VARIABLES

    path, *_ = written
    with netCDF4.Dataset(path) as ds:
        assert set(ds.variables) <= set(VARIABLES)
        for name, var in ds.variables.items():
            entry = VARIABLES[name]
            assert var.long_name == entry.long_name and var.dimensions == entry.dims, name
            assert getattr(var, "units", "") == entry.units, name


def test_a_field_with_no_entry_is_refused_by_name(tmp_path, written):
    _, g, fields, _ = written
    with pytest.raises(ValueError, match="x.nc: variable 'shear_rate' has no entry"):
        netcdf.write_fields(tmp_path / "x.nc", g.y, g.sigma, g.b, g.s,
                            {**fields, "shear_rate": fields["u"]}, {})
    assert not (tmp_path / "x.nc").exists()


def test_the_docs_show_the_table_the_writers_read():
    from fvsolver.io.variables import COMPARED, markdown_table

    text = (Path(__file__).resolve().parents[1] / "docs" / "files.md").read_text()
    start = text.index("<!-- variables table")
    shown = text[text.index("\n", start) + 1:text.index("<!-- end of the variables table")]
    assert shown.strip() == markdown_table().strip()
    assert COMPARED == ("u", "v", "w", "p")
