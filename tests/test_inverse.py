"""``fvsolver infer`` (paper section 6): algebra, recovery, uncertainty coverage, bad input, CLI.

Data are generated here from the forward model (the section-4 asymptotic solution of a
dimensional parabolic channel, :func:`fvsolver.inference.synthetic.forward_profile`); the shipped
synthetic files are checked only at the end.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from fvsolver.errors import InputError
from fvsolver.front.cli import main
from fvsolver.inference import algebra as alg
from fvsolver.inference import command, profiles
from fvsolver.inference import estimate as estm
from fvsolver.inference import synthetic as syn
from fvsolver.inference import uncertainty as unc
from fvsolver.model.rheology import make_rheology

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "cases" / "synthetic-profiles"

GLASS_BEADS = {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279}
N1_TRUE = 0.1
RHEOLOGY = {"mu1": GLASS_BEADS, "N1": N1_TRUE, "N2": {"law": "linear", "a": -0.05, "b": -0.15}}
RADIUS = 0.1
SIGMA_S, SIGMA_B = 150e-6, 30e-6  # one grain diameter on s, less on b
LAB = {"grain_diameter_m": 150e-6, "particle_density_kg_m3": 2500.0, "volume_fraction": 0.6,
       "gravity_m_s2": 9.81}


def params(theta_deg, flux):
    return {"theta_deg": theta_deg, "flux_kg_s": flux, **LAB}


@pytest.fixture(scope="module")
def scene():
    """theta = 25 deg, Q = 85 g/s, R = 0.1 m: I ~ 0.21, N2 ~ -0.082, C ~ 1.06, r ~ -0.107."""
    return syn.forward_profile(25.0, 0.085, RADIUS, RHEOLOGY)


def noisy(scene, seed):
    y, s, b, _ = scene
    rng = np.random.default_rng(seed)
    return (y, s + SIGMA_S * rng.standard_normal(y.size),
            b + SIGMA_B * rng.standard_normal(y.size))


def write_profile(path, y, s, b, header=None, scale=1.0):
    lines = ["# a test profile"]
    lines += [f"# {k} = {v}" for k, v in (header or {}).items()]
    lines.append("y,s,b")
    lines += [f"{float(a) * scale!r},{float(c) * scale!r},{float(d) * scale!r}"
              for a, c, d in zip(y, s, b)]
    path.write_text("\n".join(lines) + "\n")
    return path


# ---- algebra ------------------------------------------------------------------------------
N2_VALUES = [-0.4, -0.19, -0.1, -0.02, 0.0, 0.05, 0.2]


@pytest.mark.parametrize("n2", N2_VALUES)
def test_round_trip_with_c_equal_one(n2):
    r = alg.surface_ratio(n2, 1.0)
    back, c = alg.n2_from_ratio(r)
    assert c == 1.0
    assert back == pytest.approx(n2, abs=1e-14)


@pytest.mark.parametrize("n1", [0.0, 0.1, 0.35, -0.05])
@pytest.mark.parametrize("n2", N2_VALUES)
def test_round_trip_with_self_consistent_c(n1, n2):
    """The package's forward r (Rheology.surface_ratio, C = 1 + (N1 - N2)/3) and back."""
    rheo = make_rheology({"mu1": GLASS_BEADS, "N1": n1, "N2": n2})
    c_true = float(rheo.C(0.3))
    r = rheo.surface_ratio(0.3)
    assert r == pytest.approx(alg.surface_ratio(n2, c_true), rel=1e-14, abs=1e-16)
    back, c = alg.n2_from_ratio(r, n1)
    assert back == pytest.approx(n2, abs=1e-13)
    assert c == pytest.approx(c_true, abs=1e-13)


def test_sign_and_not_the_printed_6_5():
    """N2 < 0 gives r < 0 (upward surface) and is recovered as N2 < 0; the printed (6.5),
    N2 = 4 r / (5 (r - 1)), would return the opposite sign."""
    n2 = -0.1
    r = alg.surface_ratio(n2, 1.0)
    assert r < 0
    back, _ = alg.n2_from_ratio(r)
    assert back < 0 and back == pytest.approx(n2, abs=1e-14)
    printed = 4 * r / (5 * (r - 1))
    assert printed > 0 and printed == pytest.approx(-n2)
    # and with C != 1 the printed form (which drops C) is off in magnitude too
    back, c = alg.n2_from_ratio(alg.surface_ratio(n2, 1 + (0.3 - n2) / 3), 0.3)
    assert back == pytest.approx(n2, abs=1e-14) and c > 1


@pytest.mark.parametrize("n1", [None, 0.1])
@pytest.mark.parametrize("r", [-0.3, -0.1, 0.05])
def test_derivatives_of_the_inverse(n1, r):
    d_n2, d_c = alg.dn2_dr(r, n1)
    h = 1e-6
    (a2, ac), (b2, bc) = alg.n2_from_ratio(r + h, n1), alg.n2_from_ratio(r - h, n1)
    assert d_n2 == pytest.approx((a2 - b2) / (2 * h), rel=1e-7)
    assert d_c == pytest.approx((ac - bc) / (2 * h), rel=1e-7, abs=1e-12)


def test_inertial_number_inverts_the_forward_flux(scene):
    """(6.1) with sqrt(C) applied to the forward model's own S returns its I0."""
    _, _, _, truth = scene
    i = alg.inertial_number(truth["S_integral"], truth["C"], params(25.0, 0.085))
    assert i == pytest.approx(truth["I"], rel=1e-12)


# ---- noise-free recovery ------------------------------------------------------------------
@pytest.mark.parametrize("theta_deg, flux", [(23.0, 0.12), (25.0, 0.085), (28.0, 0.05)])
def test_noise_free_recovery_with_true_n1(theta_deg, flux):
    """Tolerances: N2, C, mu1 and r to 1e-9 (exact algebra on exact data); I to 1e-6
    (trapezoid rule on a 0.1 mm grid, measured ~1e-10)."""
    y, s, b, truth = syn.forward_profile(theta_deg, flux, RADIUS, RHEOLOGY)
    est = estm.estimate(y, s, b, params(theta_deg, flux), n1=N1_TRUE)
    assert est.r == pytest.approx(truth["surface_ratio"], rel=1e-9)
    assert est.r_par == pytest.approx(truth["surface_ratio"], rel=1e-9)
    assert est.N2 == pytest.approx(truth["N2"], rel=1e-9)
    assert est.N2_parabola == pytest.approx(truth["N2"], rel=1e-9)
    assert est.C == pytest.approx(truth["C"], rel=1e-12)
    assert est.mu1 == pytest.approx(truth["mu1"], rel=1e-9)
    assert est.I == pytest.approx(truth["I"], rel=1e-6)
    assert est.s_integral == pytest.approx(truth["S_integral"], rel=1e-6)
    assert est.y_right == pytest.approx(truth["y_right_m"], abs=2e-5)
    assert est.max_depth == pytest.approx(truth["max_depth_m"], rel=1e-3)


def test_noise_free_with_c_equal_one_has_the_predicted_bias(scene):
    """C = 1 when the truth has C != 1: N2 -> N2/C, I -> I/sqrt(C), mu1 -> mu1/C = tan theta."""
    y, s, b, truth = scene
    est = estm.estimate(y, s, b, params(25.0, 0.085))
    c = truth["C"]
    assert c > 1.05  # the bias is visible
    assert est.C == 1.0
    assert est.N2 == pytest.approx(truth["N2"] / c, rel=1e-9)
    assert est.I == pytest.approx(truth["I"] / math.sqrt(c), rel=1e-6)
    assert est.mu1 == pytest.approx(math.tan(math.radians(25.0)), rel=1e-12)
    assert est.mu1 == pytest.approx(truth["mu1"] / c, rel=1e-9)
    assert est.r == pytest.approx(truth["surface_ratio"], rel=1e-9)  # r itself is unbiased


# ---- uncertainty coverage -----------------------------------------------------------------
def coverage_ok(z) -> tuple[bool, str]:
    """Band for ~40-60 seeds: fraction |z| < 1 in [0.5, 0.85] (0.68 +/- ~2.5 binomial sigma),
    std of z in [0.7, 1.4], |mean z| < 0.45. A std twice too small or too large fails."""
    z = np.asarray(z)
    frac, sd, mean = float(np.mean(np.abs(z) < 1)), float(np.std(z, ddof=1)), float(z.mean())
    ok = 0.5 <= frac <= 0.85 and 0.7 <= sd <= 1.4 and abs(mean) < 0.45
    return ok, f"fraction |z|<1 = {frac:.3f}, std(z) = {sd:.3f}, mean(z) = {mean:+.3f}"


KEYS = {"N2": "N2", "inertial_number": "I", "surface_ratio": "surface_ratio", "mu1": "mu1",
        "r_parabola": "surface_ratio"}


@pytest.mark.parametrize("method, seeds, samples", [("bootstrap", 40, 30),
                                                    ("linearised", 60, 0)])
def test_uncertainty_coverage(scene, method, seeds, samples):
    y, _, _, truth = scene
    p = params(25.0, 0.085)
    z = {k: [] for k in KEYS}
    for seed in range(seeds):
        _, s, b = noisy(scene, 1000 + seed)
        est = estm.estimate(y, s, b, p, n1=N1_TRUE)
        if method == "bootstrap":
            std, failed = unc.bootstrap_std(y, s, b, est, p, N1_TRUE, samples, seed)
            assert failed == 0
        else:
            std = unc.linearised_std(est, p, N1_TRUE)
        values = est.scalars()
        for k, t in KEYS.items():
            z[k].append((values[k] - truth[t]) / std[k])
    for k, zk in z.items():
        ok, msg = coverage_ok(zk)
        assert ok, f"{method} {k}: {msg}"
        # the band has power: the same estimates with the std halved or doubled fail
        assert not coverage_ok(np.asarray(zk) * 2)[0], f"{k}: std/2 would pass ({msg})"
        assert not coverage_ok(np.asarray(zk) / 2)[0], f"{k}: 2 std would pass ({msg})"


def test_noise_estimate(scene):
    y, s, b = noisy(scene, 7)
    assert estm.noise_sigma(y, s) == pytest.approx(SIGMA_S, rel=0.12)
    assert estm.noise_sigma(y, b) == pytest.approx(SIGMA_B, rel=0.12)


# ---- bad input ----------------------------------------------------------------------------
CLI = ["--theta-deg", "25", "--flux-kg-s", "0.085", "--grain-diameter-m", "150e-6",
       "--particle-density-kg-m3", "2500", "--volume-fraction", "0.6"]


def run_bad(capsys, path, *extra):
    rc = main(["infer", str(path), *CLI, "--bootstrap", "0", "--out",
               str(Path(path).parent / "out"), *extra])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert Path(path).name in err
    return err


def test_missing_column(tmp_path, capsys, scene):
    y, s, b, _ = scene
    p = tmp_path / "nob.csv"
    p.write_text("y,s\n" + "\n".join(f"{a},{c}" for a, c in zip(y, s)) + "\n")
    err = run_bad(capsys, p)
    assert "column b" in err and "missing column b" in err and "y,s,b" in err


def test_non_monotonic_y(tmp_path, capsys, scene):
    y, s, b, _ = scene
    y = y.copy()
    y[100], y[101] = y[101], y[100]
    err = run_bad(capsys, write_profile(tmp_path / "swap.csv", y, s, b))
    assert "column y" in err and "not monotonic" in err and "strictly increasing" in err


def test_nan(tmp_path, capsys, scene):
    y, s, b, _ = scene
    s = s.copy()
    s[200] = np.nan
    err = run_bad(capsys, write_profile(tmp_path / "nan.csv", y, s, b))
    assert "column s" in err and "nan" in err.lower() and "finite" in err


def test_not_a_number(tmp_path, capsys, scene):
    y, s, b, _ = scene
    p = write_profile(tmp_path / "text.csv", y, s, b)
    lines = p.read_text().splitlines()
    lines[10] = "0.1,abc,0.2"
    p.write_text("\n".join(lines) + "\n")
    err = run_bad(capsys, p)
    assert "column s" in err and "'abc'" in err and "line 11" in err


def test_surface_below_base(tmp_path, capsys, scene):
    y, s, b, _ = scene
    err = run_bad(capsys, write_profile(tmp_path / "swapped.csv", y, b, s))  # s <-> b
    assert "below the base" in err and "column s" in err and "s - b >=" in err


def test_small_negative_depth_in_dry_parts_is_noise(scene):
    y, s, b = noisy(scene, 3)
    assert np.min(s - b) < -2 * SIGMA_S  # noise makes the dry surface dip below the base
    estm.estimate(y, s, b, params(25.0, 0.085))  # no error


def test_too_few_wetted_points(tmp_path, capsys):
    y = np.linspace(-0.04, 0.04, 33)  # 2.5 mm spacing
    y, s, b, _ = syn.forward_profile(25.0, 0.0005, RADIUS, RHEOLOGY, y=y)
    assert 3 <= np.count_nonzero(s > b) < profiles.MIN_WETTED
    err = run_bad(capsys, write_profile(tmp_path / "narrow.csv", y, s, b))
    assert "too few wetted points" in err and "at least 10" in err


def test_too_few_rows(tmp_path, capsys, scene):
    y, s, b, _ = scene
    err = run_bad(capsys, write_profile(tmp_path / "short.csv", y[::100], s[::100], b[::100]))
    assert "9 data rows" in err and "at least 10" in err


def test_flow_reaching_the_end_of_the_profile(tmp_path, capsys, scene):
    y, s, b, _ = scene
    k = slice(150, 700)  # cut off the dry channel on the left
    err = run_bad(capsys, write_profile(tmp_path / "cut.csv", y[k], s[k], b[k]))
    assert "first point of the profile" in err and "dry channel" in err


def test_missing_and_invalid_parameters(tmp_path, capsys, scene):
    y, s, b, _ = scene
    p = write_profile(tmp_path / "p.csv", y, s, b)
    rc = main(["infer", str(p), "--theta-deg", "25", "--flux-kg-s", "0.085",
               "--grain-diameter-m", "150e-6", "--volume-fraction", "0.6"])
    err = capsys.readouterr().err
    assert rc == 2 and "particle_density_kg_m3" in err and "--particle-density-kg-m3" in err
    err = run_bad(capsys, p, "--flux-kg-s", "-1")
    assert "flux_kg_s" in err and "-1" in err and "> 0" in err
    err = run_bad(capsys, p, "--volume-fraction", "1.5")
    assert "volume_fraction" in err and "(0, 1]" in err
    bad = write_profile(tmp_path / "h.csv", y, s, b, header={"theta_deg": "steep"})
    err = run_bad(capsys, bad)
    assert "theta_deg" in err and "steep" in err and "(0, 90)" in err
    assert main(["infer", str(p), *CLI, "--bootstrap", "-3"]) == 2
    err = capsys.readouterr().err
    assert "--bootstrap -3" in err and "allowed" in err


def test_read_errors_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        profiles.collect_files([str(tmp_path / "nothing.csv")])
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no \\*.csv"):
        profiles.collect_files([str(tmp_path / "empty")])


# ---- command line -------------------------------------------------------------------------
REQUIRED_JSON = ("inertial_number", "inertial_number_std", "mu1", "N2", "N2_std",
                 "surface_ratio", "surface_ratio_std", "C", "C_choice", "parabola_fit",
                 "regression", "n_points_used", "uncertainty")


def test_cli_single_file_default_out_and_units(tmp_path, capsys, scene, monkeypatch):
    y, s, b = noisy(scene, 11)
    (tmp_path / "a").mkdir()
    (tmp_path / "data").mkdir()
    p_m = write_profile(tmp_path / "data" / "run.csv", y, s, b)
    monkeypatch.chdir(tmp_path / "a")  # the default: ./inference, not the data's folder
    assert main(["infer", str(p_m), *CLI, "--bootstrap", "0"]) == 0
    assert not (tmp_path / "data" / "inference").exists()
    rec = json.loads((tmp_path / "a" / "inference" / "inference.json").read_text())
    assert (tmp_path / "a" / "inference" / "inference.png").stat().st_size > 10_000
    for k in REQUIRED_JSON:
        assert k in rec
    assert rec["C_choice"] == "C = 1 (paper)" and rec["C"] == 1.0
    assert rec["uncertainty"]["method"].startswith("linearised")
    assert rec["input_sources"]["theta_deg"] == "command line"
    assert rec["input_sources"]["gravity_m_s2"] == "default"
    assert not list((tmp_path / "a" / "inference").glob("*.tmp"))
    # the same profile in mm, reversed: same numbers
    (tmp_path / "b").mkdir()
    p_mm = write_profile(tmp_path / "b" / "run.csv", y[::-1], s[::-1], b[::-1], scale=1e3)
    monkeypatch.chdir(tmp_path / "b")
    assert main(["infer", str(p_mm), *CLI, "--bootstrap", "0", "--units", "mm"]) == 0
    rec2 = json.loads((tmp_path / "b" / "inference" / "inference.json").read_text())
    for k in ("N2", "inertial_number", "surface_ratio", "N2_std"):
        assert rec2[k] == pytest.approx(rec[k], rel=1e-9)
    assert "reversed" in rec2["note"]
    capsys.readouterr()


def test_cli_folder_with_per_file_values(tmp_path, capsys):
    folder = tmp_path / "runs"
    folder.mkdir()
    truths = {}
    for k, (theta, flux) in enumerate([(24.0, 0.07), (26.0, 0.09), (27.5, 0.06)]):
        y, s, b, truth = syn.forward_profile(theta, flux, RADIUS, RHEOLOGY)
        rng = np.random.default_rng(k)
        s = s + SIGMA_S * rng.standard_normal(y.size)
        b = b + SIGMA_B * rng.standard_normal(y.size)
        name = f"run{k}"
        write_profile(folder / f"{name}.csv", y * 1e3, s * 1e3, b * 1e3,
                      header={"theta_deg": theta, "flux_kg_s": flux, "units": "mm",
                              "true_N2": truth["N2"], "true_I": truth["I"],
                              "true_mu1": truth["mu1"]})
        truths[name] = truth
    out = tmp_path / "out"
    # command-line theta and flux are overridden by the files; the rest come from the CLI
    args = ["infer", str(folder), "--theta-deg", "45", "--flux-kg-s", "1.0",
            "--grain-diameter-m", "150e-6", "--particle-density-kg-m3", "2500",
            "--volume-fraction", "0.6", "--N1", "0.1", "--bootstrap", "20", "--out", str(out)]
    assert main(args) == 0
    stdout = capsys.readouterr().out
    assert "3 profiles" in stdout
    with (out / "inference_table.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["file"] for r in rows] == ["run0.csv", "run1.csv", "run2.csv"]
    assert "true_N2" in rows[0]
    assert (out / "inference_summary.png").stat().st_size > 10_000
    for name, truth in truths.items():
        rec = json.loads((out / f"{name}.json").read_text())
        for k in REQUIRED_JSON:
            assert k in rec
        assert (out / f"{name}.png").is_file()
        assert rec["input_sources"]["theta_deg"] == "file"
        assert rec["input_sources"]["grain_diameter_m"] == "command line"
        assert rec["inputs"]["theta_deg"] == truth_theta(rec)
        assert rec["C_choice"] == "self-consistent with N1 = 0.1"
        assert rec["uncertainty"]["method"] == "parametric residual bootstrap"
        assert rec["uncertainty"]["samples"] == 20
        assert abs(rec["N2"] - truth["N2"]) < 4 * rec["N2_std"]
        assert abs(rec["inertial_number"] - truth["I"]) < 4 * rec["inertial_number_std"]
        assert rec["metadata"]["true_N2"] == pytest.approx(truth["N2"])
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*"))


def truth_theta(rec):
    return {"run0.csv": 24.0, "run1.csv": 26.0, "run2.csv": 27.5}[Path(rec["file"]).name]


def test_shipped_synthetic_profiles(tmp_path, capsys):
    files = sorted(SHIPPED.glob("*.csv"))
    assert len(files) >= 5
    readme = (SHIPPED / "README.md").read_text()
    assert "SYNTHETIC" in readme and "make_synthetic_profiles.py" in readme
    for f in files:
        assert f.stat().st_size < 200_000
        assert f.read_text().startswith("# SYNTHETIC")
    out = tmp_path / "out"
    assert main(["infer", str(SHIPPED), "--N1", "0.1", "--bootstrap", "200", "--out",
                 str(out)]) == 0
    capsys.readouterr()
    z_n2, z_i = [], []
    for f in files:
        rec = json.loads((out / f"{f.stem}.json").read_text())
        meta = rec["metadata"]
        z_n2.append((rec["N2"] - meta["true_N2"]) / rec["N2_std"])
        z_i.append((rec["inertial_number"] - meta["true_I"]) / rec["inertial_number_std"])
    z_n2, z_i = np.array(z_n2), np.array(z_i)
    # each within 3 sigma, most within 1 sigma. Fixed data and bootstrap seeds: z_N2 = -2.9,
    # +0.7, -0.5, +1.3, +0.0, -0.8 and z_I = +1.1, +0.9, -1.6, +0.9, -0.0, +1.3. The 23-degree
    # file is a ~2.7-sigma noise draw (its seed was fixed before looking; over 400 seeds the
    # same set-up gives mean z = 0.01, std 0.99, see test_uncertainty_coverage).
    assert np.all(np.abs(z_n2) < 3), z_n2
    assert np.all(np.abs(z_i) < 3), z_i
    assert np.count_nonzero(np.abs(z_n2) < 1) >= 3, z_n2


def test_flat_noise_free_base_and_negative_seed_exit_2(tmp_path, capsys):
    y = np.linspace(-0.05, 0.05, 201)
    b = np.where(np.abs(y) < 0.03, 0.0, (np.abs(y) - 0.03) * 0.5)
    s = np.where(np.abs(y) < 0.03, 0.004, b)
    path = tmp_path / "flat.csv"
    path.write_text("y,s,b\n" + "".join(f"{a},{c},{e}\n" for a, c, e in zip(y, s, b)))
    common = ["--theta-deg", "25", "--flux-kg-s", "0.08", "--grain-diameter-m", "1.5e-4",
              "--particle-density-kg-m3", "2500", "--volume-fraction", "0.6"]
    assert main(["infer", str(path), *common, "--out", str(tmp_path / "o")]) == 2
    assert "column b" in capsys.readouterr().err
    assert main(["infer", str(path), *common, "--seed", "-1"]) == 2
    assert "--seed" in capsys.readouterr().err


# ---- the full-model correction (issue step 4) ---------------------------------------------
FULL_RHEOLOGY = {"mu1": {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279}, "N1": 0.1}


@pytest.fixture(scope="module")
def full_synthetic():
    """A profile made by the full solver (N2 = -0.12, eps ~ 0.06, Fr ~ 2.7), small noise."""
    from fvsolver.inference.synthetic import full_forward_profile

    params = {"theta_deg": 26.0, "flux_kg_s": 0.08, "grain_diameter_m": 150e-6,
              "particle_density_kg_m3": 2500.0, "volume_fraction": 0.6, "gravity_m_s2": 9.81}
    y, s, b, truth = full_forward_profile(26.0, 0.08, 0.1, {**FULL_RHEOLOGY, "N2": -0.12},
                                          grid=(32, 8))
    rng = np.random.default_rng(7)
    s_noisy = s + 2e-5 * rng.standard_normal(y.size)
    return y, s_noisy, b, truth, params


def test_full_model_correction_recovers_n2_of_a_full_solver_profile(full_synthetic):
    from fvsolver.inference.estimate import estimate
    from fvsolver.inference.full_fit import full_model_fit

    y, s, b, truth, params = full_synthetic
    est = estimate(y, s, b, params, 0.1, name="full-synthetic")
    rec = full_model_fit(y, s, b, params, FULL_RHEOLOGY, est, 0.1, grid=(32, 8))
    assert rec["converged"]
    assert abs(rec["N2"] - truth["N2"]) < 3 * rec["N2_std"]  # same grid as the data
    # the shallow estimate is biased by the finite eps; the correction removes the bias
    assert abs(est.N2 - truth["N2"]) > 5 * abs(rec["N2"] - truth["N2"])
    assert rec["N2_shallow"] == est.N2 and rec["N2_difference"] == rec["N2"] - est.N2
    assert rec["epsilon"] == pytest.approx(truth["epsilon"], rel=1e-3)
    assert rec["rms_residual_m"] < 2 * 2e-5 + 1e-6  # down to the noise


def test_full_model_correction_with_the_area_fitted(full_synthetic):
    from fvsolver.inference.estimate import estimate
    from fvsolver.inference.full_fit import full_model_fit

    y, s, b, truth, params = full_synthetic
    est = estimate(y, s, b, params, 0.1, name="full-synthetic")
    rec = full_model_fit(y, s, b, params, FULL_RHEOLOGY, est, 0.1, fit_area=True,
                         grid=(32, 8))
    assert abs(rec["N2"] - truth["N2"]) < 3 * rec["N2_std"]
    # the data obey the same mu1 law, so the fitted area carries the measured flux
    assert rec["flux_predicted_kg_s"] == pytest.approx(0.08, rel=5e-3)


def test_full_model_option_on_the_command_line(tmp_path, capsys):
    from fvsolver.front.cli import main

    rh = tmp_path / "rheology.toml"
    rh.write_text('[rheology]\nmu1 = { law = "jop", mu_s = 0.382, mu_2 = 0.643, I_0 = 0.279 }'
                  '\nN1 = 0.1\n')
    prof = ROOT / "cases" / "synthetic-profiles" / "synthetic_theta26.0_Q080gs.csv"
    assert main(["infer", str(prof), "--N1", "0.1", "--bootstrap", "0", "--full-model",
                 str(rh), "--full-grid", "24x6", "--out", str(tmp_path / "o")]) == 0
    rec = json.loads((tmp_path / "o" / "inference.json").read_text())
    fm = rec["full_model"]
    assert fm["N2_shallow"] == rec["N2"] and math.isfinite(fm["N2"]) and fm["N2_std"] > 0
    # the full solves use a case's default columns (clustered toward the contact lines)
    from fvsolver.io.schema import SCHEMA
    assert fm["grid"]["clustering"] == SCHEMA["grid"]["clustering"].default > 0
    assert (fm["grid"]["ny"], fm["grid"]["nsigma"]) == (24, 6)
    assert "full model" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("[rheology]\nN1 = 0.1\n")
    assert main(["infer", str(prof), "--full-model", str(bad), "--out", str(tmp_path)]) == 2
    assert "mu1" in capsys.readouterr().err
    assert main(["infer", str(prof), "--fit-area", "--out", str(tmp_path)]) == 2
    for bad_grid in ("24x", "23x6", "24x2"):
        assert main(["infer", str(prof), "--full-model", str(rh), "--full-grid", bad_grid,
                     "--out", str(tmp_path)]) == 2
        assert "--full-grid" in capsys.readouterr().err


def test_full_model_rheology_without_a_steady_flow_names_the_file(tmp_path, capsys):
    rh = tmp_path / "slippery.toml"
    rh.write_text("[rheology]\nmu1 = 0.2\nN1 = 0.1\n")  # never reaches tan(theta)
    prof = ROOT / "cases" / "synthetic-profiles" / "synthetic_theta26.0_Q080gs.csv"
    assert main(["infer", str(prof), "--bootstrap", "0", "--full-model", str(rh),
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "slippery.toml" in err and "rheology" in err
    listy = tmp_path / "list.toml"
    listy.write_text('rheology = ["mu1"]\n')
    assert main(["infer", str(prof), "--full-model", str(listy), "--out", str(tmp_path)]) == 2


# ---- plausibility of the inputs and batches with bad files (issue 9) ----------------------
def test_a_profile_in_mm_read_as_metres_is_refused(tmp_path, capsys, scene):
    y, s, b = noisy(scene, 11)
    p = write_profile(tmp_path / "in_mm.csv", y, s, b, scale=1e3)  # no --units mm
    err = run_bad(capsys, p)
    assert "profile width" in err and "80 m" in err and "at most 10 m" in err
    assert "--units mm" in err
    assert not (tmp_path / "out").exists()


def test_a_flux_in_g_per_s_typed_as_kg_per_s_is_refused(tmp_path, capsys, scene):
    y, s, b = noisy(scene, 11)
    p = write_profile(tmp_path / "run.csv", y, s, b)
    err = run_bad(capsys, p, "--flux-kg-s", "85")  # 85 g/s
    assert "inertial number" in err and "0.0001 <= I <= 10" in err
    assert "flux_kg_s = 85 (--flux-kg-s)" in err and "--flux-kg-s 0.085" in err
    i = float(err.split("I = ")[1].split()[0])
    assert 150 < i < 300  # ~ 1000 x the true I ~ 0.21


def test_a_grain_diameter_in_mm_is_refused(tmp_path, capsys, scene):
    y, s, b = noisy(scene, 11)
    p = write_profile(tmp_path / "run.csv", y, s, b)
    err = run_bad(capsys, p, "--grain-diameter-m", "0.15")
    assert "wetted width" in err and "grain diameters" in err and "at least 3" in err
    assert "grain_diameter_m = 0.15" in err


def test_an_unusual_inertial_number_is_a_warning(tmp_path, capsys, scene):
    y, s, b = noisy(scene, 11)
    p = write_profile(tmp_path / "run.csv", y, s, b)
    out = tmp_path / "o"
    args = ["infer", str(p), *CLI, "--bootstrap", "0", "--out", str(out)]
    assert main(args) == 0
    assert "warning" not in capsys.readouterr().err
    assert json.loads((out / "inference.json").read_text())["warnings"] == []
    assert main([*args, "--flux-kg-s", "0.5"]) == 0  # I ~ 1.2: fast, but possible
    err = capsys.readouterr().err
    assert "warning" in err and "inertial number" in err and "run.csv" in err
    rec = json.loads((out / "inference.json").read_text())
    assert 1 < rec["inertial_number"] < 10
    assert len(rec["warnings"]) == 1 and "unusual" in rec["warnings"][0]


def test_depth_width_ratio_limits():
    from types import SimpleNamespace

    from fvsolver.inference.checks import check_estimate
    from fvsolver.inference.profiles import Profile

    y = np.linspace(-0.05, 0.05, 11)
    prof = Profile("deep.csv", y, y, y, {**params(25.0, 0.085), "units": "m"},
                   {"units": "default"})

    def est(depth):
        return SimpleNamespace(y_left=-0.02, y_right=0.02, max_depth=depth, I=0.2)

    assert check_estimate(prof, est(0.004)) == []  # depth / width = 0.1
    (w,) = check_estimate(prof, est(0.016))  # 0.4
    assert w.startswith("depth/width") and "0.4" in w
    with pytest.raises(InputError, match="deeper than wide") as info:
        check_estimate(prof, est(0.06))  # 1.5
    assert info.value.file == "deep.csv" and info.value.key == "depth/width"


def test_a_batch_writes_the_good_files_and_names_the_bad(tmp_path, capsys, scene):
    y, s, b = noisy(scene, 11)
    folder = tmp_path / "runs"
    folder.mkdir()
    write_profile(folder / "a_good.csv", y, s, b)
    write_profile(folder / "b_mm.csv", y, s, b, scale=1e3)  # mm read as metres
    corrupt = write_profile(folder / "c_corrupt.csv", y, s, b)
    lines = corrupt.read_text().splitlines()
    lines[20] = "0.1,abc,0.2"
    corrupt.write_text("\n".join(lines) + "\n")
    write_profile(folder / "d_good.csv", y[::-1], s[::-1], b[::-1])
    out = tmp_path / "out"
    (out).mkdir()
    (out / "c_corrupt.json").write_text("{}")  # a stale result of an earlier run
    args = ["infer", str(folder), *CLI, "--bootstrap", "0", "--out", str(out)]
    assert main(args) == 2
    cap = capsys.readouterr()
    assert "2 of 4 profiles failed" in cap.err
    assert "b_mm.csv" in cap.err and "--units mm" in cap.err
    assert "c_corrupt.csv" in cap.err and "'abc'" in cap.err
    for name in ("a_good", "d_good"):
        assert json.loads((out / f"{name}.json").read_text())["N2"] < 0
        assert (out / f"{name}.png").is_file()
        assert name in cap.out
    assert not (out / "b_mm.json").exists() and not (out / "c_corrupt.json").exists()
    with (out / "inference_table.csv").open() as fh:
        assert [r["file"] for r in csv.DictReader(fh)] == ["a_good.csv", "d_good.csv"]
    assert (out / "inference_summary.png").is_file()
    with (out / command.FAILED_TABLE).open() as fh:
        failed = list(csv.DictReader(fh))
    assert [Path(r["file"]).name for r in failed] == ["b_mm.csv", "c_corrupt.csv"]
    assert [r["exit_code"] for r in failed] == ["2", "2"]
    assert "profile width" in failed[0]["error"] and "line 21" in failed[1]["error"]
    # fixed: everything written, the list of failures removed
    (folder / "b_mm.csv").unlink()
    corrupt.unlink()
    assert main(args) == 0
    capsys.readouterr()
    assert not (out / command.FAILED_TABLE).exists()


def test_several_files_one_missing(tmp_path, capsys, scene):
    y, s, b = noisy(scene, 11)
    good = write_profile(tmp_path / "good.csv", y, s, b)
    out = tmp_path / "out"
    assert main(["infer", str(good), str(tmp_path / "typo.csv"), *CLI, "--bootstrap", "0",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "typo.csv" in err and "no such file" in err and "1 of 2 profiles failed" in err
    assert (out / "good.json").is_file() and (out / "inference_table.csv").is_file()


def test_the_full_model_refuses_laws_the_full_problem_cannot_carry(full_synthetic):
    from fvsolver.inference.full_fit import FullModel

    y, _, b, _, params = full_synthetic
    laws = {"mu1": FULL_RHEOLOGY["mu1"], "N1": {"law": "linear", "a": 0.1, "b": 0.3}}
    model = FullModel(y, b, params, laws, None, slice(0, y.size))
    with pytest.raises(InputError, match="full model cannot use these laws") as err:
        model._setup(-0.1)
    assert err.value.key == "--full-model" and "falls below tan(theta)" in str(err.value)
    FullModel(y, b, params, FULL_RHEOLOGY, None, slice(0, y.size))._setup(-0.1)  # admissible
