#!/usr/bin/env python
"""Regenerate the SYNTHETIC example profiles in cases/synthetic-profiles/.

Each file is the section-4 asymptotic solution (fvsolver.inference.synthetic.forward_profile) of a
dimensional parabolic channel b = y^2 / (2 R), R = 0.1 m, for glass beads (d = 150 um,
rho_p = 2500 kg/m^3, phi = 0.6), a Jop friction law, N1 = 0.1 and N2 = -0.05 - 0.15 I,
sampled every 0.1 mm over -45 mm ... 45 mm (dry channel on both sides), with Gaussian noise
of sigma_s = 150 um (one grain diameter) on s and sigma_b = 30 um on b. Values in mm.

    .venv/bin/python scripts/make_synthetic_profiles.py [--out cases/synthetic-profiles]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np

from fvsolver import __version__
from fvsolver.inference.synthetic import forward_profile

RADIUS_M = 0.1
GRAIN_DIAMETER_M = 150e-6
PARTICLE_DENSITY = 2500.0
VOLUME_FRACTION = 0.6
GRAVITY = 9.81
MU1 = {"law": "jop", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279}
N1 = 0.1
N2 = {"law": "linear", "a": -0.05, "b": -0.15}
SIGMA_S_M = 150e-6
SIGMA_B_M = 30e-6
Y_M = np.linspace(-0.045, 0.045, 901)
#: (theta in degrees, flux in kg/s, seed) of each run.
RUNS = [(23.0, 0.140, 1), (24.0, 0.060, 2), (25.0, 0.110, 3),
        (26.0, 0.080, 4), (27.0, 0.130, 5), (28.0, 0.050, 6)]


def make_run(theta_deg: float, flux: float, seed: int) -> tuple[str, str]:
    y, s, b, truth = forward_profile(
        theta_deg, flux, RADIUS_M, {"mu1": MU1, "N1": N1, "N2": N2},
        grain_diameter_m=GRAIN_DIAMETER_M, particle_density_kg_m3=PARTICLE_DENSITY,
        volume_fraction=VOLUME_FRACTION, gravity_m_s2=GRAVITY, y=Y_M)
    rng = np.random.default_rng(seed)
    s_noisy = s + SIGMA_S_M * rng.standard_normal(y.size)
    b_noisy = b + SIGMA_B_M * rng.standard_normal(y.size)
    name = f"synthetic_theta{theta_deg:04.1f}_Q{flux * 1e3:03.0f}gs.csv"
    lines = [
        "# SYNTHETIC profile: NOT a measurement.",
        f"# Made by scripts/make_synthetic_profiles.py (fvsolver {__version__}) from the",
        "# section-4 asymptotic solution of a parabolic channel b = y^2/(2R) plus Gaussian noise.",
        "# Rheology: mu1 Jop (mu_s 0.382, mu_2 0.643, I_0 0.279); N1 0.1; N2 -0.05 - 0.15 I.",
        "# Columns y, s (flow surface), b (empty channel) in mm; keys below are read by",
        "# fvsolver infer (theta_deg ... units) or kept as metadata (true_*, noise, seed).",
        f"# theta_deg = {theta_deg!r}",
        f"# flux_kg_s = {flux!r}",
        f"# grain_diameter_m = {GRAIN_DIAMETER_M!r}",
        f"# particle_density_kg_m3 = {PARTICLE_DENSITY!r}",
        f"# volume_fraction = {VOLUME_FRACTION!r}",
        f"# gravity_m_s2 = {GRAVITY!r}",
        "# units = mm",
        f"# true_I = {truth['I']!r}",
        f"# true_N2 = {truth['N2']!r}",
        f"# true_N1 = {truth['N1']!r}",
        f"# true_C = {truth['C']!r}",
        f"# true_mu1 = {truth['mu1']!r}",
        f"# true_surface_ratio = {truth['surface_ratio']!r}",
        f"# true_max_depth_m = {truth['max_depth_m']!r}",
        f"# true_contact_right_m = {truth['y_right_m']!r}",
        f"# true_epsilon = {truth['epsilon']!r}",
        f"# channel_radius_m = {RADIUS_M!r}",
        f"# noise_sigma_s_m = {SIGMA_S_M!r}",
        f"# noise_sigma_b_m = {SIGMA_B_M!r}",
        f"# noise_seed = {seed}",
        "y,s,b",
    ]
    for yy, ss, bb in zip(y * 1e3, s_noisy * 1e3, b_noisy * 1e3):
        lines.append(f"{yy:.2f},{ss:.5f},{bb:.5f}")
    return name, "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "cases"
                                             / "synthetic-profiles"))
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for theta_deg, flux, seed in RUNS:
        name, text = make_run(theta_deg, flux, seed)
        fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".tmp")
        os.chmod(tmp, 0o644)
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        os.replace(tmp, out / name)
        print(out / name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
