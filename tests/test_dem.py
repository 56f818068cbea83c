"""The grain-scale side (fvsolver.dem): the [dem] table, the LAMMPS scene, the coarse-graining
verified on synthetic dumps of known fields, the law fit, and a smoke run through LAMMPS."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from fvsolver.dem import laws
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
    model = (tmp_path / "scene" / "in.model").read_text()
    assert "include in.model" in setup and "processors 1 2 1" in setup
    words = model.split("pair_coeff * * hooke ")[1].split()
    assert float(words[0]) == pytest.approx(sc.k_n)
    # the coefficient LAMMPS gets is the calibrated one, above the case's e = 0.24
    assert float(words[1]) == pytest.approx(sc.restitution_coeff, rel=1e-8)
    assert 0.24 < sc.restitution_coeff < 0.27
    assert words[2:4] == ["tangential", "linear_history"]
    assert float(words[4]) == pytest.approx(2 / 7 * sc.k_n)
    assert words[7:9] == ["damping", "coeff_restitution"]
    assert f"vector {math.sin(math.radians(29))!r} 0.0 {-math.cos(math.radians(29))!r}" in model
    assert "wall/reflect ylo EDGE yhi EDGE" in model  # no grain leaves through a y face
    script = (tmp_path / "scene" / "run_dem.sh").read_text()
    assert '-n 2 "${LMP:-lmp}" -in in.dem' in script and "in.resume" in script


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
    path, _ = laws.write_rheology(tmp_path / "rheology-dem.toml", fits, "synthetic")
    case = _with_table(tmp_path, path.read_text(), "fitted")
    assert main(["check", str(case), "--set", "solver.method=asymptotic",
                 "--set", "flow.theta_deg=25.0"]) == 0


def _with_table(tmp_path: Path, toml: str, name: str) -> Path:
    """The test case with its [rheology] table replaced by the one in ``toml``."""
    case = make_case(tmp_path, "depth_grains = 4.0\n", name)
    text = (case / "case.toml").read_text()
    head, tail = text.split("[rheology]")
    tail = tail.split("[grid]")[1]
    table = toml.split("[rheology]")[1]
    (case / "case.toml").write_text(head + "[rheology]" + table + "[grid]" + tail)
    return case


def test_fitted_table_is_admissible_for_the_full_solver(tmp_path, rng, capsys):
    """Grains whose mu1 saturates (Jop) while N2 falls linearly: that best fit makes mu1/C
    fall below tan(theta) at large I, which the full solver refuses. The table written is
    the admissible set of lowest AIC (here a linear mu1), its price in AIC stated; `check`
    accepts it for method = "full", refuses the unconstrained best, and the full solver
    converges with it."""
    import math

    i = rng.uniform(0.15, 0.7, 300)
    se = np.full(i.size, 0.004)
    noise = se * rng.standard_normal((3, i.size))
    data = {"inertial_number": i, "mu1": 0.40 + 0.30 * i / (0.3 + i) + noise[0],
            "N1": 0.05 + noise[1], "N2": -0.04 - 0.25 * i + noise[2],
            "mu1_se": se, "N1_se": se, "N2_se": se}
    fits = laws.fit_laws(data, np.ones(i.size, bool))
    assert fits["mu1"][0]["law"] in ("jop", "saturating") and fits["N2"][0]["law"] == "linear"
    path, choice = laws.write_rheology(tmp_path / "rheology-dem.toml", fits, "synthetic",
                                       theta=math.radians(29.0), i_range=(0.15, 0.7))
    text = path.read_text()
    assert choice["admissible"] is True and choice["delta_aic"] > 0
    assert choice["rows"]["mu1"]["law"] == "linear" and "refuses" in text
    assert "extrapolation" in text
    fitted = _with_table(tmp_path, text, "admissible")
    full = ["--set", "solver.method=full", "--set", "grid.ny=16", "--set", "grid.nsigma=4"]
    assert main(["check", str(fitted), *full]) == 0
    best = {n: {"law": r["law"], **r["params"]} for n, r in choice["best"].items()}
    from fvsolver.io.toml_writer import toml_value

    table = "[rheology]\n" + "".join(f"{n} = {toml_value(t)}\n" for n, t in best.items())
    refused = _with_table(tmp_path, table, "best")
    capsys.readouterr()
    assert main(["check", str(refused), *full]) == 2
    assert main(["run", str(fitted), *full, "--out", str(tmp_path / "run"), "--quiet",
                 "--set", "output.figures=false"]) == 0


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




def _collide(mod, sc, e_coeff: float, phase: float, v0: float = 0.05) -> float:
    """Restitution of a head-on collision of two mean grains in LAMMPS (the scene's contact
    model, time step and e_coeff), the contact starting ``phase`` of a step after the
    first drift."""
    d = sc.d
    kt = 2 / 7 * sc.k_n
    lmp = mod.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        gap = v0 * sc.dt * phase
        for line in (
                "units si", "atom_style sphere", "atom_modify map array", "boundary p p p",
                f"region box block {-20 * d} {20 * d} {-20 * d} {20 * d} {-20 * d} {20 * d}",
                "create_box 1 box", f"create_atoms 1 single {-(d + gap)!r} 0 0",
                "create_atoms 1 single 0 0 0", f"set type 1 diameter {d!r}",
                f"set type 1 density {sc.rho_p!r}", f"set atom 1 vx {v0!r}",
                "comm_modify vel yes", "pair_style granular",
                f"pair_coeff * * hooke {sc.k_n!r} {e_coeff!r} tangential linear_history "
                f"{kt!r} 0.5 0.4 damping coeff_restitution",
                f"neighbor {0.3 * d!r} bin", "fix move all nve/sphere",
                f"timestep {sc.dt!r}", f"run {int(3 * sc.t_R / sc.dt) + 20}"):
            lmp.command(line)
        ids = lmp.numpy.extract_atom("id")[:2]
        vx = lmp.numpy.extract_atom("v")[:2, 0][np.argsort(ids)]
        return float((vx[1] - vx[0]) / v0)
    finally:
        lmp.close()


def test_two_grains_in_lammps_keep_the_case_restitution(tmp_path):
    """Head-on collisions of two mean grains through LAMMPS over 16 contact-onset phases:
    velocity Verlet at dt = 0.05 t_R returns 0.227 on average for a coefficient of 0.24
    (single collisions down to 0.204); with the calibrated coefficient the mean is the
    case.s e within 2 %, and fvsolver.dem.contact reproduces every LAMMPS collision."""
    from fvsolver.dem import contact

    _lammps_or_skip()
    from fvsolver.dem.runner import load_lammps

    mod = load_lammps()
    sc = build_scene(load_case(make_case(tmp_path)))
    phases = [(k + 0.5) / 16 for k in range(16)]
    model = contact.discrete_restitution(sc.restitution_coeff, sc.dt, sc.k_n, sc.mass / 2,
                                         phases=16, per_phase=True)
    raw = np.array([_collide(mod, sc, 0.24, ph) for ph in phases])
    calibrated = np.array([_collide(mod, sc, sc.restitution_coeff, ph) for ph in phases])
    assert np.mean(raw) < 0.24 * 0.96  # what the calibration corrects
    assert np.mean(calibrated) == pytest.approx(0.24, rel=0.02)
    assert np.max(np.abs(calibrated - model)) < 1e-9  # the same recurrence, to rounding
    assert sc.restitution_spread()["d-d"] == pytest.approx(0.24, rel=1e-6)


def test_paper_scene_decomposes_evenly_on_128_ranks(tmp_path, capsys):
    """The paper's scene on 128 ranks: slabs across the channel (processors 2 64 1) whose
    y cuts hold equal grain counts; load-balance efficiency >= 0.8 from the written
    geometry."""
    import json

    out = tmp_path / "paper"
    assert main(["dem", str(ROOT / "cases" / "dem-paper"), "--script-only", "--ranks", "128",
                 "--out", str(out), "--quiet"]) == 0
    record = json.loads((out / "dem" / "dem_run.json").read_text())
    assert record["processors"] == [2, 64] and record["balance_efficiency"] >= 0.8
    assert "processors 2 64 1" in (out / "dem" / "in.setup").read_text()
    assert "balance 1.05 shift y" in (out / "dem" / "in.model").read_text()


def _cf_clean(path: Path) -> None:
    """Every check of every weight of the CF-1.11 checker passes on ``path``."""
    cc = pytest.importorskip("compliance_checker.runner")
    suite = cc.CheckSuite()
    suite.load_all_available_checkers()
    groups, errors = suite.run_all(suite.load_dataset(str(path)), ["cf:1.11"],
                                   skip_checks=[])["cf:1.11"]
    failed = [(r.weight, r.name, r.msgs) for r in groups
              if (r.value[0] < r.value[1] if isinstance(r.value, tuple) else not r.value)]
    assert not errors and failed == [], failed


TINY = "depth_grains = 4.0\nperiodic_length = 5.0\nduration_s = 0.004\noutput_interval_s = 0.001\n"


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """The shipped smoke case (about 1500 grains) from its packing for 6 dumps: --run, then
    --coarse-grain (refused: too short to be steady), then with --unsteady-ok (whose fit of
    grains barely sheared yet no law set the full solver accepts: refused too)."""
    _lammps_or_skip()
    tmp = tmp_path_factory.mktemp("smoke")
    out = tmp / "out"
    case = ROOT / "cases" / "dem-smoke"
    short = ["--set", "dem.duration_s=0.012", "--set", "dem.output_interval_s=0.002"]
    assert main(["dem", str(case), "--out", str(out), "--run", "--quiet", *short]) == 0
    dumps = sorted((out / "dem" / "dump").glob("dump.*.txt"))
    cg = ["dem", str(case), "--out", str(out), "--coarse-grain", *map(str, dumps), "--quiet",
          *short]
    refused = main(cg)
    refused_laws = main([*cg, "--unsteady-ok"])
    return out, dumps, (refused, refused_laws)


def test_smoke_run_and_coarse_grain_through_lammps(smoke):
    import json

    out, dumps, refused = smoke
    assert len(dumps) >= 6
    record = json.loads((out / "dem" / "dem_run.json").read_text())
    assert record["ran"] is True and record["lammps_version"].startswith("2")
    assert record["step"] == record["steps"] and record["last_restart"] in ("restart.a",
                                                                            "restart.b")
    assert refused == (3, 3)  # six dumps of a settling scene: the gate refuses
    data, attrs = netcdf.read(out / "dem.nc")
    assert data["u"].shape == (6, 16) and attrs["n_snapshots"] == len(dumps)
    assert np.all(data["phi"] >= 0) and "phi_se" in data and "u_window" in data
    assert attrs["steady"] == 0
    # mu1 ~ 0 after 12 ms: no admissible set, so no rheology-dem.toml (only ever a table the
    # full solver accepts); the fits are kept for the asymptotic method, marked
    assert not (out / "rheology-dem.toml").exists()
    text = (out / "rheology-dem.asymptotic-only.toml").read_text()
    assert "NOT STEADY" in text and "NOT ADMISSIBLE" in text


@pytest.fixture(scope="module")
def steady_smoke(tmp_path_factory):
    """The smoke case from its shipped steady state (cases/dem-smoke/steady.data, t = 19.9 s
    of a run) for 0.3 s: --run, --coarse-grain in windows of 0.1 s (--unsteady-ok: three
    windows shorter than the flow's correlation time make no gate)."""
    _lammps_or_skip()
    out = tmp_path_factory.mktemp("steady-smoke") / "out"
    short = ["--set", "dem.start=steady.data", "--set", "dem.duration_s=0.3",
             "--set", "dem.output_interval_s=0.01"]
    case = ROOT / "cases" / "dem-smoke"
    assert main(["dem", str(case), "--out", str(out), "--run", "--quiet", *short]) == 0
    dumps = sorted((out / "dem" / "dump").glob("dump.*.txt"))
    assert main(["dem", str(case), "--out", str(out), "--coarse-grain", *map(str, dumps),
                 "--window", "0.1", "--unsteady-ok", "--quiet", *short]) == 0
    return case, out, short


def test_smoke_loop_closes_through_fit_check_and_compare(steady_smoke, tmp_path):
    """The whole loop on the smallest scene, from its steady state: the grains' laws are
    those of its 18.5 s of steady flow within their errors; the table passes `fvsolver
    check` for the full solver, and --compare runs the full model with it at the grains'
    area and Froude number and writes dem_difference.nc with each solution's sense."""
    import tomllib

    from fvsolver.model.rheology import make_law

    case, out, short = steady_smoke
    laws = tomllib.loads((out / "rheology-dem.toml").read_text())["rheology"]
    # docs/dem.md, 18.5 s: mu1 = 0.382 + 0.489 I, N1 = -0.076, N2 = -0.086 (at I = 0.21,
    # mid-range); 0.3 s of flow are uncertain by about 0.02, 0.015 and 0.06
    at = {n: float(make_law(t, n)(np.array([0.21]))[0]) for n, t in laws.items()}
    assert abs(at["mu1"] - (0.382 + 0.21 * 0.489)) < 0.03
    assert abs(at["N1"] + 0.076) < 0.04 and abs(at["N2"] + 0.086) < 0.1
    fitted = tmp_path / "fitted"
    shutil.copytree(case, fitted, ignore=shutil.ignore_patterns("output"))
    text = (fitted / "case.toml").read_text()
    head, tail = text.split("[rheology]")
    table = (out / "rheology-dem.toml").read_text().split("[rheology]")[1]
    (fitted / "case.toml").write_text(head + "[rheology]" + table + "[grid]"
                                      + tail.split("[grid]")[1])
    assert main(["check", str(fitted), "--set", "solver.method=full", "--quiet"]) == 0
    assert main(["dem", str(case), "--out", str(out), "--compare", "--quiet", *short,
                 "--set", "output.figures=true"]) == 0
    assert (out / "dem-compare" / "figures" / "dem_comparison.png").stat().st_size > 10_000
    diff, attrs = netcdf.read(out / "dem-compare" / "dem_difference.nc")
    _cf_clean(out / "dem-compare" / "dem_difference.nc")
    for name in ("dem", "full", "asymptotic"):
        assert attrs[f"secondary_sense_{name}"] in ("upwelling", "downwelling", "unresolved")
        assert np.isfinite(attrs[f"centre_w_{name}"])
    _, sattrs = netcdf.read(out / "dem-compare" / "solution.nc")
    assert sattrs["residual"] < 1e-6


def test_smoke_dem_nc_passes_the_cf_checker(smoke):
    """Every check of every weight passes: no error, no warning."""
    out, _, _ = smoke
    _cf_clean(out / "dem.nc")


@pytest.fixture
def tiny_run(tmp_path):
    """A 676-grain scene run for 820 steps (4 dumps): its folder and case."""
    _lammps_or_skip()
    case = make_case(tmp_path, TINY)
    out = tmp_path / "out"
    assert main(["dem", str(case), "--out", str(out), "--run", "--quiet"]) == 0
    return case, out


def _extend(folder: Path, more: int, base: int | None = None) -> tuple[int, list[str]]:
    """The last step ``more`` beyond the run's (or ``base``), and the --set that asks the
    case for it (a resumed run goes on to the case's duration)."""
    import json

    record = json.loads((folder / "dem_run.json").read_text())
    last = (int(record["steps"]) if base is None else base) + more
    return last, ["--set", f"dem.duration_s={last * float(record['dt_s'])!r}"]


def _one_line(err: str, word: str) -> str:
    """The one error line (``fvsolver: ...``) of a run's standard error, holding ``word``."""
    lines = [ln for ln in err.splitlines() if ln.startswith("fvsolver:") and word in ln]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_lost_grain_is_one_line_exit_3_and_resume_continues(tiny_run, capsys):
    import json

    case, out = tiny_run
    folder = out / "dem"
    model = (folder / "in.model").read_text()
    last, longer = _extend(folder, 600)
    # no walls, and the topmost grain put beyond a y face
    broken = model.replace("fix ywalls flow wall/reflect ylo EDGE yhi EDGE\n", "")
    top = json.loads((folder / "dem_run.json").read_text())["n_flow"]
    (folder / "in.model").write_text(broken + f"set atom {top} y 0.05\n")
    capsys.readouterr()
    assert main(["dem", str(case), "--out", str(out), "--resume", *longer]) == 3
    line = _one_line(capsys.readouterr().err, "lost")
    assert "1 grain lost" in line and "near step" in line and "--resume" in line
    record = json.loads((folder / "dem_run.json").read_text())
    assert record["ran"] == "stopped" and record["last_restart"] in ("restart.a", "restart.b")
    assert 0 < record["step"] < last
    (folder / "in.model").write_text(model)
    assert main(["dem", str(case), "--out", str(out), "--resume", "--quiet", *longer]) == 0
    record = json.loads((folder / "dem_run.json").read_text())
    assert record["ran"] is True and record["step"] == last
    assert record["runs"][-1]["resumed_from"] in ("restart.a", "restart.b")


def test_lammps_error_and_full_disk_are_one_line_exit_3(tiny_run, capsys, monkeypatch):
    from collections import namedtuple

    from fvsolver.dem import runner

    case, out = tiny_run
    folder = out / "dem"
    model = (folder / "in.model").read_text()
    _, longer = _extend(folder, 400)
    (folder / "in.model").write_text(model + "fix broken all no-such-fix\n")
    capsys.readouterr()
    assert main(["dem", str(case), "--out", str(out), "--resume", *longer]) == 3
    line = _one_line(capsys.readouterr().err, "LAMMPS")
    assert "refused the scene" in line and "no-such-fix" in line
    (folder / "in.model").write_text(model)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(runner.shutil, "disk_usage", lambda p: usage(10**9, 10**9, 10**4))
    assert main(["dem", str(case), "--out", str(out), "--resume", *longer]) == 3
    line = _one_line(capsys.readouterr().err, "full")
    assert "disk" in line and "--resume" in line
    monkeypatch.undo()
    assert main(["dem", str(case), "--out", str(out), "--resume", "--quiet", *longer]) == 0
    # a case whose time step is not the run's is refused (exit 2), not resumed
    assert main(["dem", str(case), "--out", str(out), "--resume",
                 "--set", "dem.restitution=0.5"]) == 2
    assert "time step" in capsys.readouterr().err


def test_killed_run_is_one_line_exit_3_and_resumes(tmp_path):
    """SIGTERM in the middle of a run: one line, exit 3, the state in restart.stop, and
    --resume carries on from there to the last step."""
    import json
    import signal
    import subprocess
    import sys
    import time

    _lammps_or_skip()
    case = make_case(tmp_path, TINY.replace("duration_s = 0.004", "duration_s = 2.0"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "fvsolver", "dem", str(case), "--out",
                             str(out), "--run"], stderr=subprocess.PIPE, text=True)
    record_path = out / "dem" / "dem_run.json"
    deadline = time.time() + 120
    while time.time() < deadline:
        time.sleep(0.5)
        try:
            record = json.loads(record_path.read_text())
        except (OSError, ValueError):
            continue
        if record.get("ran") == "running" and record.get("step", 0) > 0:
            break
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, err
    line = _one_line(err, "SIGTERM")
    assert "restart.stop" in line and "--resume" in line
    record = json.loads(record_path.read_text())
    stopped = record["step"]
    assert record["ran"] == "stopped" and record["last_restart"] == "restart.stop"
    assert (out / "dem" / "restart.stop").is_file()
    last, shorter = _extend(out / "dem", 300, base=stopped)  # the rest, shortened for the test
    assert main(["dem", str(case), "--out", str(out), "--resume", "--quiet", *shorter]) == 0
    record = json.loads(record_path.read_text())
    assert record["step"] == stopped + 300
    assert record["runs"][-1]["resumed_from"] == "restart.stop"
    assert record["runs"][-1]["first_step"] == stopped


def test_compare_runs_the_model_at_the_grains_state(tmp_path):
    """`fvsolver dem --compare`: a dem.nc that holds the full model's own solution with the
    grains' laws (written in the case's velocity units, as the coarse-graining writes them)
    comes back from the model at its area and Froude number with nothing to tell them
    apart: DEM - full vanishes to the solver's tolerance, DEM - asymptotic does not; the
    file passes the CF-1.11 checker."""
    import math

    from fvsolver.front.dem import model_settings
    from fvsolver.model.rheology import make_rheology

    case_dir = make_case(tmp_path)
    case = load_case(case_dir)
    sc = build_scene(case)
    table = {"mu1": {"law": "linear", "a": 0.38, "b": 0.49},
             "N1": {"law": "constant", "value": -0.076},
             "N2": {"law": "constant", "value": -0.086}}
    i_fit = make_rheology(table).characteristic_inertial_number(case.theta)
    froude = i_fit * sc.H / sc.d * math.sqrt(sc.phi)
    from fvsolver.io.toml_writer import toml_value

    laws = [a for k, v in table.items() for a in ("--set", f"rheology.{k}={toml_value(v)}")]
    model_out = tmp_path / "model"
    grid = ["--set", "grid.ny=8", "--set", "grid.nsigma=4", "--set", "grid.clustering=0"]
    assert main(["run", str(case_dir), "--out", str(model_out), "--quiet", *laws, *grid,
                 "--set", "solver.control='area'", "--set", "solver.area=1.0",
                 "--set", f"flow.froude={froude!r}", "--set", "solver.tolerance=1e-11",
                 "--set", "output.figures=false"]) == 0
    sol, attrs = netcdf.read(model_out / "solution.nc")
    to_case = i_fit / case.I_char  # model velocities -> the case's U
    out = tmp_path / "out"
    out.mkdir()
    fields_case = {k: sol[k] * (to_case if k in "uvw" else 1.0) for k in "uvwp"}
    netcdf.write_fields(out / "dem.nc", sol["y"], sol["sigma"], sol["b"], sol["s"],
                        fields_case, {"width": attrs["width"], "y_left": attrs["y_left"],
                                      "y_right": attrs["y_right"], "n_snapshots": 1})
    (out / "rheology-dem.toml").write_text("[rheology]\n" + "".join(
        f"{k} = {toml_value(v)}\n" for k, v in table.items()))
    dem, dem_attrs = netcdf.read(out / "dem.nc")
    sets, scale = model_settings(case, sc, dem, dem_attrs, table)
    assert scale == pytest.approx(1 / to_case, rel=1e-12)
    area = float(next(s for s in sets if s.startswith("solver.area=")).split("=")[1])
    assert area == pytest.approx(1.0, rel=1e-3)  # dem.nc's s and b give the area back
    assert main(["dem", str(case_dir), "--out", str(out), "--compare", "--quiet",
                 "--set", "solver.tolerance=1e-11", "--set", "output.figures=true"]) == 0
    assert (out / "dem-compare" / "figures" / "dem_comparison.png").stat().st_size > 10_000
    diff, dattrs = netcdf.read(out / "dem-compare" / "dem_difference.nc")
    for k in "uvwp":
        size = np.max(np.abs(sol[k]))
        assert np.max(np.abs(diff[f"{k}_dem_minus_full"])) < 1e-2 * size, k
    assert dattrs["rms_relative_difference_u_dem_full"] < 1e-3
    assert dattrs["rms_relative_difference_u_dem_asymptotic"] > 1e-2
    assert dattrs["centre_w_dem"] == pytest.approx(dattrs["centre_w_full"], rel=1e-2)
    _cf_clean(out / "dem-compare" / "dem_difference.nc")


def test_a_start_state_of_another_scene_is_refused(tmp_path):
    """[dem] start takes only the state of the same scene: the shipped smoke state is
    accepted for the smoke scene's counts and length, refused (exit 2, naming dem.start)
    for another count or another periodic length."""
    from fvsolver.dem.writer import start_state
    from fvsolver.errors import InputError

    state = ROOT / "cases" / "dem-smoke" / "steady.data"
    length = 6.0 * 0.8e-3
    assert start_state(state, 747, 720, length, "case.toml").startswith("LAMMPS data file")
    for n_flow, n_base, ell in ((748, 720, length), (747, 720, 1.01 * length)):
        with pytest.raises(InputError) as err:
            start_state(state, n_flow, n_base, ell, "case.toml")
        assert err.value.key == "dem.start" and err.value.exit_code == 2
    with pytest.raises(InputError, match="dem.start"):
        start_state(tmp_path / "missing.data", 747, 720, length, "case.toml")
