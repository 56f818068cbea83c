"""The continuum model with a DEM's own laws, against the DEM (docs/dem.md, "The model
against the grains"): the full solver with the laws of OUT/rheology-dem.toml at the DEM's
cross-section area and Froude number, its secondary flow in the bands of
fvsolver.dem.secondary beside the DEM's (with the DEM's errors), and the same over a scan
of the aspect ratio eps (where the vortices' sense turns).

    python scripts/dem_model_sense.py CASE_DIR OUT [--eps 0.02,0.05,...] [--grid 64x16]
        [--fr-off] [--n1-off]

OUT holds dem.nc and rheology-dem.toml (fvsolver dem --coarse-grain). The velocity scale
of the model follows the fitted law's I_char (3.16), so its v and w are converted to the
DEM's units (the case's U) by I_char(fit) / I_char(case). Fr = I_char (H/d) sqrt(phi).
The asymptotic solution of each run is at the case's flux (its own fill), so its bands are
shown for their sign only.
"""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

from fvsolver.dem import secondary
from fvsolver.dem.scene import build_scene
from fvsolver.front.cli import main as fvsolver
from fvsolver.front.dem import model_settings
from fvsolver.io import netcdf
from fvsolver.io.case import load_case


def dem_numbers(out: Path) -> tuple[dict, dict, dict]:
    data, attrs = netcdf.read(out / "dem.nc")
    stats = {k: (float(attrs[f"{k}_mean"]), float(attrs[f"{k}_se"])) for k in secondary.NAMES}
    return data, attrs, stats


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case_dir")
    ap.add_argument("out")
    ap.add_argument("--eps", default="", help="aspect ratios of the scan (Fr = 0 there)")
    ap.add_argument("--grid", default="64x16")
    ap.add_argument("--fr-off", action="store_true", help="also the run at Fr = 0")
    ap.add_argument("--n1-off", action="store_true", help="also the run with N1 = 0")
    args = ap.parse_args(argv)
    out = Path(args.out)
    case = load_case(args.case_dir)
    data, attrs, dem = dem_numbers(out)
    table = tomllib.loads((out / "rheology-dem.toml").read_text())["rheology"]
    # the grains' state as `fvsolver dem --compare` puts the model there, on this grid
    sets, to_model = model_settings(case, build_scene(case), data, attrs, table)
    ratio = 1.0 / to_model  # model units -> the DEM's (the case's U)
    i_fit = case.I_char / to_model
    fr = float(next(v for v in sets if v.startswith("flow.froude=")).split("=")[1])
    area = float(next(v for v in sets if v.startswith("solver.area=")).split("=")[1])
    ny, ns = args.grid.split("x")
    base = ["--quiet", "--set", "output.figures=false"]
    for item in sets:
        if not item.startswith(("grid.", "flow.froude=")):
            base += ["--set", item]
    base += ["--set", f"grid.ny={ny}", "--set", f"grid.nsigma={ns}",
             "--set", "grid.clustering=0"]
    print(f"DEM: eps {case.epsilon:g}, area {area:.4f} (H W), width {attrs['width']:.4f}, "
          f"surface ratio fit {attrs['surface_ratio_fit']:.4f}; fitted I_char {i_fit:.4f}, "
          f"Fr {fr:.4f}")
    print("DEM bands (units of the case's U): " + ", ".join(
        f"{k} {m:+.2e} +- {s:.1e}" for k, (m, s) in dem.items())
        + f"; sense {attrs['secondary_sense']}")
    runs = [("DEM's eps and Fr", case.epsilon, fr, [])]
    if args.fr_off:
        runs.append(("Fr = 0", case.epsilon, 0.0, []))
    if args.n1_off:
        runs.append(("N1 = 0", case.epsilon, fr, ["--set", "rheology.N1=0"]))
    runs += [(f"eps {e}", float(e), 0.0, []) for e in args.eps.split(",") if e]
    print("| run | eps | Fr | centre_w | v_odd_bed | v_odd_surface | sense | surface ratio | "
          "width | asymptotic sense |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, eps, froude, extra in runs:
        folder = out / "model" / label.replace(" ", "_").replace("'", "").replace("=", "")
        code = fvsolver(["run", args.case_dir, "--out", str(folder), *base, "--set",
                         f"flow.epsilon={eps!r}", "--set", f"flow.froude={froude!r}", *extra])
        if code != 0:
            print(f"| {label} | {eps:g} | {froude:.3g} | no steady state (exit {code}) |")
            continue
        f, a = netcdf.read(folder / "solution.nc")
        s, _ = netcdf.read(folder / "asymptotic.nc")
        b = {k: v * ratio for k, v in secondary.bands(f["v"], f["w"], f["xi"],
                                                      f["sigma"]).items()}
        ba = secondary.bands(s["v"], s["w"], s["xi"], s["sigma"])
        exact = {k: (v, 0.0) for k, v in b.items()}
        print(f"| {label} | {eps:g} | {froude:.3g} | {b['centre_w']:+.2e} | "
              f"{b['v_odd_bed']:+.2e} | {b['v_odd_surface']:+.2e} | "
              f"{secondary.sense(exact)} | {a['surface_ratio_fit']:.4f} | {a['width']:.4f} | "
              f"{secondary.sense({k: (v, 0.0) for k, v in ba.items()})} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
