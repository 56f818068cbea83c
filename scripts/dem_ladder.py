"""The DEM ladder against the model (docs/dem.md, "The ladder"): per steady scene, what the
grains say (gate, Fr, I range, laws, the secondary flow's sense and strength, the surface
ratio and the width, each with its error) beside the full model with the grains' laws at
their area and Froude number, the asymptotic solution with the same laws (at its own
fill), and the full model with the case's own glass-bead Jop law at the Froude number that
law's I_char gives.

    python scripts/dem_ladder.py LABEL:CASE_DIR:OUT[:KEY=VALUE,...] ... [--csv FILE]

OUT holds dem.nc and rheology-dem.toml (``fvsolver dem --coarse-grain``); the script runs
``fvsolver dem --compare`` where OUT/dem-compare is missing, and the Jop model in
OUT/model/jop. The KEY=VALUE are the --set the scene ran with. The strength is max |psi|,
psi = int_b^z v dz' in units of U H (the DEM's: the mean over its windows, with the error
of that mean; all in the case's U). The surface ratio is the slope of s against b over all
columns, and over the central half of the wetted width ("central").
"""

from __future__ import annotations

import argparse
import csv
import tomllib
from pathlib import Path

import numpy as np

from fvsolver.dem import secondary
from fvsolver.dem.scene import build_scene
from fvsolver.figures.plots import streamfunction
from fvsolver.front.cli import main as fvsolver
from fvsolver.front.dem import model_settings
from fvsolver.io import netcdf
from fvsolver.io.case import load_case


def _psi_max(z, v) -> float:
    return float(np.max(np.abs(streamfunction(z, v))))


def _ratios(y, b, s) -> tuple[float, float]:
    """s_y / b_y over all columns and over the central half of the width."""
    half = 0.25 * (y.max() - y.min())
    mid = np.abs(y - 0.5 * (y.max() + y.min())) < half
    return float(np.polyfit(b, s, 1)[0]), float(np.polyfit(b[mid], s[mid], 1)[0])


def _model_row(folder: Path, ratio: float) -> dict:
    """A solution file's numbers, its velocities times ``ratio`` (into the case's U)."""
    f, a = netcdf.read(folder)
    flows = secondary.bands(f["v"] * ratio, f["w"] * ratio, f["xi"], f["sigma"])
    allc, central = _ratios(f["y"], f["b"], f["s"])
    size = max(abs(v) for v in flows.values())
    sense = ("none (below 1e-6 U)" if size < 1e-6 else
             secondary.sense({k: (v, 0.0) for k, v in flows.items()}))
    return {**flows, "sense": sense,
            "psi_max": _psi_max(f["z"], f["v"] * ratio), "ratio": allc, "ratio_central":
            central, "width": float(a["width"])}


def _dem_row(out: Path) -> tuple[dict, dict, dict]:
    d, a = netcdf.read(out / "dem.nc")
    # max |psi| of the mean field (a max over noisy windows is biased up), its error that
    # of psi at that cell over the windows
    psi = streamfunction(d["z"], d["v"])
    k = np.unravel_index(np.argmax(np.abs(psi)), psi.shape)
    at_k = np.array([streamfunction(d["z"], v)[k] for v in d["v_window"]])
    n = at_k.size
    allc, central = _ratios(d["y"], d["b"], d["s"])
    row = {k: (float(a[f"{k}_mean"]), float(a[f"{k}_se"])) for k in secondary.NAMES}
    row.update(sense=a["secondary_sense"], psi_max=(float(abs(psi[k])),
               float(at_k.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan")),
               ratio=(allc, float(a.get("surface_ratio_fit_se", float("nan")))),
               ratio_central=(central, float("nan")),
               width=(float(a["width"]), float(np.std(d["wetted_width"], ddof=1)
                                                / np.sqrt(n)) if n > 1 else float("nan")))
    return row, d, a


def _laws(out: Path) -> list[str]:
    """The table's chosen law lines, each with its errors (the comment above it)."""
    lines = (out / "rheology-dem.toml").read_text().splitlines()
    rows = []
    for ln in lines:
        name = ln.split("=")[0].strip()
        if name in ("mu1", "N1", "N2") and not ln.startswith("#"):
            head = next(c for c in lines if c.startswith(f"# {name}: "))
            errs = head.split("(", 1)[1].split(", jackknife")[0]
            rows.append(f"{ln.strip()} ({errs})")
    return rows


def _fold(folder: Path) -> str:
    """Where the run's log places the fold of the steady branch, if it found one."""
    log = folder / "log.txt"
    text = log.read_text() if log.is_file() else ""
    key = "finds a fold of the steady branch at (eps, Fr) = ("
    if key not in text:
        return ""
    return "fold at Fr = " + text.split(key, 1)[1].split(")")[0].split(",")[1].strip()


def _with_laws(case_dir, case, scene, out, data, attrs, set_args, rows, terms) -> float:
    """The rows of the model with the grains' laws (and each term off with ``terms``);
    returns the Froude number the fitted law's I_char gives."""
    table = tomllib.loads((out / "rheology-dem.toml").read_text())["rheology"]
    if not (out / "dem-compare" / "solution.nc").is_file():
        fvsolver(["dem", case_dir, "--out", str(out), "--compare", "--quiet", *set_args])
    msets, to_model = model_settings(case, scene, data, attrs, table)
    compare = out / "dem-compare"
    rows["full, grains' laws"] = (_model_row(compare / "solution.nc", 1 / to_model)
                                  if (compare / "solution.nc").is_file() else None)
    rows["asymptotic, grains' laws (own fill)"] = _model_row(compare / "asymptotic.nc",
                                                             1 / to_model)
    if terms:  # each term of the model switched off in turn, at the grains' state
        from fvsolver.model.rheology import make_rheology

        fitted = make_rheology(table)
        i0 = fitted.steady_inertial_number(case.theta).I0
        flat = {"law": "linear", "a": float(fitted.mu1(np.array([i0]))[0]) - 1e-3 * i0,
                "b": 1e-3}  # the friction flat at its I0 value (a slope that keeps I0)
        from fvsolver.io.toml_writer import toml_value

        for name, extra in (("Fr = 0", ["flow.froude=0.0"]), ("N1 = 0", ["rheology.N1=0.0"]),
                            ("N2 = 0", ["rheology.N2=0.0"]),
                            ("mu1 flat", [f"rheology.mu1={toml_value(flat)}"])):
            folder = out / "model" / name.replace(" ", "").replace("=", "")
            code = fvsolver(["run", case_dir, "--out", str(folder), "--quiet", "--set",
                             "output.figures=false", *set_args,
                             *[a for x in [*msets, *extra] for a in ("--set", x)]])
            rows[f"full, grains' laws, {name}"] = (
                _model_row(folder / "solution.nc", 1 / to_model) if code == 0
                else f"exit {code}")
    return float(next(v for v in msets if v.startswith("flow.froude=")).split("=")[1])


def scene_numbers(label: str, case_dir: str, out: Path, sets: list[str],
                  terms: bool = False) -> dict:
    case = load_case(case_dir, sets)
    scene = build_scene(case)
    dem, data, attrs = _dem_row(out)
    set_args = [a for s in sets for a in ("--set", s)]
    rows = {"DEM": dem}
    fr_fit = float("nan")
    if (out / "rheology-dem.toml").is_file():  # laws (a steady scene): the model with them
        fr_fit = _with_laws(case_dir, case, scene, out, data, attrs, set_args, rows, terms)
    own = tomllib.loads(Path(case.file).read_text())["rheology"]

    jsets, jscale = model_settings(case, scene, data, attrs, own)
    fr_jop = float(next(v for v in jsets if v.startswith("flow.froude=")).split("=")[1])
    folder = out / "model" / "jop"
    code = fvsolver(["run", case_dir, "--out", str(folder), "--quiet", "--set",
                     "output.figures=false", *set_args,
                     *[a for s in jsets for a in ("--set", s)]])
    rows[f"full, case's Jop law (Fr {fr_jop:.3g})"] = (
        _model_row(folder / "solution.nc", 1 / jscale) if code == 0
        else f"exit {code}; {_fold(folder) or 'no fold located'}")
    folder0 = out / "model" / "jop-fr0"  # the Jop law's secondary flow without inertia
    code = fvsolver(["run", case_dir, "--out", str(folder0), "--quiet", "--set",
                     "output.figures=false", *set_args,
                     *[a for s in jsets for a in ("--set", s)], "--set", "flow.froude=0.0"])
    rows["full, case's Jop law (Fr 0)"] = (_model_row(folder0 / "solution.nc", 1 / jscale)
                                           if code == 0 else f"exit {code}")
    i = data["inertial_number"]
    depth = float(np.mean(data["centre_depth"])) * scene.H / scene.d  # the grains' own
    return {"label": label, "eps": case.epsilon, "depth_d": depth,
            "steady": int(attrs["steady"]), "window": (attrs["t_first_s"], attrs["t_last_s"],
                                                       int(attrs["n_windows"])),
            "fr_fit": fr_fit, "I": (float(np.nanmin(i)), float(np.nanmax(i))),
            "laws": _laws(out) if (out / "rheology-dem.toml").is_file() else
            ["none: the gate found a drift, so no laws were fitted"], "rows": rows}


def _fmt(v) -> str:
    if isinstance(v, tuple):
        m, s = v
        return f"{m:+.2e} +- {s:.1e}" if np.isfinite(s) else f"{m:+.2e}"
    return f"{v:+.2e}" if isinstance(v, float) else str(v)


def report(scenes: list[dict]) -> list[dict]:
    flat = []
    for sc in scenes:
        t0, t1, nw = sc["window"]
        print(f"\n### {sc['label']}: eps {sc['eps']:g}, {sc['depth_d']:.3g} d deep at the "
              f"centre; {'steady' if sc['steady'] else 'NOT STEADY'} over {t0:.3g}-{t1:.3g} s "
              f"({nw} windows); "
              + (f"Fr {sc['fr_fit']:.3g} (fitted law)" if np.isfinite(sc["fr_fit"]) else
                 "no fitted law") + f"; I {sc['I'][0]:.3g}-"
              f"{sc['I'][1]:.3g} in the cells\n")
        for law in sc["laws"]:
            print(f"- `{law}`")
        print("\n| source | centre_w / U | v_odd_bed / U | v_odd_surface / U | sense | "
              "max psi / (U H) | s_y/b_y | central | width / W |")
        print("|---|---|---|---|---|---|---|---|---|")
        for name, r in sc["rows"].items():
            if not isinstance(r, dict):
                print(f"| {name} | no steady state ({r}) | | | | | | | |")
                continue
            cells = [_fmt(r[k]) for k in ("centre_w", "v_odd_bed", "v_odd_surface")]
            print(f"| {name} | " + " | ".join(cells) + f" | {r['sense']} | {_fmt(r['psi_max'])}"
                  f" | {_fmt(r['ratio'])} | {_fmt(r['ratio_central'])} | {_fmt(r['width'])} |")
            flat.append({"scene": sc["label"], "source": name, **{
                k: (r[k][0] if isinstance(r[k], tuple) else r[k]) for k in r}})
    return flat


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="+", metavar="LABEL:CASE_DIR:OUT[:KEY=VALUE,...]")
    ap.add_argument("--csv", type=Path, help="also write the rows to this CSV")
    ap.add_argument("--terms", action="store_true", help="also the full model with each of "
                    "inertia, N1, N2 and the friction's rise switched off")
    args = ap.parse_args(argv)
    scenes = []
    for spec in args.scenes:
        label, case_dir, out, *rest = spec.split(":", 3)
        sets = [s for s in rest[0].split(",") if s] if rest else []
        scenes.append(scene_numbers(label, case_dir, Path(out), sets, args.terms))
    flat = report(scenes)
    if args.csv:
        with args.csv.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=sorted({k for r in flat for k in r}))
            w.writeheader()
            w.writerows(flat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
