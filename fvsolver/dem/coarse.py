"""Coarse-graining of LAMMPS text dumps into continuum fields (docs/dem.md; the equations
in docs/numerics.md section 15).

Each snapshot is averaged over the periodic length Lx and smoothed in (y, z) with Lucy's
kernel W (:mod:`fvsolver.dem.kernel`: C^2, compact, so gradients are exact derivatives of
smooth fields):

    phi = sum_i V_i W_i,   rho = sum_i m_i W_i,   rho u = sum_i m_i v_i W_i,
    sigma^c = sum_i s_i W_i,
    sigma^k = - sum_i m_i v'_i v'_i W_i,   v'_i = v_i - u(r) - (r_i - r) . grad u(r),

with s_i LAMMPS's per-atom virial stress (compute stress/atom NULL virial; pressure *
volume, tension positive: each contact's stress shared by its two grains, placed at their
centres, good for w >= d) and the kinetic stress from the fluctuations about the *locally
linear* mean field: fluctuations about u(r) alone count the mean shear across the kernel as
stress (-0.95 phi rho_p (w u_z)^2 on sigma_xx with a Gaussian, which biased N1 by
-0.52 (w/d)^2 I^2). Flowing grains (type 1) give phi, rho, u and sigma^k; every grain gives
the contact stress (the base grains carry their half of the base contacts).

Dumps are read one file at a time (:class:`Dumps`), so memory does not grow with their
number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fvsolver.dem import kernel
from fvsolver.errors import InputError

REQUIRED_COLUMNS = ("id", "radius", "x", "y", "z", "vx", "vy", "vz")
STRESS_COLUMNS = tuple(f"c_s[{k}]" for k in range(1, 7))  # xx yy zz xy xz yz


@dataclass
class Snapshot:
    step: int
    lx: float
    columns: dict[str, np.ndarray]


class Dumps:
    """The snapshots of LAMMPS text dumps (``dump custom``, one or more snapshots a file),
    ordered by step, read one file at a time each time they are iterated: what the
    coarse-graining keeps is per-window sums, never the grains of every snapshot."""

    def __init__(self, paths, t_from: float | None = None, dt: float | None = None):
        self.paths = [Path(p) for p in paths]
        for path in self.paths:
            if not path.is_file():
                raise InputError("no such dump file", file=str(path))
        if t_from is not None:  # by the step in the name (dump.<step>.txt), before reading
            self.paths = [p for p in self.paths
                          if _step_of_name(p)[0] < 0 or _step_of_name(p)[0] * dt >= t_from]
        if not self.paths:
            raise InputError("no dump given" + (f" from t = {t_from:g} s" if t_from else ""),
                             key="--coarse-grain")
        self.paths.sort(key=_step_of_name)

    def __iter__(self):
        last = None
        for path in self.paths:
            for snap in _parse(_read(path), path):
                if last is not None and snap.step <= last:
                    raise InputError(f"snapshot of step {snap.step} after step {last}: give "
                                     "the dumps of one run, each step once", file=str(path))
                last = snap.step
                yield snap


def _step_of_name(path: Path):
    """dump.<step>.txt sort by step; other names by name."""
    parts = path.name.split(".")
    nums = [int(p) for p in parts if p.isdigit()]
    return (nums[-1] if nums else -1, path.name)


def _read(path: Path) -> str:
    try:
        return path.read_text()
    except OSError as exc:
        raise InputError(f"cannot read the dump ({exc.strerror})", file=str(path)) from None


def read_dumps(paths) -> list[Snapshot]:
    """Every snapshot of the dumps ``paths`` in memory, ordered by step (small sets: tests,
    the synthetic checks)."""
    snaps = sorted((s for p in paths for s in _parse(_read(Path(p)), Path(p))),
                   key=lambda s: s.step)
    if not snaps:
        raise InputError("no snapshot in the dumps given", key="--coarse-grain")
    return snaps


def _parse(text: str, path: Path) -> list[Snapshot]:
    lines = text.splitlines()
    out, k = [], 0
    try:
        while k < len(lines):
            if not lines[k].startswith("ITEM: TIMESTEP"):
                k += 1
                continue
            step = int(lines[k + 1])
            n = int(lines[k + 3])
            bounds = lines[k + 5].split()
            names = lines[k + 8].split()[2:]
            if lines[k + 8].split()[:2] != ["ITEM:", "ATOMS"]:
                raise ValueError("no ITEM: ATOMS line")
            rows = np.loadtxt(lines[k + 9: k + 9 + n], ndmin=2)
            if rows.shape != (n, len(names)):
                raise ValueError(f"{rows.shape[0]} rows of {rows.shape[1]} values, expected "
                                 f"{n} of {len(names)}")
            out.append(Snapshot(step, float(bounds[1]) - float(bounds[0]),
                                {nm: rows[:, j] for j, nm in enumerate(names)}))
            k += 9 + n
    except (IndexError, ValueError) as exc:
        raise InputError(f"not a LAMMPS text dump (dump custom) near line {k + 1}: {exc}",
                         file=str(path)) from None
    for s in out:
        missing = [c for c in REQUIRED_COLUMNS if c not in s.columns]
        if missing:
            raise InputError(f"the dump lacks the columns {', '.join(missing)}; needed: "
                             f"{' '.join(REQUIRED_COLUMNS)} (and {' '.join(STRESS_COLUMNS)} "
                             "for the stress)", file=str(path))
    return out


def flowing(columns: dict) -> np.ndarray:
    """The flowing grains (type 1) of a snapshot's columns; every grain without a type."""
    c = columns
    return c["type"] == 1 if "type" in c else np.ones(c["x"].size, bool)


def snapshot_fields(snap: Snapshot, points: np.ndarray, width: float, rho_p: float) -> dict:
    """phi, rho, u, v, w, their y- and z-gradients (``u_y``, ``u_z``, ...: the exact
    derivatives of the coarse-grained fields), the contact stress (``cxx`` ... ``cyz``), the
    kinetic stress (``kxx`` ... ``kyz``) and their sum (``sxx`` ... ``syz``), in Pa, tension
    positive, at ``points`` (y, z), for one snapshot."""
    c = snap.columns
    flow = flowing(c)
    centres = np.column_stack([c["y"], c["z"]])
    n = points.shape[0]
    row, col, wgt, gy_all, gz_all = kernel.weights(points, centres, width, snap.lx)
    volume = 4.0 / 3.0 * math.pi * c["radius"] ** 3
    mass = rho_p * volume
    f = flow[col]
    rf, cf, wf, gy, gz = row[f], col[f], wgt[f], gy_all[f], gz_all[f]
    mw = mass[cf] * wf
    phi = np.bincount(rf, volume[cf] * wf, n)
    rho = np.bincount(rf, mw, n)
    rho_y, rho_z = np.bincount(rf, mass[cf] * gy, n), np.bincount(rf, mass[cf] * gz, n)
    vel = np.column_stack([c["vx"], c["vy"], c["vz"]])
    out = {"phi": phi, "rho": rho}
    safe = np.where(rho > 0, rho, np.inf)
    dy = centres[cf, 0] - points[rf, 0]
    dz = centres[cf, 1] - points[rf, 1]
    fluct = []
    for a, name in enumerate("uvw"):
        m = np.bincount(rf, mw * vel[cf, a], n)
        ua = m / safe
        ua_y = (np.bincount(rf, mass[cf] * vel[cf, a] * gy, n) - ua * rho_y) / safe
        ua_z = (np.bincount(rf, mass[cf] * vel[cf, a] * gz, n) - ua * rho_z) / safe
        out[name], out[name + "_y"], out[name + "_z"] = ua, ua_y, ua_z
        # about the locally linear mean field
        fluct.append(vel[cf, a] - ua[rf] - dy * ua_y[rf] - dz * ua_z[rf])
    pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    have_stress = all(s in c for s in STRESS_COLUMNS)
    for k, (a, b) in enumerate(pairs):
        key = "xyz"[a] + "xyz"[b]
        kinetic = -np.bincount(rf, mw * fluct[a] * fluct[b], n)
        contact = (np.bincount(row, c[STRESS_COLUMNS[k]][col] * wgt, n) if have_stress
                   else np.zeros(n))
        out["k" + key], out["c" + key] = kinetic, contact
        out["s" + key] = contact + kinetic
    out["has_stress"] = have_stress
    return out


def equivalent_depth(snap: Snapshot, y: np.ndarray, width: float, phi_bulk: float):
    """h(y) = (flow-grain volume per unit area of the column at y) / phi_bulk, smoothed in
    y with the 1-D Lucy kernel of the same width (metres)."""
    c = snap.columns
    flow = flowing(c)
    vol = 4.0 / 3.0 * math.pi * c["radius"][flow] ** 3
    row, col, wgt = kernel.weights_1d(np.asarray(y, float), c["y"][flow], width, snap.lx)
    return np.bincount(row, vol[col] * wgt, np.size(y)) / phi_bulk


def scalars(snap: Snapshot, rho_p: float) -> dict[str, float]:
    """Whole-scene numbers of one snapshot (SI): the flowing grains' kinetic energy per
    unit mass, their volume flux sum V_i vx_i / Lx (m^3/s), and the base grains' stress
    ratio sum s_xz / sum s_zz (the basal friction the flow exerts, where the dumps have the
    stress)."""
    c = snap.columns
    flow = flowing(c)
    vol = 4.0 / 3.0 * math.pi * c["radius"][flow] ** 3
    v2 = c["vx"][flow] ** 2 + c["vy"][flow] ** 2 + c["vz"][flow] ** 2
    out = {"kinetic_energy": float(0.5 * np.sum(vol * v2) / np.sum(vol)),
           "flux": float(np.sum(vol * c["vx"][flow]) / snap.lx)}
    base = ~flow
    if base.any() and all(s in c for s in STRESS_COLUMNS):
        szz = float(np.sum(c["c_s[3]"][base]))
        out["basal_ratio"] = float(np.sum(c["c_s[5]"][base])) / szz if szz != 0 else 0.0
    return out
