"""The full solution against the asymptotic one over a range of aspect ratios eps.

Runs `fvsolver sweep` over flow.epsilon for the reference scene (cases/parabola-29deg: b = 4y^2)
and for the shallower channel b = y^2 (same rheology), with the full solver, and writes
docs/eps-sweep.md (table) and docs/eps-sweep.png (surface ratio, vortex strength and the
differences from section 4 against eps).

    python scripts/eps_sweep.py [--ny 64 --nsigma 16]
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TEXT_COLUMNS = ("run", "status", "error")  # the other sweep.csv columns are numbers
EPS = [0.005, 0.01, 0.02, 0.04, 0.06, 0.09, 0.12, 0.16]
CHANNELS = {"b = 4 y^2 (parabola-29deg)": [],
            "b = y^2": ["channel.shape=\"polynomial\"", "channel.coefficients=[0.0, 0.0, 1.0]"]}


def run(ny: int, nsigma: int) -> dict:
    from fvsolver.front.sweep import sweep

    out = {}
    for label, extra in CHANNELS.items():
        tmp = tempfile.mkdtemp()
        base = [f"grid.ny={ny}", f"grid.nsigma={nsigma}", "output.figures=false",
                "solver.tolerance=1e-10", *extra]
        table = sweep(str(ROOT / "cases" / "parabola-29deg"),
                      ["flow.epsilon=" + ",".join(str(e) for e in EPS)], base, tmp)
        with open(table) as fh:
            out[label] = [{k: (float(v) if k not in TEXT_COLUMNS else v) for k, v in r.items()}
                          for r in csv.DictReader(fh)]
    return out


def report(rows: dict, ny: int, nsigma: int, wall: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    machine = f"{platform.machine()}, {os.cpu_count()} cores"
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = ["# Full solver against the asymptotic solution over eps", "",
             f"Date: {stamp}. Machine: {machine}. Command: `python scripts/eps_sweep.py "
             f"--ny {ny} --nsigma {nsigma}` ({wall:.0f} s). Rheology and slope of "
             "cases/parabola-29deg (Jop glass beads, N1 = 0.1, N2 = -0.1, theta = 29 deg, "
             "Fr = 0). Differences at equal (xi, sigma), RMS relative (`fvsolver compare`); "
             "vortex strength: max of psi/eps over the right half, psi = int_b^z v dz "
             "(asymptotic: psi1).", ""]
    for label, rs in rows.items():
        lines += [f"## {label}", "",
                  "| eps | s_y/b_y full / r | width full / asym | psi/eps max full / asym "
                  "| psi/eps min full | diff u | diff v | diff w |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for r in rs:
            lines.append(
                f"| {r['flow.epsilon']:g} | {r['full_surface_ratio_fit']:.4f} / "
                f"{r['surface_ratio']:.4f} | {r['full_width']:.4f} / {r['width']:.4f} | "
                f"{r['full_psi_over_eps_max_right']:.4g} / {r['asymptotic_psi1_max_right']:.4g}"
                f" | {r['full_psi_over_eps_min_right']:.3g} | "
                f"{r['full_rms_relative_difference_u']:.3g} | "
                f"{r['full_rms_relative_difference_v']:.3g} | "
                f"{r['full_rms_relative_difference_w']:.3g} |")
        lines.append("")
    (ROOT / "docs" / "eps-sweep.md").write_text("\n".join(lines) + "\n")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), layout="constrained")
    for (label, rs), c in zip(rows.items(), ("tab:blue", "tab:orange")):
        e = np.array([r["flow.epsilon"] for r in rs])
        axes[0].plot(e, [r["full_surface_ratio_fit"] for r in rs], "o-", color=c,
                     label=f"full, {label}")
        axes[0].axhline(rs[0]["surface_ratio"], color=c, ls="--", lw=0.8)
        strength = [r["full_psi_over_eps_max_right"] if abs(r["full_psi_over_eps_max_right"])
                    >= abs(r["full_psi_over_eps_min_right"]) else
                    r["full_psi_over_eps_min_right"] for r in rs]
        axes[1].plot(e, strength, "o-", color=c, label=f"full, {label}")
        axes[1].axhline(rs[0]["asymptotic_psi1_max_right"], color=c, ls="--", lw=0.8)
        for key, m in (("u", "o"), ("v", "s"), ("w", "^")):
            axes[2].loglog(e, [r[f"full_rms_relative_difference_{key}"] for r in rs],
                           m + "-", color=c, label=f"{key}, {label}", ms=4)
    axes[2].loglog(e, e / e[0] * 0.01, "k:", lw=0.8, label="slope 1")
    axes[0].set_ylabel("s_y / b_y (fit); dashed: r of (4.33)")
    axes[1].set_ylabel("dominant psi/eps, right half; dashed: asymptotic")
    axes[1].axhline(0, color="k", lw=0.5)
    axes[2].set_ylabel("RMS relative difference from section 4")
    for ax in axes:
        ax.set_xlabel("eps")
        ax.legend(fontsize=7)
    fig.suptitle(f"full solver vs asymptotics, {ny} x {nsigma}; {machine}, {stamp}",
                 fontsize=9)
    fig.savefig(ROOT / "docs" / "eps-sweep.png", dpi=120)
    print("\n".join(lines))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ny", type=int, default=64)
    ap.add_argument("--nsigma", type=int, default=16)
    a = ap.parse_args()
    t0 = time.perf_counter()
    rows = run(a.ny, a.nsigma)
    report(rows, a.ny, a.nsigma, time.perf_counter() - t0)


if __name__ == "__main__":
    main()
