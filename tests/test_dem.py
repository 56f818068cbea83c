"""The grain-scale side (fvsolver.dem): the [dem] table, the LAMMPS scene, the coarse-graining
verified on synthetic dumps of known fields, the law fit, and a smoke run through LAMMPS."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from fvsolver.dem import coarse, fields, laws, synthetic
from fvsolver.dem.scene import build_scene
from fvsolver.dem.writer import write_inputs
from fvsolver.front.cli import main
from fvsolver.io import netcdf
from fvsolver.io.case import load_case

ROOT = Path(__file__).resolve().parents[1]
CASE = """title = "dem test"
[channel]
shape = "parabola"
[flow]
theta_deg = 29.0
epsilon = 0.3
[rheology]
mu1 = { law = "jop", mu_s = 0.382, mu_2 = 0.643, I_0 = 0.279 }
N1 = { law = "constant", value = 0.1 }
N2 = { law = "constant", value = -0.1 }
[grid]
ny = 24
nsigma = 12
[dem]
"""


def make_case(tmp_path: Path, dem: str = "depth_grains = 4.0\nperiodic_length = 5.0\n",
              name: str = "case") -> Path:
    folder = tmp_path / name
    folder.mkdir()
    (folder / "case.toml").write_text(CASE + dem)
    return folder


def test_dem_table_is_checked(tmp_path, capsys):
    bad = make_case(tmp_path, "depth_grains = 4.0\nrestitutoin = 0.3\n", "typo")
    assert main(["check", str(bad)]) == 2
    assert "dem.restitutoin" in capsys.readouterr().err
    missing = make_case(tmp_path, "periodic_length = 5.0\n", "missing")
    assert main(["dem", str(missing)]) == 2
    assert "dem.depth_grains" in capsys.readouterr().err
    soft = make_case(tmp_path, "depth_grains = 4.0\nstiffness_N_m = 10.0\n", "soft")
    assert main(["dem", str(soft)]) == 2
    err = capsys.readouterr().err
    assert "dem.stiffness_N_m" in err and "not rigid" in err
    lab = tmp_path / "lab"
    shutil.copytree(ROOT / "cases" / "lab-parabola-dimensional", lab)
    with open(lab / "case.toml", "a") as fh:
        fh.write("\n[dem]\ndepth_grains = 10.0\n")
    assert main(["dem", str(lab)]) == 2
    assert "dem.depth_grains" in capsys.readouterr().err


def test_time_step_is_a_twentieth_of_the_damped_contact(tmp_path):
    """Table 1's grains: t_R from the damped oscillator's frequency
    omega_d = sqrt(k/m - (gamma/2m)^2), with gamma of (A 3), for the mean pair."""
    case = load_case(make_case(tmp_path, "depth_grains = 25.0\nstiffness_N_m = 263000.0\n"))
    sc = build_scene(case)
    m = 2650.0 * 4.0 / 3.0 * math.pi * 0.4e-3**3  # the sphere's mass
    m_eff = m / 2
    ln_e = math.log(0.24)
    gamma = math.sqrt(4 * m_eff * 263000.0 / (1 + (math.pi / ln_e) ** 2))
    omega = math.sqrt(263000.0 / m_eff - (gamma / (2 * m_eff)) ** 2)
    assert sc.t_R == pytest.approx(math.pi / omega, rel=1e-12)
    assert sc.dt == pytest.approx(0.05 * math.pi / omega, rel=1e-12)
    # and the half-period of that oscillator ends with the velocity ratio e
    assert math.exp(-gamma / (2 * m_eff) * math.pi / omega) == pytest.approx(0.24, rel=1e-12)
    assert sc.rigidity > 1e4


def _read_data(path: Path):
    lines = path.read_text().splitlines()
    start = lines.index("Atoms # sphere") + 2
    rows = []
    for line in lines[start:]:
        if not line.strip():
            break
        rows.append([float(v) for v in line.split()])
    return np.array(rows)


def test_scene_base_fill_and_contact_model(tmp_path):
    case = load_case(make_case(tmp_path))
    sc = build_scene(case)
    info = write_inputs(sc, tmp_path / "scene", 2, "t", "case.toml")
    atoms = _read_data(tmp_path / "scene" / "data.dem")
    kind, diam, x, y, z = atoms[:, 1], atoms[:, 2], atoms[:, 4], atoms[:, 5], atoms[:, 6]
    d = sc.d
    assert np.all((diam >= 0.8 * d) & (diam <= 1.2 * d))
    assert np.all((x >= 0) & (x < sc.length))
    flow, base = kind == 1, kind == 2
    assert flow.sum() == sc.n_flow == info["n_flow"]
    # flowing volume: phi times the flow's cross-section times the length (within 3 %)
    vol = np.sum(math.pi / 6 * diam[flow] ** 3)
    assert vol == pytest.approx(sc.phi * sc.area * sc.length, rel=0.03)
    # base centres: half a d below the bed, each moved by at most 0.4 d in y and in z
    ch = sc.asymptotic.channel
    ys = np.linspace(y[base].min() - d, y[base].max() + d, 20001)
    bed = (ch.b(ys / sc.W) - ch.b_bottom) * sc.H
    dist = np.min(np.hypot(y[base][:, None] - ys[None, :], z[base][:, None] - bed[None, :]),
                  axis=1)
    assert dist.max() <= 0.5 * d + 0.4 * d * math.sqrt(2) + 1e-9
    # no two flowing grains, nor a flowing and a base grain, overlap at the start
    from scipy.spatial import cKDTree

    pts = np.column_stack([x, y, z])
    pairs = cKDTree(pts, boxsize=None).query_pairs(1.2 * d, output_type="ndarray")
    touching = (kind[pairs[:, 0]] == 1) | (kind[pairs[:, 1]] == 1)
    p = pairs[touching]
    gap = np.linalg.norm(pts[p[:, 0]] - pts[p[:, 1]], axis=1) - 0.5 * (diam[p[:, 0]]
                                                                       + diam[p[:, 1]])
    assert gap.size == 0 or gap.min() > 0
    setup = (tmp_path / "scene" / "in.setup").read_text()
    words = setup.split("pair_coeff * * hooke ")[1].split()
    assert float(words[0]) == pytest.approx(sc.k_n) and float(words[1]) == 0.24
    assert words[2:4] == ["tangential", "linear_history"]
    assert float(words[4]) == pytest.approx(2 / 7 * sc.k_n)
    assert words[7:9] == ["damping", "coeff_restitution"]
    assert f"vector {math.sin(math.radians(29))!r} 0.0 {-math.cos(math.radians(29))!r}" in setup
    assert "mpirun -n 2 lmp -in in.dem" in (tmp_path / "scene" / "run_dem.sh").read_text()


def _synthetic(tmp_path, n_snap, noise, p0=0.0, still=False):
    case = load_case(make_case(tmp_path, "depth_grains = 8.0\nperiodic_length = 6.0\n"))
    sc = build_scene(case)
    d, lx, W, U = sc.d, sc.length, sc.W, sc.U
    level = 8 * d
    ch = sc.asymptotic.channel
    yl, yr = ch.contact_lines(ch.b_bottom + level / sc.H)

    def vel(y, z):
        if still:
            return 0 * y, 0 * y, 0 * y
        return (U * (0.2 + 0.5 * z / level) * (1 + 0.3 * y / W), 0.05 * U * y / W,
                0.02 * U * (z / level - 0.5))

    rng = np.random.default_rng(7)
    paths = []
    for k in range(n_snap):
        cols = synthetic.draw(rng, lx, (yl * W, yr * W), level, lambda y: fields.bed(sc, y),
                              d, 0.5, vel, noise * U, p0=p0)
        paths.append(synthetic.write_dump(tmp_path / f"dump.{k}.txt", k, lx, (yl * W, yr * W),
                                          (-d, level + d), cols))
    snaps = coarse.read_dumps(paths)
    result, attrs = fields.coarse_grain(snaps, sc, case.ny, case.nsigma)
    g = result["grid"]
    y = g["y"] * W
    zb = fields.bed(sc, y)
    z = zb[None, :] + g["sigma"][:, None] * ((g["s"] - g["b"]) * sc.H)[None, :]
    yy = np.broadcast_to(y, z.shape)
    inner = (z - zb[None, :] > 3 * d) & (level - z > 3 * d)
    return sc, result, attrs, vel(yy, z), inner


def test_coarse_graining_recovers_prescribed_fields(tmp_path):
    """phi, u, v, w of synthetic dumps come back within their standard errors wherever the
    kernel lies wholly inside the flow (z-scores of rms ~ 1, none beyond 4.5)."""
    sc, result, attrs, true, inner = _synthetic(tmp_path, 24, 0.1)
    f = result["fields"]
    assert attrs["n_snapshots"] == 24 and inner.sum() >= 20
    assert attrs["phi_bulk"] == pytest.approx(0.5, rel=0.03)
    for name, exact in (("phi", 0.5 + 0 * true[0]), ("u", true[0] / sc.U),
                        ("v", true[1] / sc.U), ("w", true[2] / sc.U)):
        se = f[name + "_se"][inner]
        zs = (f[name][inner] - exact[inner]) / se
        assert np.all(se > 0), name
        assert 0.5 < np.sqrt(np.mean(zs**2)) < 1.6, (name, zs)
        assert np.abs(zs).max() < 4.5, name
        assert abs(np.mean(zs)) < 1.5, name  # no bias beyond the noise
    # and they are tight: phi to 3 %, u to 1 %
    assert np.median(f["phi_se"][inner]) < 0.015
    assert np.median(f["u_se"][inner] / (true[0][inner] / sc.U)) < 0.01


def test_coarse_grained_pressure_of_a_still_packing(tmp_path):
    """s_i = -p0 V_i on grains at rest: p = phi p0 (no kinetic part), no shear."""
    sc, result, _, _, inner = _synthetic(tmp_path, 8, 0.0, p0=200.0, still=True)
    f = result["fields"]
    p = f["p"][inner] * sc.P
    assert np.allclose(p / (f["phi"][inner] * 200.0), 1.0, rtol=1e-9)
    assert np.allclose(f["sigma_xz"][inner], 0.0, atol=1e-12)


def test_law_fit_recovers_a_jop_law_and_check_accepts_the_table(tmp_path, rng):
    i = rng.uniform(0.05, 0.8, 400)
    true = 0.382 + (0.643 - 0.382) * i / (0.279 + i)
    se = np.full(i.size, 0.01)
    mu = true + se * rng.standard_normal(i.size)
    n2 = -0.02 - 0.15 * i + se * rng.standard_normal(i.size)
    n1 = 0.1 + se * rng.standard_normal(i.size)
    cells = np.ones(i.size, bool)
    fits = laws.fit_laws({"inertial_number": i, "mu1": mu, "mu1_se": se, "N1": n1,
                          "N1_se": se, "N2": n2, "N2_se": se}, cells)
    best = fits["mu1"][0]
    assert best["law"] in ("jop", "saturating")
    jop = next(f for f in fits["mu1"] if f["law"] == "jop")
    for k, v in {"mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279}.items():
        assert abs(jop["params"][k] - v) < 4 * jop["errors"][k], k
    assert fits["N1"][0]["law"] == "constant"
    assert fits["N2"][0]["params"].get("b", 0) < -0.1
    path = laws.write_rheology(tmp_path / "rheology-dem.toml", fits, "synthetic")
    case = make_case(tmp_path, "depth_grains = 4.0\n", "fitted")
    text = (case / "case.toml").read_text()
    head, tail = text.split("[rheology]")
    tail = tail.split("[grid]")[1]
    table = path.read_text().split("[rheology]")[1]
    (case / "case.toml").write_text(head + "[rheology]" + table + "[grid]" + tail)
    assert main(["check", str(case), "--set", "solver.method=asymptotic",
                 "--set", "flow.theta_deg=25.0"]) == 0


def test_comparison_of_the_asymptotic_solution_with_itself(tmp_path):
    """Fields on the same (xi, sigma) layout: the RMS differences of the model against its
    own fields vanish and the fitted surface ratio is r (4.33)."""
    from fvsolver.asymptotic.solution import solve_asymptotic
    from fvsolver.dem.compare import against_asymptotic

    case = load_case(make_case(tmp_path))
    sol = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon, case.I_char)
    grid, f = sol.fields(case.ny, case.nsigma)
    cmp = against_asymptotic(case, {**f, "b": grid.b, "s": grid.s})
    assert all(cmp[f"rms_{n}"] == 0.0 for n in "uvwp")
    assert cmp["rms_u_model"] > 0.1
    assert cmp["dem_surface_ratio"] == pytest.approx(cmp["model_surface_ratio"], abs=1e-12)
    assert cmp["model_surface_ratio"] == pytest.approx(5 * -0.1 / (5 * -0.1 + 4 * (
        1 + (0.1 + 0.1) / 3)), rel=1e-12)


def test_run_without_lammps_is_a_clear_exit_2(tmp_path, monkeypatch, capsys):
    import sys

    from fvsolver.dem import runner

    monkeypatch.setitem(sys.modules, "lammps", None)  # import lammps -> ImportError
    monkeypatch.setattr(runner, "mpi_library", lambda: tmp_path / "absent.so")
    assert main(["dem", str(make_case(tmp_path)), "--run"]) == 2
    err = capsys.readouterr().err
    assert "lammps" in err and "fvsolver[dem]" in err


def _lammps_or_skip():
    from fvsolver.dem.runner import load_lammps
    from fvsolver.errors import InputError

    try:
        mod = load_lammps()
        mod.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"]).close()
    except (InputError, OSError) as exc:
        pytest.skip(f"the lammps wheel cannot load here: {exc}")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """A few hundred grains for a few hundred steps: --run, then --coarse-grain."""
    _lammps_or_skip()
    tmp = tmp_path_factory.mktemp("smoke")
    case = make_case(tmp, "depth_grains = 4.0\nperiodic_length = 5.0\nduration_s = 0.004"
                     "\noutput_interval_s = 0.001\n")
    out = tmp / "out"
    assert main(["dem", str(case), "--out", str(out), "--run", "--quiet"]) == 0
    dumps = sorted((out / "dem" / "dump").glob("dump.*.txt"))
    assert main(["dem", str(case), "--out", str(out), "--coarse-grain",
                 *map(str, dumps), "--quiet"]) == 0
    return out, dumps


def test_smoke_run_and_coarse_grain_through_lammps(smoke):
    out, dumps = smoke
    assert len(dumps) >= 4
    record = (out / "dem" / "dem_run.json").read_text()
    assert '"ran": true' in record and '"lammps_version": "2' in record
    data, attrs = netcdf.read(out / "dem.nc")
    assert data["u"].shape == (12, 24) and attrs["n_snapshots"] == len(dumps)
    assert np.all(data["phi"] >= 0) and "phi_se" in data
    assert np.all(data["u"] > 0)  # flowing downslope
    assert (out / "rheology-dem.toml").is_file()


def test_smoke_dem_nc_passes_the_cf_checker(smoke):
    """Every check of every weight passes: no error, no warning (the checker takes about 8 s
    on dem.nc's 32 variables)."""
    cc = pytest.importorskip("compliance_checker.runner")
    suite = cc.CheckSuite()
    suite.load_all_available_checkers()
    out, _ = smoke
    groups, errors = suite.run_all(suite.load_dataset(str(out / "dem.nc")), ["cf:1.11"],
                                   skip_checks=[])["cf:1.11"]
    assert not errors
    failed = [(r.weight, r.name, r.msgs) for r in groups
              if (r.value[0] < r.value[1] if isinstance(r.value, tuple) else not r.value)]
    assert failed == [], failed


def test_compare_with_a_dem_nc_beside(tmp_path):
    """`compare` writes dem_difference.nc when dem.nc is in the output folder; a dem.nc that
    holds the asymptotic fields differs from the asymptotic solution by nothing."""
    from fvsolver.asymptotic.solution import solve_asymptotic

    case_dir = make_case(tmp_path)
    case = load_case(case_dir, ["grid.ny=8", "grid.nsigma=4"])
    sol = solve_asymptotic(case.channel, case.rheology, case.theta, case.epsilon, case.I_char)
    grid, f = sol.fields(8, 4)
    out = tmp_path / "out"
    out.mkdir()
    netcdf.write_fields(out / "dem.nc", grid.y, grid.sigma, grid.b, grid.s,
                        {k: f[k] for k in "uvwp"}, {"width": sol.width, "n_snapshots": 1})
    assert main(["compare", str(case_dir), "--set", "grid.ny=8", "--set", "grid.nsigma=4",
                 "--out", str(out), "--quiet", "--set", "output.figures=false"]) == 0
    data, attrs = netcdf.read(out / "dem_difference.nc")
    assert np.all(data["u_dem_minus_asymptotic"] == 0.0)
    assert attrs["rms_relative_difference_u_dem_asymptotic"] == 0.0
    full, _ = netcdf.read(out / "solution.nc")
    assert np.allclose(data["u_dem_minus_full"], f["u"] - full["u"], rtol=0, atol=1e-12)
    assert attrs["rms_relative_difference_u_dem_full"] > 0
