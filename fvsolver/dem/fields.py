"""``dem.nc``: the coarse-grained DEM on the (sigma, xi) layout and in the scales of
``solution.nc``, per time window and averaged over them (docs/dem.md).

Two passes over the dumps (:class:`fvsolver.dem.coarse.Dumps` reads one file at a time):

1. per snapshot the equivalent depth h(y) (flow-grain volume per unit area over phi_bulk,
   phi_bulk the median phi of the flow's interior in the first five snapshots) and the
   whole-scene numbers (kinetic energy, flux, basal stress ratio); from the mean h the
   surface s = bed + h, the contact lines where h = d/2, the grid y_j = y_l + (j + 1/2)
   (y_r - y_l)/ny, z = bed + sigma (s - bed);
2. per snapshot phi, u, v, w, their gradients and the contact and kinetic stresses at the
   cells, summed per window.

Per window, from its mean fields: p = -tr(sigma)/3, I = gamma_dot d / sqrt(p / rho_p) with
gamma_dot = sqrt(2 D:D) (x-derivatives vanish on the periodic average), mu1 =
sqrt(sigma_xy^2 + sigma_xz^2) / p, N1 = (sigma_xx - sigma_zz)/p, N2 = (sigma_zz -
sigma_yy)/p ((4.9)-(4.10)). The fields written are the means over the windows (the derived
ones from the mean stresses and gradients), ``<name>_se`` the scatter of the window values
over sqrt(n_windows) (block averaging: docs/dem.md says when that holds), and each window's
fields on the time axis ``t``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_erosion

from fvsolver.dem import kernel, secondary, steady
from fvsolver.dem.coarse import equivalent_depth, flowing, scalars, snapshot_fields
from fvsolver.dem.scene import Scene
from fvsolver.errors import InputError
from fvsolver.io import netcdf
from fvsolver.io.variables import Variable, register

log = logging.getLogger("fvsolver")

COMPONENTS = ("xx", "yy", "zz", "xy", "xz", "yz")
#: long names of the fields dem.nc adds to those solution.nc has
NAMES = {
    "phi": "solid volume fraction",
    **{f"sigma_{k}": f"Cauchy stress {k} (tension positive) / (rho g H cos(theta))"
       for k in COMPONENTS},
    **{f"sigma_kinetic_{k}": f"kinetic part of the Cauchy stress {k} / (rho g H cos(theta))"
       for k in COMPONENTS},
    **{f"sigma_contact_{k}": f"contact part of the Cauchy stress {k} / (rho g H cos(theta))"
       for k in COMPONENTS},
    "mu1": "friction coefficient sqrt(sigma_xy^2 + sigma_xz^2) / p",
    "N1": "scaled first normal stress difference (sigma_xx - sigma_zz) / p",
    "N2": "scaled second normal stress difference (sigma_zz - sigma_yy) / p",
}
#: the fields with a standard error and a value per window
FIELDS = ("phi", "u", "v", "w", "p", *(f"sigma_{k}" for k in COMPONENTS), "inertial_number",
          "mu1", "N1", "N2")
#: the fields the laws are fitted to, recomputed with each window left out (jackknife)
JACKKNIFED = ("inertial_number", "mu1", "N1", "N2")
WINDOWED = ("phi", "u", "v", "w", "p", "inertial_number", "mu1", "N1", "N2")
#: the whole-scene numbers of the steadiness gate, per window
SCENE = {"kinetic_energy": "kinetic energy of the flowing grains per unit mass / U^2",
         "flux": "volume flux of the flowing grains / (phi_bulk U H W)",
         "basal_stress_ratio": "sum of s_xz over sum of s_zz of the base grains",
         "centre_depth": "flow depth at the deepest point of the bed / H",
         "wetted_width": "wetted width / W"}
PRIMARY = ("phi", "rho", "u", "v", "w", "u_y", "u_z", "v_y", "v_z", "w_y", "w_z",
           *(p + k for p in "skc" for k in COMPONENTS))


def _register_names() -> None:
    for name, long in NAMES.items():
        register(Variable(name, long, files="dem"))
    for name in FIELDS:
        register(Variable(name + "_se", f"standard error of {name} (block average over the "
                          "time windows)", "std of the window values / sqrt(n_windows)",
                          files="dem"))
    for name in WINDOWED:
        register(Variable(name + "_window", f"{name} in each time window", files="dem",
                          dims=("t", "sigma", "xi")))
    for name, long in (*SCENE.items(), *secondary.NAMES.items()):
        register(Variable(name, long, files="dem", dims=("t",)))
    register(Variable("t", "time t / (H/U) at the window's centre", files="dem", dims=("t",),
                      comment="from the first snapshot coarse-grained; H/U in seconds is "
                              "the attribute time_scale_s"))
    register(Variable("t_bounds", "first and last snapshot of the window, t / (H/U)",
                      files="dem", dims=("t", "nv")))
    register(Variable("n_snapshots_window", "snapshots in the window", files="dem",
                      dims=("t",)))
    register(Variable("surface_ratio_fit_window", "s_y / b_y fitted to the window's mean "
                      "surface", files="dem", dims=("t",)))


def bed(scene: Scene, y):
    """The bed height z (metres, 0 at its lowest point) at y (metres)."""
    ch = scene.asymptotic.channel
    return (np.asarray(ch.b(np.asarray(y) / scene.W)) - ch.b_bottom) * scene.H


def phi_bulk(snaps, scene: Scene, width: float) -> float:
    """The median phi of the flow's interior: where phi exceeds half its maximum, less a
    band two kernel widths wide along the boundaries of that region."""
    c = snaps[0].columns
    flow = flowing(c)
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


def _first_pass(source, scene: Scene, w: float):
    """phi_bulk, the fine y grid, every snapshot's time, volume per area and scalars."""
    first, times, vpa, rows, steps = [], [], [], [], []
    yfine = None
    for snap in source:
        if yfine is None:
            c = snap.columns
            yfine = np.arange(c["y"].min(), c["y"].max() + 0.25 * w, 0.25 * w)
        if len(first) < 5:
            first.append(snap)
        steps.append(snap.step)
        times.append(snap.step * scene.dt)
        vpa.append(equivalent_depth(snap, yfine, w, 1.0))
        rows.append(scalars(snap, scene.rho_p))
    if not steps:
        raise InputError("no snapshot in the dumps given", key="--coarse-grain")
    pb = phi_bulk(first, scene, w)
    return pb, yfine, np.array(steps), np.array(times), np.array(vpa) / pb, rows


def _derive(m: dict, scene: Scene) -> dict:
    """p, I, mu1, N1, N2 and the sigma_* names from (window-) mean primary fields (SI)."""
    out = {"phi": m["phi"], "u": m["u"], "v": m["v"], "w": m["w"]}
    for k in COMPONENTS:
        out["sigma_" + k] = m["s" + k]
        out["sigma_kinetic_" + k] = m["k" + k]
        out["sigma_contact_" + k] = m["c" + k]
    p = -(m["sxx"] + m["syy"] + m["szz"]) / 3
    out["p"] = p
    d_xy, d_xz = 0.5 * m["u_y"], 0.5 * m["u_z"]
    d_yy, d_zz, d_yz = m["v_y"], m["w_z"], 0.5 * (m["v_z"] + m["w_y"])
    gdot = np.sqrt(2 * (2 * d_xy**2 + 2 * d_xz**2 + d_yy**2 + d_zz**2 + 2 * d_yz**2))
    with np.errstate(invalid="ignore", divide="ignore"):
        pos = np.where(p > 0, p, np.nan)
        out["inertial_number"] = gdot * scene.d / np.sqrt(pos / scene.rho_p)
        out["mu1"] = np.hypot(m["sxy"], m["sxz"]) / pos
        out["N1"] = (m["sxx"] - m["szz"]) / pos
        out["N2"] = (m["szz"] - m["syy"]) / pos
    return out


def _dimensionless(f: dict, scene: Scene) -> dict:
    out = {}
    for name, arr in f.items():
        base = name[:-3] if name.endswith("_se") else name
        base = base[:-7] if base.endswith("_window") else base
        if base in ("u", "v", "w"):
            arr = arr / scene.U
        elif base == "p" or base.startswith("sigma_"):
            arr = arr / scene.P
        out[name] = np.where(np.isfinite(arr), arr, 0.0)
    return out


def _choose_window(window, times: np.ndarray, rows: list[dict]):
    """(window length or None, autocorrelation times) from the option and the series."""
    interval = float(np.median(np.diff(times))) if times.size > 1 else 0.0
    tau = {name: steady.autocorrelation_time([r.get(name, np.nan) for r in rows], interval)
           for name in ("kinetic_energy", "flux")}
    tau_max = max((v for v in tau.values() if np.isfinite(v)), default=np.nan)
    if window is None:
        window = max(4 * tau_max, 4 * interval) if np.isfinite(tau_max) else None
    elif window == 0:
        window = None
    if window is not None and np.isfinite(tau_max) and window < 2 * tau_max \
            and times.size >= 16:  # (fewer snapshots estimate tau too poorly)
        log.warning(f"warning: windows of {window:.3g} s are shorter than two "
                    f"autocorrelation times ({tau_max:.3g} s): their errors are too small")
    return window, tau


def _window_means(source, idx, nw: int, pts, w: float, scene: Scene):
    """The mean primary fields of each window (second pass over the dumps), the number of
    snapshots of each, and whether the dumps carried the per-atom stress."""
    sums = [{k: np.zeros(pts.shape[0]) for k in PRIMARY} for _ in range(nw)]
    counts = np.zeros(nw, int)
    has_stress = True
    for k, snap in enumerate(source):
        if idx[k] < 0:
            continue
        f = snapshot_fields(snap, pts, w, scene.rho_p)
        has_stress &= bool(f["has_stress"])
        for name in PRIMARY:
            sums[idx[k]][name] += f[name]
        counts[idx[k]] += 1
    return [{k: v / counts[j] for k, v in sums[j].items()} for j in range(nw)], counts, \
        has_stress


def _fields(means: list[dict], scene: Scene, shape) -> dict:
    """dem.nc's fields from the window means: the mean (derived from the mean primaries),
    ``_se`` from the windows' scatter, ``_window`` per window; dimensionless."""
    nw = len(means)
    per = [_derive(m, scene) for m in means]
    total = _derive({k: np.mean([m[k] for m in means], axis=0) for k in PRIMARY}, scene)
    fields = {k: v.reshape(shape) for k, v in total.items()}
    for name in FIELDS:
        stack = np.array([p[name] for p in per]).reshape(nw, *shape)
        if nw > 1:
            fields[name + "_se"] = np.nanstd(stack, axis=0, ddof=1) / np.sqrt(nw)
        if name in WINDOWED:
            fields[name + "_window"] = stack
    return _dimensionless(fields, scene)


def _replicates(means: list[dict], scene: Scene, shape):
    """The leave-one-window-out fields the laws are fitted to (jackknife), or None."""
    nw = len(means)
    if nw < steady.MIN_WINDOWS:
        return None
    stacked = {k: np.array([m[k] for m in means]) for k in PRIMARY}
    out = []
    for j in range(nw):
        rest = {k: (v.sum(axis=0) - v[j]) / (nw - 1) for k, v in stacked.items()}
        d = _derive(rest, scene)
        out.append({k: d[k].reshape(shape) for k in JACKKNIFED})
    return out


def coarse_grain(source, scene: Scene, ny: int, nsigma: int, width: float | None = None,
                 window: float | None = None) -> tuple[dict, dict]:
    """(arrays, attributes) of dem.nc from the snapshots of ``source`` (re-iterable: a list,
    or :class:`~fvsolver.dem.coarse.Dumps`); ``width`` (m) defaults to one mean grain
    diameter, ``window`` (s) to four autocorrelation times of the kinetic energy and the
    flux (at least four snapshot intervals; 0: one window of every snapshot)."""
    w = scene.d if width is None else width
    pb, yfine, steps, times, hs, rows = _first_pass(source, scene, w)
    window, tau = _choose_window(window, times, rows)
    h = hs.mean(axis=0)
    yl, yr = contact_lines(yfine, h, 0.5 * scene.d)
    y = yl + (np.arange(ny) + 0.5) * (yr - yl) / ny
    sigma = (np.arange(nsigma) + 0.5) / nsigma
    b = bed(scene, y)
    s = b + np.interp(y, yfine, h)
    z = b[None, :] + sigma[:, None] * (s - b)[None, :]
    pts = np.column_stack([np.broadcast_to(y, z.shape).ravel(), z.ravel()])
    idx, nw = steady.window_index(times, window)
    means, counts, has_stress = _window_means(source, idx, nw, pts, w, scene)
    fields = _fields(means, scene, (nsigma, ny))
    scene_rows = _scene_table(scene, idx, nw, rows, hs, yfine, pb)
    t_scale = scene.H / scene.U
    t_rel = times - times[0]
    centres = np.array([t_rel[idx == j].mean() for j in range(nw)])
    bounds = np.array([[t_rel[idx == j].min(), t_rel[idx == j].max()] for j in range(nw)])
    verdict = steady.gate(centres, scene_rows)
    flows = secondary.per_window(fields, (np.arange(ny) + 0.5) / ny, sigma)
    # s_y / b_y fitted to each window's mean surface: its error, as the fields'
    ratios = np.array([np.polyfit(b, b + np.interp(y, yfine, hs[idx == j].mean(axis=0)), 1)[0]
                       for j in range(nw)])
    flow_stats = secondary.summary(flows)
    ch = scene.asymptotic.channel
    attrs = {
        "kernel": kernel.NAME, "kernel_width_m": w, "kernel_width_d": w / scene.d,
        "kernel_cutoff_d": kernel.cutoff(w) / scene.d,
        "n_snapshots": int(counts.sum()), "n_windows": nw,
        "window_s": window if window is not None else float(times[-1] - times[0]),
        "first_step": int(steps[0]), "last_step": int(steps[-1]),
        "t_first_s": float(times[0]), "t_last_s": float(times[-1]), "time_scale_s": t_scale,
        "phi_bulk": pb, "y_left": yl / scene.W, "y_right": yr / scene.W,
        "width": (yr - yl) / scene.W,
        "surface_definition": "s = bed + h, h = flow-grain volume per unit area / phi_bulk",
        "contact_line_definition": "h = d/2",
        "stress": ("per-atom virial (LAMMPS compute stress/atom NULL virial) plus the kinetic "
                   "stress of the fluctuations about the locally linear mean velocity"
                   if has_stress else
                   "kinetic stress only: the dumps have no c_s[1..6] columns"),
        "standard_errors": ("<name>_se: block average over the time windows" if nw > 1 else
                            "none: one time window"),
        "steady": int(verdict.steady), "steadiness": verdict.reason,
        "steadiness_drifts": verdict.summary() or "none",
        "steadiness_gate_sigma": steady.GATE_SIGMA,
        **{f"{k}_mean": v[0] for k, v in flow_stats.items()},
        **{f"{k}_se": v[1] if np.isfinite(v[1]) else -1.0 for k, v in flow_stats.items()},
        "secondary_sense": secondary.sense(flow_stats),
        **{f"autocorrelation_time_s_{k}": v for k, v in tau.items()},
        "H_m": scene.H, "W_m": scene.W, "U_m_s": scene.U, "P_Pa": scene.P,
        "grain_diameter_m": scene.d, "particle_density_kg_m3": scene.rho_p,
        "surface_ratio_fit": float(np.polyfit(b, s, 1)[0]),
        "surface_ratio_fit_se": float(np.std(ratios, ddof=1) / np.sqrt(nw)) if nw > 1
        else -1.0,
    }
    grid = {"y": y / scene.W, "sigma": sigma, "b": b / scene.H + ch.b_bottom,
            "s": s / scene.H + ch.b_bottom, "z_m": z}
    windows = {"t": centres / t_scale, "t_bounds": bounds / t_scale,
               "n_snapshots_window": counts.astype(float), **scene_rows, **flows,
               "surface_ratio_fit_window": ratios}
    return {"grid": grid, "fields": fields, "windows": windows, "gate": verdict,
            "tau": tau, "replicates": _replicates(means, scene, (nsigma, ny))}, attrs


def _scene_table(scene: Scene, idx, nw: int, rows: list[dict], hs, yfine, pb) -> dict:
    """The gate's quantities per window, dimensionless."""
    out = {}
    centre = int(np.argmin(np.abs(yfine)))
    per = {"kinetic_energy": np.array([r["kinetic_energy"] for r in rows]) / scene.U**2,
           "flux": np.array([r["flux"] for r in rows]) / (pb * scene.U * scene.H * scene.W),
           "centre_depth": hs[:, centre] / scene.H}
    if all("basal_ratio" in r for r in rows):
        per["basal_stress_ratio"] = np.array([r["basal_ratio"] for r in rows])
    width = []
    for hk in hs:
        try:
            yl, yr = contact_lines(yfine, hk, 0.5 * scene.d)
            width.append((yr - yl) / scene.W)
        except InputError:
            width.append(np.nan)
    per["wetted_width"] = np.array(width)
    for name, vals in per.items():
        out[name] = np.array([np.nanmean(vals[idx == j]) for j in range(nw)])
    return out


def write_dem_nc(path: Path, result: dict, attrs: dict) -> Path:
    _register_names()
    g = result["grid"]
    windowed = {k: v for k, v in result["fields"].items() if k.endswith("_window")}
    cells = {k: v for k, v in result["fields"].items() if not k.endswith("_window")}
    win = result["windows"]

    def extra(ds):
        ds.createDimension("t", win["t"].size)
        ds.createDimension("nv", 2)
        v = netcdf.define(ds, netcdf.describe("t"))
        v.cartesian_axis = "T"
        v.bounds = "t_bounds"
        v[:] = win["t"]
        # CF 7.1: a bounds variable carries no units or names of its own (t's apply)
        ds.createVariable("t_bounds", "f8", ("t", "nv"))[:] = win["t_bounds"]
        for name in ("n_snapshots_window", *SCENE, *secondary.NAMES,
                     "surface_ratio_fit_window"):
            if name in win:
                netcdf.define(ds, netcdf.describe(name))[:] = win[name]
        for name, arr in windowed.items():
            v = netcdf.define(ds, netcdf.describe(name), zlib=True, complevel=4)
            v.coordinates = "z y"
            v[:] = arr

    return netcdf.write_fields(path, g["y"], g["sigma"], g["b"], g["s"], cells, dict(attrs),
                               extra=extra)


def valid_cells(result: dict, scene: Scene, width: float):
    """Cells whose kernel lies wholly inside the flow (at least one cut-off from the bed
    and the surface) with p > 0: a boolean (sigma, xi) array (for the law fit)."""
    g = result["grid"]
    depth = (g["s"] - g["b"]) * scene.H
    z = g["sigma"][:, None] * depth[None, :]
    c = kernel.cutoff(width)
    far = (z >= c) & (depth[None, :] - z >= c)
    return far & (result["fields"]["p"] > 0) & np.isfinite(result["fields"]["mu1"])


def cell_positions(result: dict, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """(y, z) in metres of every cell, (sigma, xi) arrays."""
    g = result["grid"]
    z = g["z_m"]
    return np.broadcast_to(g["y"] * scene.W, z.shape), z


__all__ = ["coarse_grain", "write_dem_nc", "valid_cells", "cell_positions", "bed"]
