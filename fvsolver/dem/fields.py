"""``dem.nc``: the coarse-grained DEM on the (sigma, xi) layout and in the scales of
``solution.nc`` (docs/dem.md).

Per snapshot: the equivalent depth h(y) (flow-grain volume per unit area over phi_bulk,
phi_bulk the median phi where phi exceeds half its maximum), the surface s = bed + h, the
contact lines where h = d/2, the grid y_j = y_l + (j + 1/2)(y_r - y_l)/ny,
z = bed + sigma (s - bed), and there phi, u, v, w, the stress, p = -tr(sigma)/3,
I = gamma_dot d / sqrt(p / rho_p) with gamma_dot = sqrt(2 D:D) (D from the exact gradients
of the coarse-grained velocity; x-derivatives vanish on the periodic average),
mu1 = sqrt(sigma_xy^2 + sigma_xz^2) / p, N1 = (sigma_xx - sigma_zz)/p,
N2 = (sigma_zz - sigma_yy)/p ((4.9)-(4.10)). Each field written is the mean over the
snapshots (of one shared grid: the mean surface and contact lines), with ``<name>_se`` its
standard error std / sqrt(n) over them (snapshots taken as independent).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_erosion

from fvsolver.dem.coarse import Snapshot, equivalent_depth, snapshot_fields
from fvsolver.dem.scene import Scene
from fvsolver.errors import InputError
from fvsolver.io import netcdf
from fvsolver.io.variables import Variable, register

log = logging.getLogger("fvsolver")

#: long names of the fields dem.nc adds to those solution.nc has
NAMES = {
    "phi": "solid volume fraction",
    "sigma_xx": "Cauchy stress xx (tension positive), in units of rho g H cos(theta)",
    "sigma_yy": "Cauchy stress yy (tension positive), in units of rho g H cos(theta)",
    "sigma_zz": "Cauchy stress zz (tension positive), in units of rho g H cos(theta)",
    "sigma_xy": "Cauchy stress xy, in units of rho g H cos(theta)",
    "sigma_xz": "Cauchy stress xz, in units of rho g H cos(theta)",
    "sigma_yz": "Cauchy stress yz, in units of rho g H cos(theta)",
    "mu1": "friction coefficient sqrt(sigma_xy^2 + sigma_xz^2) / p",
    "N1": "scaled first normal stress difference (sigma_xx - sigma_zz) / p",
    "N2": "scaled second normal stress difference (sigma_zz - sigma_yy) / p",
}
FIELDS = ("phi", "u", "v", "w", "p", "sigma_xx", "sigma_yy", "sigma_zz", "sigma_xy",
          "sigma_xz", "sigma_yz", "inertial_number", "mu1", "N1", "N2")


def _register_names() -> None:
    for name, long in NAMES.items():
        register(Variable(name, long, files="dem"))
    for name in FIELDS:
        register(Variable(name + "_se", f"standard error of {name} over the snapshots",
                          "std / sqrt(n_snapshots), the snapshots taken as independent",
                          files="dem"))


def bed(scene: Scene, y):
    """The bed height z (metres, 0 at its lowest point) at y (metres)."""
    ch = scene.asymptotic.channel
    return (np.asarray(ch.b(np.asarray(y) / scene.W)) - ch.b_bottom) * scene.H


def phi_bulk(snaps: list[Snapshot], scene: Scene, width: float) -> float:
    """The median phi of the flow's interior: where phi exceeds half its maximum, less a
    band two kernel widths wide along the boundaries of that region."""
    c = snaps[0].columns
    flow = c["type"] == 1 if "type" in c else np.ones(c["x"].size, bool)
    ys = np.arange(c["y"][flow].min(), c["y"][flow].max(), width)
    zs = np.arange(c["z"][flow].min(), c["z"][flow].max(), width)
    yy, zz = np.meshgrid(ys, zs)
    pts = np.column_stack([yy.ravel(), zz.ravel()])
    phi = np.mean([snapshot_fields(s, pts, width, scene.rho_p)["phi"] for s in snaps[:5]],
                  axis=0)
    mask = (phi > 0.5 * phi.max()).reshape(yy.shape)
    inner = binary_erosion(mask, iterations=2)  # two widths inside: off the boundaries
    inner = inner if inner.any() else mask
    return float(np.median(phi.reshape(yy.shape)[inner]))


def contact_lines(y: np.ndarray, h: np.ndarray, level: float) -> tuple[float, float]:
    """The first crossings of h = ``level`` outward from the deepest point (linear)."""
    k = int(np.argmax(h))
    if h[k] <= level:
        raise InputError(f"the flow is nowhere deeper than {level:.3g} m: no flow in the "
                         "dumps", key="--coarse-grain")

    def cross(step):
        j = k
        while 0 <= j + step < y.size and h[j + step] > level:
            j += step
        if not 0 <= j + step < y.size:
            return float(y[j])
        t = (h[j] - level) / (h[j] - h[j + step])
        return float(y[j] + t * (y[j + step] - y[j]))

    return cross(-1), cross(+1)


def coarse_grain(snaps: list[Snapshot], scene: Scene, ny: int, nsigma: int,
                 width: float | None = None) -> tuple[dict, dict]:
    """(arrays, attributes) of dem.nc; ``width`` defaults to one mean grain diameter."""
    w = scene.d if width is None else width
    pb = phi_bulk(snaps, scene, w)
    c = snaps[0].columns
    yfine = np.arange(c["y"].min(), c["y"].max() + 0.25 * w, 0.25 * w)
    h = np.mean([equivalent_depth(s, yfine, w, pb) for s in snaps], axis=0)
    yl, yr = contact_lines(yfine, h, 0.5 * scene.d)
    y = yl + (np.arange(ny) + 0.5) * (yr - yl) / ny
    sigma = (np.arange(nsigma) + 0.5) / nsigma
    b = bed(scene, y)
    s = b + np.interp(y, yfine, h)
    z = b[None, :] + sigma[:, None] * (s - b)[None, :]
    pts = np.column_stack([np.broadcast_to(y, z.shape).ravel(), z.ravel()])
    per = [_derived(snapshot_fields(snap, pts, w, scene.rho_p), scene) for snap in snaps]
    has_stress = bool(per[0].pop("has_stress"))
    for p in per[1:]:
        p.pop("has_stress")
    n = len(per)
    fields = {}
    for name in FIELDS:
        stack = np.array([p[name] for p in per]).reshape(n, nsigma, ny)
        finite = np.isfinite(stack)
        count = finite.sum(axis=0)
        safe = np.where(finite, stack, 0.0)
        mean = safe.sum(axis=0) / np.maximum(count, 1)
        fields[name] = np.where(count > 0, mean, 0.0)
        if n > 1:
            var = ((safe - mean) ** 2 * finite).sum(axis=0) / np.maximum(count - 1, 1)
            fields[name + "_se"] = np.sqrt(var / np.maximum(count, 1))
    scale = {"u": scene.U, "v": scene.U, "w": scene.U, "p": scene.P}
    for name in list(fields):
        base = name[:-3] if name.endswith("_se") else name
        if base in scale:
            fields[name] = fields[name] / scale[base]
        elif base.startswith("sigma_"):
            fields[name] = fields[name] / scene.P
    ch = scene.asymptotic.channel
    attrs = {
        "kernel": ("Gaussian (Goldhirsch-type coarse-graining), averaged over the periodic "
                   "length, truncated at 3 widths and normalised on that disc"),
        "kernel_width_m": w, "kernel_width_d": w / scene.d, "n_snapshots": n,
        "first_step": snaps[0].step, "last_step": snaps[-1].step,
        "phi_bulk": pb, "y_left": yl / scene.W, "y_right": yr / scene.W,
        "width": (yr - yl) / scene.W,
        "surface_definition": "s = bed + h, h = flow-grain volume per unit area / phi_bulk",
        "contact_line_definition": "h = d/2",
        "stress": ("per-atom virial (LAMMPS compute stress/atom NULL virial) plus the kinetic "
                   "stress of the velocity fluctuations" if has_stress else
                   "kinetic stress only: the dumps have no c_s[1..6] columns"),
        "standard_errors": "<name>_se" if n > 1 else "none: one snapshot",
        "H_m": scene.H, "W_m": scene.W, "U_m_s": scene.U, "P_Pa": scene.P,
        "grain_diameter_m": scene.d, "particle_density_kg_m3": scene.rho_p,
        "surface_ratio_fit": float(np.polyfit(b, s, 1)[0]),
    }
    grid = {"y": y / scene.W, "sigma": sigma, "b": b / scene.H + ch.b_bottom,
            "s": s / scene.H + ch.b_bottom}
    return {"grid": grid, "fields": fields}, attrs


def _derived(f: dict, scene: Scene) -> dict:
    """p, I, mu1, N1, N2 and the sigma_* names of one snapshot's fields (SI)."""
    out = {"phi": f["phi"], "u": f["u"], "v": f["v"], "w": f["w"],
           "has_stress": f["has_stress"]}
    for k in ("xx", "yy", "zz", "xy", "xz", "yz"):
        out["sigma_" + k] = f["s" + k]
    p = -(f["sxx"] + f["syy"] + f["szz"]) / 3
    out["p"] = p
    d_xy, d_xz = 0.5 * f["u_y"], 0.5 * f["u_z"]
    d_yy, d_zz, d_yz = f["v_y"], f["w_z"], 0.5 * (f["v_z"] + f["w_y"])
    gdot = np.sqrt(2 * (2 * d_xy**2 + 2 * d_xz**2 + d_yy**2 + d_zz**2 + 2 * d_yz**2))
    with np.errstate(invalid="ignore", divide="ignore"):
        pos = np.where(p > 0, p, np.nan)
        out["inertial_number"] = gdot * scene.d / np.sqrt(pos / scene.rho_p)
        out["mu1"] = np.hypot(f["sxy"], f["sxz"]) / pos
        out["N1"] = (f["sxx"] - f["szz"]) / pos
        out["N2"] = (f["szz"] - f["syy"]) / pos
    return out


def write_dem_nc(path: Path, result: dict, attrs: dict) -> Path:
    _register_names()
    g = result["grid"]
    attrs = dict(attrs)
    return netcdf.write_fields(path, g["y"], g["sigma"], g["b"], g["s"], result["fields"],
                               attrs)


def valid_cells(result: dict, scene: Scene, width: float, min_depth: float = 3.0):
    """Cells at least ``min_depth`` kernel widths from the bed and the surface and where
    p > 0 (for the law fit): a boolean (sigma, xi) array."""
    g = result["grid"]
    depth = (g["s"] - g["b"]) * scene.H
    z = g["sigma"][:, None] * depth[None, :]
    far = (z >= min_depth * width) & (depth[None, :] - z >= min_depth * width)
    return far & (result["fields"]["p"] > 0) & np.isfinite(result["fields"]["mu1"])


__all__ = ["coarse_grain", "write_dem_nc", "valid_cells", "bed"]
