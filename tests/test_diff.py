"""``fvsolver diff`` (fvsolver/front/diff.py, fvsolver.diff): identical files, perturbed fields
within and beyond the tolerance, other grids (interpolated in each file's own xi, sigma),
files that cannot be compared, and the exit codes through the command line.

The files are written by fvsolver's own writer (io.netcdf.write_fields) from fields given in
closed form, so every expected difference is known without the code under test.
"""

import json
import subprocess
import sys
from pathlib import Path

import netCDF4
import numpy as np
import pytest

import fvsolver
from fvsolver.errors import InputError
from fvsolver.front.cli import main
from fvsolver.io import netcdf

ROOT = Path(__file__).resolve().parents[1]


def uniform(n):
    return (np.arange(n) + 0.5) / n


def clustered(n):
    """Columns crowded toward both contact lines (a non-uniform xi)."""
    return 0.5 - 0.5 * np.cos(np.pi * uniform(n))


def bilinear(xi, sig):
    return 2.0 + 3.0 * xi - sig + 0.5 * xi * sig


def write(path, xi, sigma, fields=None, **attrs):
    """A file in fvsolver's layout: y = xi - 1/2 (contact lines at -1/2, 1/2), b = 4 y^2,
    s = b + 1, fields on (sigma, xi) (default u = bilinear, v = 1e-3 xi (1 - sigma))."""
    X, S = np.meshgrid(xi, sigma)
    y = xi - 0.5
    b = 4 * y**2
    if fields is None:
        fields = {"u": bilinear(X, S), "v": 1e-3 * X * (1 - S)}
    base = {"y_left": -0.5, "y_right": 0.5, "width": 1.0, "flux": 1.0, "wall_time_s": 1.0,
            "iterations": 7, "residual": 1e-12}
    base.update(attrs)
    netcdf.write_fields(path, y, sigma, b, b + 1.0, fields, base, xi=xi)
    return path


@pytest.fixture
def pair(tmp_path):
    xi, sig = uniform(16), uniform(4)
    return write(tmp_path / "a.nc", xi, sig), xi, sig


def test_identical_files_have_no_difference(pair, tmp_path):
    a, xi, sig = pair
    b = write(tmp_path / "b.nc", xi, sig, wall_time_s=99.0, iterations=70, residual=3e-9)
    res = fvsolver.diff(a, b, rtol=0, atol=0)
    assert res.ok and res.exit_code == 0 and not res.interpolated
    assert all(r.max_abs == 0 for r in res.rows)
    names = {r.name for r in res.rows}
    assert {"u", "v", "y", "z", "b", "s", "width", "flux"} <= names
    assert not names & {"xi", "sigma", "wall_time_s", "iterations", "residual"}  # volatile
    assert "the same" in res.grid


def test_a_perturbed_field_beyond_the_tolerance_is_found_where_it_is(pair, tmp_path):
    a, xi, sig = pair
    X, S = np.meshgrid(xi, sig)
    u = bilinear(X, S)
    scale = np.max(np.abs(u))
    u[2, 11] += 1e-5
    b = write(tmp_path / "b.nc", xi, sig, {"u": u, "v": 1e-3 * X * (1 - S)})
    res = fvsolver.diff(a, b, rtol=1e-6)
    assert not res.ok and res.exit_code == 1
    assert [r.name for r in res.exceeded] == ["u"]
    r = res["u"]
    assert r.max_abs == pytest.approx(1e-5, rel=1e-9)
    assert r.max_rel == pytest.approx(1e-5 / scale, rel=1e-9)  # against the field's max |A|
    assert r.where["index"] == (2, 11)
    assert r.where["xi"] == xi[11] and r.where["sigma"] == sig[2]
    assert r.where["y"] == pytest.approx(xi[11] - 0.5)
    assert r.where["z"] == pytest.approx(4 * (xi[11] - 0.5) ** 2 + sig[2])  # b + sigma (s - b)
    assert "EXCEEDED" in str(res) and "result: 1 of" in str(res)
    # the same perturbation within a looser tolerance, and within its own --tol
    assert fvsolver.diff(a, b, rtol=1e-5).ok
    assert fvsolver.diff(a, b, rtol=1e-6, tolerances={"u": (0.0, 2e-5)}).ok
    assert not fvsolver.diff(a, b, rtol=1e-6, atol=0.5e-5).ok  # atol + rtol max|A| < 1e-5


def test_a_field_that_changes_sign_is_measured_against_its_scale(pair, tmp_path):
    """v crosses zero: a pointwise relative difference would be infinite where v = 0."""
    a, xi, sig = pair
    X, S = np.meshgrid(xi, sig)
    v = 1e-3 * X * (1 - S) + 2e-9
    b = write(tmp_path / "b.nc", xi, sig, {"u": bilinear(X, S), "v": v})
    r = fvsolver.diff(a, b)["v"]
    assert r.max_rel == pytest.approx(2e-9 / np.max(1e-3 * X * (1 - S)), rel=1e-6)


def test_attributes_are_compared_and_volatile_ones_left_out(pair, tmp_path):
    a, xi, sig = pair
    b = write(tmp_path / "b.nc", xi, sig, width=1.0 + 3e-6, wall_time_s=5.0)
    res = fvsolver.diff(a, b, rtol=1e-6)
    assert [r.name for r in res.exceeded] == ["width"]
    assert res["width"].a == 1.0 and res["width"].max_abs == pytest.approx(3e-6)
    assert fvsolver.diff(a, b, ignore=["width"]).ok
    assert fvsolver.diff(a, b, variables=["u", "s"]).ok
    with pytest.raises(KeyError):
        fvsolver.diff(a, b, ignore=["width"])["width"]


def test_other_grids_are_interpolated_in_each_files_own_xi(pair, tmp_path):
    """A bilinear field is reproduced exactly by the tensor-product linear interpolation,
    extrapolation included, whatever the grids: a B on clustered columns and another nsigma
    agrees to rounding, which it would not if xi were taken as (j + 1/2)/ny."""
    a, xi, sig = pair
    xb, sb = clustered(16), uniform(6)
    X, S = np.meshgrid(xb, sb)
    b = write(tmp_path / "b.nc", xb, sb, {"u": bilinear(X, S), "v": 1e-3 * X * (1 - S)})
    res = fvsolver.diff(a, b, rtol=1e-12, variables=["u", "v", "y"])
    assert res.interpolated and "interpolated" in res.grid and "own xi" in res.grid
    assert res.ok, str(res)
    assert res["u"].max_abs < 1e-13
    # b = 4 y^2 is quadratic in xi: linear interpolation misses it, by a known amount (below)
    assert not fvsolver.diff(a, b, rtol=1e-12, variables=["b"]).ok
    # the same sizes, other xi values (columns clustered toward the contact lines)
    Xc, Sc = np.meshgrid(xb, sig)
    c = write(tmp_path / "c.nc", xb, sig, {"u": bilinear(Xc, Sc), "v": 1e-3 * Xc * (1 - Sc)})
    res = fvsolver.diff(a, c, rtol=1e-12, variables=["u", "v"])
    assert res.ok and res.interpolated and "4 x 16 in both, other coordinate values" in res.grid


def test_the_interpolation_error_of_a_quadratic_is_the_textbook_one(tmp_path):
    """u = xi^2 on 8 uniform columns (B), read at the midpoints between its centres (A): the
    linear interpolant errs by (h/2)^2 with h = 1/8, at every point."""
    xb = uniform(8)
    xa = 0.5 * (xb[1:] + xb[:-1])
    sig = uniform(3)
    f = [{"u": np.tile(x**2, (3, 1))} for x in (xa, xb)]
    a = write(tmp_path / "a.nc", xa, sig, f[0])
    b = write(tmp_path / "b.nc", xb, sig, f[1])
    res = fvsolver.diff(a, b, variables=["u"])
    assert res.interpolated
    assert res["u"].max_abs == pytest.approx((1 / 16) ** 2, rel=1e-9)


def test_nan_in_one_file_only_exceeds_any_tolerance(pair, tmp_path):
    a, xi, sig = pair
    with netCDF4.Dataset(a, "a") as ds:  # NaN at the same place in both: equal
        uu = ds["u"][:]
        uu[0, 0] = np.nan
        ds["u"][:] = uu
    b = tmp_path / "b.nc"
    b.write_bytes(a.read_bytes())
    assert fvsolver.diff(a, b).ok
    with netCDF4.Dataset(b, "a") as ds:
        uu = ds["u"][:]
        uu[1, 2] = np.nan
        ds["u"][:] = uu
    res = fvsolver.diff(a, b, rtol=1e3)
    assert res.exceeded[0].name == "u" and res["u"].max_abs == np.inf
    assert res["u"].where["index"] == (1, 2)


def test_json_files_of_infer_are_compared_number_by_number(tmp_path):
    rec = {"N2": -0.1, "parabola_fit": {"r": -0.13, "list": [1.0, 2.0]}, "C_choice": "text"}
    a = tmp_path / "a.json"
    a.write_text(json.dumps(rec))
    rec["parabola_fit"]["list"][1] = 2.1
    b = tmp_path / "b.json"
    b.write_text(json.dumps(rec))
    res = fvsolver.diff(a, b)
    assert [r.name for r in res.exceeded] == ["parabola_fit.list[1]"]
    assert {r.name for r in res.rows} == {"N2", "parabola_fit.r", "parabola_fit.list[0]",
                                          "parabola_fit.list[1]"}


def test_the_layout_before_xi_is_read(pair, tmp_path):
    """Files of 0.1.0 and before have the dimension y and no xi: xi comes from y and the
    contact lines, and they compare with today's files on the same grid."""
    a, xi, sig = pair
    old = tmp_path / "old.nc"
    with netCDF4.Dataset(a) as src, netCDF4.Dataset(old, "w") as ds:
        ds.createDimension("sigma", sig.size)
        ds.createDimension("y", xi.size)
        for k in src.ncattrs():
            ds.setncattr(k, src.getncattr(k))
        for name, var in src.variables.items():
            if name == "xi":
                continue
            dims = tuple("y" if d == "xi" else d for d in var.dimensions)
            ds.createVariable(name, var.dtype, dims)[:] = var[:]
    res = fvsolver.diff(old, a, rtol=0)
    assert not res.interpolated and res.ok and res["u"].max_abs == 0


def test_files_that_cannot_be_compared_raise_input_errors(pair, tmp_path):
    a, xi, sig = pair
    with pytest.raises(InputError, match="no such file"):
        fvsolver.diff(a, tmp_path / "missing.nc")
    text = tmp_path / "notes.nc"
    text.write_text("not a netCDF file\n")
    with pytest.raises(InputError, match="not a netCDF file"):
        fvsolver.diff(text, a)
    other = tmp_path / "other.nc"
    with netCDF4.Dataset(other, "w") as ds:
        ds.createDimension("n", 3)
        ds.createVariable("q", "f8", ("n",))[:] = [1.0, 2.0, 3.0]
    with pytest.raises(InputError, match="nothing to compare"):
        fvsolver.diff(a, other)
    # a dimension other than xi and sigma with another size cannot be interpolated
    for n, name in ((3, "r1.nc"), (4, "r2.nc")):
        with netCDF4.Dataset(tmp_path / name, "w") as ds:
            ds.createDimension("n", n)
            ds.createVariable("q", "f8", ("n",))[:] = np.arange(n)
    with pytest.raises(InputError, match="only xi and sigma"):
        fvsolver.diff(tmp_path / "r1.nc", tmp_path / "r2.nc")
    # restart.nc of two grids: (sigma, y) without coordinate values, and faces
    for n, name in ((3, "s1.nc"), (4, "s2.nc")):
        with netCDF4.Dataset(tmp_path / name, "w") as ds:
            ds.createDimension("sigma", n)
            ds.createDimension("y", 2)
            ds.createVariable("u", "f8", ("sigma", "y"))[:] = np.ones((n, 2))
    with pytest.raises(InputError, match="with their coordinate values"):
        fvsolver.diff(tmp_path / "s1.nc", tmp_path / "s2.nc")
    with pytest.raises(InputError, match="'w'"):
        fvsolver.diff(a, a, variables=["u", "w"])
    assert "w: not in" in " ".join(fvsolver.diff(a, a, variables=["u", "w"],
                                                 missing_ok=True).notes)


def test_exit_codes_through_the_command_line(pair, tmp_path, capsys):
    a, xi, sig = pair
    X, S = np.meshgrid(xi, sig)
    u = bilinear(X, S) * (1 + 1e-4)
    b = write(tmp_path / "b.nc", xi, sig, {"u": u, "v": 1e-3 * X * (1 - S)})
    assert main(["diff", str(a), str(a)]) == 0
    assert "result: all" in capsys.readouterr().out
    assert main(["diff", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert "u " in out and "EXCEEDED" in out
    assert main(["diff", str(a), str(b), "--rtol", "1e-3"]) == 0
    assert main(["diff", str(a), str(b), "--vars", "v", "s"]) == 0
    assert main(["diff", str(a), str(b), "--tol", "u=1e-3"]) == 0
    assert main(["diff", str(a), str(b), "--ignore", "u"]) == 0
    capsys.readouterr()
    assert main(["diff", str(a), str(tmp_path / "none.nc")]) == 2
    assert "none.nc" in capsys.readouterr().err
    assert main(["diff", str(a), str(b), "--tol", "u=big"]) == 2
    assert main(["diff", str(a), str(b), "--rtol", "-1"]) == 2


def test_the_installed_command_exits_with_the_code(pair, tmp_path):
    """One real process (``python -m fvsolver diff``): the report on standard output, exit 1."""
    a, xi, sig = pair
    b = write(tmp_path / "b.nc", xi, sig, width=2.0)
    p = subprocess.run([sys.executable, "-m", "fvsolver", "diff", str(a), str(b)],
                       capture_output=True, text=True, cwd=ROOT,
                       env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert p.returncode == 1, p.stderr
    assert "width" in p.stdout and "EXCEEDED" in p.stdout
