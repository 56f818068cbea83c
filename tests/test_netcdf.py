"""CF netCDF output: round trip, xarray, atomic writes."""

import math

import numpy as np
import pytest

from fvsolver import netcdf
from fvsolver.asymptotic import solve_asymptotic
from fvsolver.channel import Polynomial
from fvsolver.rheology import make_rheology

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
            assert var.dimensions == ("sigma", "y")
            assert var.coordinates == "z y"
            assert var.units == "1" and var.long_name
        assert ds["z"].dimensions == ("sigma", "y")


def test_xarray_opens_it_and_plots_u_over_z(written):
    xr = pytest.importorskip("xarray")
    path = written[0]
    with xr.open_dataset(path) as ds:
        assert "z" in ds["u"].coords and "y" in ds["u"].coords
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
