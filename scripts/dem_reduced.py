"""The reduced DEM scene (cases/dem-reduced): run it through ``fvsolver dem --run``,
coarse-grain the dumps after the settling time, fit the laws, and print what docs/dem.md
reports (the kinetic energy series, the step rate, the surface ratio against the
asymptotic one, the fitted laws).

    python scripts/dem_reduced.py [--duration S] [--settle S] [--out DIR] [--skip-run]

``--duration`` shortens the run (the case asks 5 s of flow: about 3 h on one core);
``--settle`` drops the dumps before that time from the averages; ``--skip-run``
coarse-grains the dumps an earlier (perhaps interrupted) run left in OUT/dem/dump.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / "cases" / "dem-reduced"


def kinetic_energy(log: Path) -> list[tuple[int, float]]:
    """(step, kinetic energy of the flowing grains, J) from LAMMPS's thermo lines."""
    rows = []
    for line in log.read_text().splitlines():
        m = re.match(r"^\s+(\d+)\s+(\d+)\s+([-+0-9.eE]+)\s*$", line)
        if m:
            rows.append((int(m.group(1)), float(m.group(3))))
    return rows


def main(argv=None) -> int:
    from fvsolver.front.cli import main as fvsolver

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, help="seconds of flow (default: the case's)")
    p.add_argument("--settle", type=float, default=0.5, help="seconds dropped (default 0.5)")
    p.add_argument("--out", default=str(CASE / "output"))
    p.add_argument("--ranks", type=int, default=1)
    p.add_argument("--skip-run", action="store_true")
    args = p.parse_args(argv)
    out = Path(args.out)
    sets = ["--set", f"dem.duration_s={args.duration}"] if args.duration else []
    if not args.skip_run:
        rc = fvsolver(["dem", str(CASE), "--out", str(out), "--run", "--ranks",
                       str(args.ranks), *sets])
        if rc:
            return rc
    record = json.loads((out / "dem" / "dem_run.json").read_text())
    dt = record["dt_s"]
    dumps = sorted((out / "dem" / "dump").glob("dump.*.txt"),
                   key=lambda q: int(q.name.split(".")[1]))
    kept = [q for q in dumps if int(q.name.split(".")[1]) * dt >= args.settle]
    print(f"{len(dumps)} dumps, {len(kept)} after t = {args.settle} s")
    every = record["dump_every"]
    series = dict(kinetic_energy(out / "dem" / "log.lammps"))  # chunks repeat their ends
    for step in sorted(k for k in series if k % every == 0):
        print(f"t = {step * dt:8.4f} s  KE = {series[step]:.6g} J")
    if len(kept) < 2:
        print("fewer than 2 dumps after the settling time: nothing to coarse-grain")
        return 1
    rc = fvsolver(["dem", str(CASE), "--out", str(out), *sets, "--coarse-grain",
                   *map(str, kept)])
    if rc:
        return rc
    from fvsolver.io import netcdf
    from fvsolver.io.case import load_case

    data, attrs = netcdf.read(out / "dem.nc")
    case = load_case(CASE)
    print(f"surface ratio: DEM fit {attrs['surface_ratio_fit']:.4g}, asymptotic "
          f"{case.rheology.surface_ratio(case.steady.I0):.4g}")
    print(f"width {attrs['width']:.4g} W (contact lines {attrs['y_left']:.4g}, "
          f"{attrs['y_right']:.4g}), phi_bulk {attrs['phi_bulk']:.4g}")
    # momentum balance: in a shallow steady flow -sigma_zz(z) = int_z^s rho g cos(theta) dz,
    # in units of P: int_z^s phi / phi_case dz (z in H), column by column
    import numpy as np

    phi_case = attrs["P_Pa"] / (attrs["particle_density_kg_m3"] * 9.81 * attrs["H_m"]
                                * np.cos(np.radians(attrs["theta_deg"])))
    z, phi = data["z"], data["phi"]
    dz = np.diff(z, axis=0)
    mid_phi = 0.5 * (phi[1:] + phi[:-1]) / phi_case
    above = np.concatenate([np.cumsum((mid_phi * dz)[::-1], axis=0)[::-1],
                            np.zeros((1, z.shape[1]))]) + phi[-1] / phi_case * (data["s"] - z[-1])
    c = z.shape[1] // 2
    for k in range(0, z.shape[0], max(1, z.shape[0] // 4)):
        print(f"centre column, sigma = {data['sigma'][k]:.3g}: -sigma_zz = "
              f"{-data['sigma_zz'][k, c]:.4g} +- {data['sigma_zz_se'][k, c]:.2g}, weight above "
              f"{above[k, c]:.4g}")
    mid = data["u"].shape[0] // 2
    print(f"u at mid-depth: {' '.join(f'{v:.3g}' for v in data['u'][mid])}")
    print((out / "rheology-dem.toml").read_text())
    import tomllib

    from fvsolver.dem.compare import against_asymptotic
    from fvsolver.errors import InputError, PhysicsError
    from fvsolver.model.rheology import make_rheology

    for label, laws in (("the case's laws", None), ("the laws fitted to the DEM", "fit")):
        try:
            if laws == "fit":
                table = tomllib.loads((out / "rheology-dem.toml").read_text())["rheology"]
                laws = make_rheology(table)
            cmp = against_asymptotic(case, data, laws)
        except (InputError, PhysicsError) as exc:
            print(f"against the asymptotic solution with {label}: none ({exc})")
            continue
        print(f"against the asymptotic solution with {label}: " + ", ".join(
            f"{k} = {v:.4g}" for k, v in cmp.items()))
    figure(data, out / "figures" / "dem_fields.png")
    return 0


def figure(data: dict, path: Path) -> Path:
    """The coarse-grained fields on the section (the paper's figure 5 and 6a, c, e, g)."""
    import numpy as np

    from fvsolver.figures.plots import pyplot

    plt = pyplot()
    y = data["y"][None, :] * (0 * data["sigma"][:, None] + 1)
    z = data["z"]
    names = {"phi": "phi", "u": "u / U", "v": "v / U", "w": "w / U",
             "p": "p / (rho g H cos theta)", "inertial_number": "I", "mu1": "mu1",
             "N1": "N1", "N2": "N2"}
    fig, axes = plt.subplots(3, 3, figsize=(12, 7), sharex=True, sharey=True)
    for ax, (name, label) in zip(axes.ravel(), names.items(), strict=True):
        diverging = name in ("v", "w")
        lim = float(np.max(np.abs(data[name]))) if diverging else None
        im = ax.pcolormesh(y, z, data[name], shading="nearest",
                           cmap="RdBu_r" if diverging else None,
                           vmin=-lim if diverging else None, vmax=lim)
        ax.plot(data["y"], data["s"], "r-", lw=1, label="surface")
        ax.plot(data["y"], data["b"], color="brown", lw=1, label="base")
        se = data.get(name + "_se")
        typical = f", median se {np.median(se):.2g}" if se is not None else ""
        ax.set_title(f"{label}{typical}", fontsize=9)
        fig.colorbar(im, ax=ax)
    for ax in axes[-1]:
        ax.set_xlabel("y / W")
    for ax in axes[:, 0]:
        ax.set_ylabel("z / H")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    sys.exit(main())
