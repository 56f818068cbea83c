"""Outputs of ``fvsolver infer``: JSON records, the table, figures 9 and 10 (atomic writes)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from fvsolver.inference.estimate import Estimate, pointwise_gradients
from fvsolver.inference.profiles import Profile
from fvsolver.io.atomic import atomic_write


# ---- writing ------------------------------------------------------------------------------
def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def write_json(path: Path, record: dict) -> Path:
    text = json.dumps(_clean(record), indent=2) + "\n"
    return atomic_write(path, lambda fh: fh.write(text))


TABLE_COLUMNS = ("file", "theta_deg", "flux_kg_s", "inertial_number", "inertial_number_std",
                 "mu1", "mu1_std", "N2", "N2_std", "surface_ratio", "surface_ratio_std",
                 "r_parabola", "r_parabola_std", "C", "C_choice", "n_points_used",
                 "max_depth_m", "width_m", "uncertainty_method", "warnings")


def table_rows(records: list[dict]) -> tuple[list[str], list[dict]]:
    truth_keys = sorted({k for r in records for k, v in r["metadata"].items()
                         if k.startswith("true_") and isinstance(v, float)})
    full = ["N2_full_model", "N2_full_model_std"] if any("full_model" in r for r in records) \
        else []
    cols = [*TABLE_COLUMNS, *full, *truth_keys]
    rows = []
    for r in records:
        row = {"file": Path(r["file"]).name, "theta_deg": r["inputs"]["theta_deg"],
               "flux_kg_s": r["inputs"]["flux_kg_s"],
               "r_parabola": r["parabola_fit"]["r"], "r_parabola_std": r["parabola_fit"]["r_std"],
               "max_depth_m": r["wetted_region"]["max_depth_m"],
               "width_m": r["wetted_region"]["width_m"],
               "uncertainty_method": r["uncertainty"]["method"],
               "warnings": "; ".join(r.get("warnings") or [])}
        for k in (*TABLE_COLUMNS, *full):
            row.setdefault(k, r.get(k))
        for k in truth_keys:
            row[k] = r["metadata"].get(k)
        rows.append(row)
    return cols, rows


def write_table(path: Path, records: list[dict]) -> Path:
    cols, rows = table_rows(records)

    def fmt(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return repr(v) if math.isfinite(v) else ""
        return str(v)

    def writer(fh):
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        for row in rows:
            w.writerow([fmt(row.get(c)) for c in cols])

    return atomic_write(path, writer)


def _savefig(fig, path: Path) -> Path:
    return atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=130), binary=True)


def figure_profile(path: Path, profile: Profile, est: Estimate, rec: dict) -> Path:
    """Paper figure 9: (a) profiles with the fits, (b) gradients, (c) r(y) with S/B."""
    from fvsolver.io.figures import BASE, SURFACE, pyplot

    plt = pyplot()

    y, s, b = profile.y, profile.s, profile.b
    g = pointwise_gradients(y, s, b, est)
    S, B, y0, s0, b0 = est.par
    mm = 1e3
    fig, axes = plt.subplots(3, 1, figsize=(7, 9), sharex=True, layout="constrained")
    ax = axes[0]
    ax.plot(y * mm, s * mm, ".", ms=1.5, color=SURFACE["color"], label="surface s")
    ax.plot(y * mm, b * mm, ".", ms=1.5, color=BASE["color"], label="base b")
    yw = y[est.i0:est.i1]
    if np.all(np.isfinite(est.par)):
        ax.plot(yw * mm, (0.5 * S * (yw - y0) ** 2 + s0) * mm, "k--", lw=1,
                label="fits (6.3)-(6.4)")
        ax.plot(yw * mm, (0.5 * B * (yw - y0) ** 2 + b0) * mm, "k--", lw=1)
    for v in (yw[0], yw[-1]):
        ax.axvline(v * mm, color="0.6", lw=0.7, ls=":")
    ax.set_ylabel("height (mm)")
    ax.legend(fontsize=8, loc="upper center")
    ax.set_title("(a)", loc="left")
    ax = axes[1]
    ax.plot(g["y"] * mm, g["s_y"], ".", ms=2, color=SURFACE["color"], label=r"$s_y$")
    ax.plot(g["y"] * mm, g["b_y"], ".", ms=2, color=BASE["color"], label=r"$b_y$")
    if np.all(np.isfinite(est.par)):
        ax.plot(yw * mm, S * (yw - y0), "k--", lw=1)
        ax.plot(yw * mm, B * (yw - y0), "k--", lw=1)
    ax.axhline(0, color="0.6", lw=0.5)
    ax.set_ylabel("cross-stream gradient")
    ax.legend(fontsize=8)
    ax.set_title(f"(b)  local quadratic fits over {g['window']} points", loc="left",
                 fontsize=9)
    ax = axes[2]
    ok = np.isfinite(g["ratio"])
    ax.plot(g["y"][ok] * mm, g["ratio"][ok], ".", ms=2, color="tab:blue",
            label=r"$r = s_y / b_y$")
    r_std = rec["surface_ratio_std"] or 0.0
    ax.axhspan(est.r - r_std, est.r + r_std, color="0.8", alpha=0.6, lw=0)
    ax.axhline(est.r, color="0.3", lw=1,
               label=f"regression of s on b: r = {est.r:.4f} ± {r_std:.4f}")
    if np.all(np.isfinite(est.par)):
        ax.axhline(est.r_par, color="k", ls="--", lw=1, label=f"S/B = {est.r_par:.4f}")
    if ok.any():
        lo, hi = np.percentile(g["ratio"][ok], [5, 95])
        pad = max(hi - lo, 4 * r_std, 0.02)
        ax.set_ylim(min(lo, est.r) - pad, max(hi, est.r) + pad)
    ax.set_ylabel("r")
    ax.set_xlabel("y (mm)")
    ax.legend(fontsize=8)
    ax.set_title(r"(c)  shown where $|b_y|$ > 5 noise and the noise of $s_y/b_y$ < "
                 r"max(|r|, 0.05)", loc="left", fontsize=9)
    p = profile.params
    fig.suptitle(f"{Path(profile.path).name}: θ = {p['theta_deg']:g}°, "
                 f"Q = {p['flux_kg_s'] * 1e3:.4g} g/s; I = {est.I:.3f}, N2 = {est.N2:.4f} "
                 f"({rec['C_choice']})", fontsize=9)
    try:
        return _savefig(fig, path)
    finally:
        plt.close(fig)


def figure_summary(path: Path, records: list[dict]) -> Path:
    """Paper figure 10: mu1 and N2 against I with +/- 1 sigma error bars."""
    from fvsolver.io.figures import pyplot

    plt = pyplot()

    def col(key):
        return np.array([np.nan if r.get(key) is None else r[key] for r in records], float)

    i, di = col("inertial_number"), col("inertial_number_std")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), layout="constrained")
    truth = all(isinstance(r["metadata"].get("true_I"), float) for r in records)
    for ax, key, lab, tag in zip(axes, ("mu1", "N2"), (r"$\mu_1$", r"$N_2$"), "ab"):
        ax.errorbar(i, col(key), xerr=di, yerr=col(key + "_std"), fmt="o", ms=4, capsize=2,
                    color="tab:red", label="inferred (±1σ)")
        tk = "true_" + key
        if truth and all(isinstance(r["metadata"].get(tk), float) for r in records):
            ax.plot([r["metadata"]["true_I"] for r in records],
                    [r["metadata"][tk] for r in records], "kx", ms=6,
                    label="true (file headers)")
        ax.set_xlabel("I")
        ax.set_ylabel(lab)
        ax.set_title(f"({tag})", loc="left")
        ax.legend(fontsize=8)
    fig.suptitle(f"{len(records)} profiles; {records[0]['C_choice']}", fontsize=9)
    try:
        return _savefig(fig, path)
    finally:
        plt.close(fig)
