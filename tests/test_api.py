"""The Python API (fvsolver.api): the README's example, datasets equal to the files the
command line writes, cases from dicts and overrides, and a cheap ``import fvsolver``."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fvsolver
from fvsolver.errors import InputError
from fvsolver.front.cli import main

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "parabola-29deg"
SMALL = {"grid.ny": 24, "grid.nsigma": 8}


def readme_example() -> str:
    """The Python block that follows the README's marker comment."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- the test suite runs this example \(tests/test_api.py\) -->\n"
                  r"```python\n(.*?)```", text, re.S)
    assert m, "README.md lost its API example"
    return m.group(1)


def test_the_readme_example_runs(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)  # the example names the case relative to the repository
    exec(compile(readme_example(), "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert re.search(r"r = -?\d\.\d{4}, max u = \d\.\d{4}", out)
    assert "width: full" in out


def test_solve_returns_what_the_command_line_writes(tmp_path):
    """Same variables, coordinates, values and attributes (history aside: its time stamp)."""
    xr = pytest.importorskip("xarray")
    case = fvsolver.load_case(CASE, SMALL)
    ds = fvsolver.solve(case, method="asymptotic")
    assert main(["asymptotic", str(CASE), "--set", "grid.ny=24", "--set", "grid.nsigma=8",
                 "--out", str(tmp_path), "--quiet"]) == 0
    with xr.open_dataset(tmp_path / "asymptotic.nc") as ref:
        assert set(ds.data_vars) == set(ref.data_vars)
        assert set(ds.coords) == set(ref.coords) >= {"xi", "sigma", "y", "z"}
        xr.testing.assert_equal(ds, ref.load())  # values and coordinates
        assert {k: ds[k].attrs for k in ds.variables} == {k: ref[k].attrs for k in ref.variables}
        stamp = re.compile(r"^\S+ ")
        assert {k: v for k, v in ds.attrs.items() if k != "history"} == \
            {k: v for k, v in ref.attrs.items() if k != "history"}
        # history: what was run, the API call or the command, each as it was typed
        assert stamp.sub("", ds.attrs["history"]) == (
            f"fvsolver.solve(fvsolver.load_case({str(CASE)!r}, ['grid.ny=24', "
            "'grid.nsigma=8']), 'asymptotic', out=None)")
        assert stamp.sub("", ref.attrs["history"]) == (
            f"fvsolver asymptotic {CASE} --set grid.ny=24 --set grid.nsigma=8 --out "
            f"{tmp_path} --quiet")


def test_history_records_the_overrides_and_out_keeps_the_files(tmp_path):
    case = fvsolver.load_case(CASE, ["grid.ny=24"]).with_overrides({"grid.nsigma": 8})
    assert case.overrides == ("grid.ny=24", "grid.nsigma=8")
    assert (case.ny, case.nsigma) == (24, 8)
    ds = fvsolver.solve(case, method="asymptotic", out=tmp_path)
    assert ds.attrs["history"].endswith(
        f"['grid.ny=24', 'grid.nsigma=8']), 'asymptotic', out={str(tmp_path)!r})")
    assert (tmp_path / "asymptotic.nc").is_file() and (tmp_path / "log.txt").is_file()
    assert "wrote" in (tmp_path / "log.txt").read_text()
    again = fvsolver.open_dataset(tmp_path / "asymptotic.nc")
    np.testing.assert_array_equal(again.u.values, ds.u.values)


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


def test_solve_full_writes_what_run_writes(tmp_path):
    case = fvsolver.load_case(CASE, SMALL)
    ds = fvsolver.solve(case, "full", tmp_path / "api")
    assert main(["run", str(CASE), "--set", "grid.ny=24", "--set", "grid.nsigma=8",
                 "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    files = _files(tmp_path / "cli")
    assert {"asymptotic.nc", "solution.nc", "restart.nc", "log.txt", "case.resolved.toml",
            "figures/full_vs_asymptotic.png"} <= files
    assert _files(tmp_path / "api") == files
    assert ds.attrs["history"].split(" ", 1)[1].startswith("fvsolver.solve(fvsolver.load_case(")
    hist = fvsolver.open_dataset(tmp_path / "api" / "asymptotic.nc").attrs["history"]
    assert hist.split(" ", 1)[1] == ds.attrs["history"].split(" ", 1)[1]  # the same call


def test_solve_a_transient_case_writes_what_run_writes(tmp_path):
    """One registry (fvsolver.front.methods): fvsolver.solve(case) with [solver] method =
    "transient" integrates in time and writes transient.nc, as `fvsolver run` does."""
    sets = {"solver.method": "transient", "flow.froude": 2.0, "grid.ny": 16,
            "grid.nsigma": 4, "output.figures": False, "flow.t_end": 2.0}
    ds = fvsolver.solve(fvsolver.load_case(CASE, sets), out=tmp_path / "api")
    assert "t" in ds.dims and ds.sizes["t"] >= 2 and float(ds.t[-1]) == pytest.approx(2.0)
    cli = [a for k, v in sets.items() for a in ("--set", f"{k}={str(v).lower()}")]
    assert main(["run", str(CASE), *cli, "--out", str(tmp_path / "cli"), "--quiet"]) == 0
    assert _files(tmp_path / "api") == _files(tmp_path / "cli")
    assert "transient.nc" in _files(tmp_path / "api")
    assert not (tmp_path / "api" / "solution.nc").exists()  # not steady at t = 2
    asym = fvsolver.solve(fvsolver.load_case(CASE, {**sets, "solver.method": "asymptotic"}),
                          out=tmp_path / "asym")
    assert "t" not in asym.dims and _files(tmp_path / "asym") >= {"asymptotic.nc"}
    assert not (tmp_path / "asym" / "solution.nc").exists()


def test_differences_keep_y_and_z_and_plot_over_them(tmp_path):
    case = fvsolver.load_case(CASE, {**SMALL, "output.figures": False})
    full, asym, diff = fvsolver.compare(case, tmp_path)
    assert not np.array_equal(full.y.values, asym.y.values)  # each its own section
    d = full - asym
    assert {"y", "z"} <= set(d.u.coords) and d.u.sizes == {"sigma": 8, "xi": 24}
    np.testing.assert_array_equal(d.y.values, full.y.values)  # the left operand's points
    np.testing.assert_array_equal(d.z.values, full.z.values)
    np.testing.assert_allclose(d.u.values, diff.u.values, atol=1e-12)
    np.testing.assert_array_equal(diff.y.values, full.y.values)  # difference.nc: the same
    mesh = d.u.plot(x="y", y="z")
    # short long names, the units in units: readable axis labels
    label = mesh.axes.get_xlabel()  # (xarray wraps at 30 characters: at most two lines)
    assert " ".join(label.split()) == "cross-stream position y / W [1]" and label.count("\n") <= 1
    assert mesh.axes.get_ylabel() == "slope-normal height z / H [1]"
    assert d.u.attrs["long_name"] == "downslope velocity u / U"
    assert diff.u.attrs["long_name"] == "full - asymptotic: downslope velocity u / U"
    du = full.u - asym.u  # DataArrays too
    assert {"y", "z"} <= set(du.coords)
    assert "y" in full.u.isel(xi=slice(0, 4)).coords  # a selection keeps them
    with pytest.raises(NotImplementedError, match="drop_indexes"):
        __import__("xarray").concat([full, asym], "run")
    both = __import__("xarray").concat([x.drop_indexes(["y", "z"]) for x in (full, asym)],
                                       "run", coords="different", compat="equals",
                                       join="exact")
    assert both.sizes["run"] == 2


def test_a_case_from_a_dict_equals_the_same_case_from_its_folder():
    import tomllib

    data = tomllib.loads((CASE / "case.toml").read_text())
    from_dict = fvsolver.load_case(data, SMALL)
    from_dir = fvsolver.load_case(CASE, SMALL)
    assert from_dict.settings == from_dir.settings
    assert from_dict.epsilon == from_dir.epsilon and from_dict.I_char == from_dir.I_char
    data["flow"]["theta_deg"] = 95.0  # the case keeps its own copy
    assert from_dict.settings.flow.theta_deg == 29.0
    with pytest.raises(InputError) as err:
        fvsolver.load_case(data)
    assert err.value.key == "flow.theta_deg" and err.value.file == "<dict>"


def test_bad_overrides_and_methods_are_input_errors():
    with pytest.raises(InputError) as err:
        fvsolver.load_case(CASE, {"grid.nyy": 8})
    assert "grid.ny" in str(err.value)  # the suggestion
    case = fvsolver.load_case(CASE, SMALL)
    with pytest.raises(InputError) as err:
        case.with_overrides({"solver.tolerance": -1.0})
    assert err.value.key == "solver.tolerance"
    with pytest.raises(InputError, match="allowed: None, 'full', 'transient', 'asymptotic', "
                                         "'compare'"):
        fvsolver.solve(case, method="exact")


def test_import_fvsolver_is_cheap():
    """``import fvsolver`` loads none of the heavy packages; the API loads on first use."""
    code = ("import sys, fvsolver\n"
            "heavy = ('numpy', 'numba', 'scipy', 'netCDF4', 'xarray', 'matplotlib')\n"
            "print(sorted(m for m in heavy if m in sys.modules))\n"
            "fvsolver.load_case\n"
            "print('fvsolver.api' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": ""}).stdout.split("\n")
    assert out[0] == "[]" and out[1] == "True"
    with pytest.raises(AttributeError):
        fvsolver.no_such_name  # noqa: B018
