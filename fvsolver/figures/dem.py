"""The grains against the model (``fvsolver dem --compare``), in the manner of the paper's
figures 5 and 6: u, v and w of the DEM, the full and the asymptotic solution side by side,
each on its own section with its surface and base, one colour scale per column set by the
rows marked ``scale`` (the DEM and the full solution: the asymptotic one, at its own fill,
may saturate it); where the DEM's value is within two of its standard errors of zero, a dot
marks the cell (the DEM's errors made visible). The fourth column is the secondary flow's
stream function psi = int_b^z v dz' of each row's own v, as streamlines at levels common to
the rows that set the scale (a weaker circulation draws fewer lines), each circulation's sense
and max |psi| marked at its centre (the paper's figure 6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fvsolver.figures import plots as plotting

LABELS = {"u": "u / U", "v": "v / U", "w": "w / U"}


def comparison(rows: list[tuple[str, dict, bool]], path: Path, scale_note: str = "") -> Path:
    """``rows``: (title, arrays of a file: y, z, b, s, u, v, w and, for the DEM, u_se ...,
    whether the row sets the colour scale) top to bottom; velocities in one set of units."""
    plt = plotting.pyplot()
    fig, axes = plt.subplots(len(rows), 4, figsize=(17, 2.8 * len(rows) + 0.8),
                             sharex=True, sharey=True, squeeze=False, layout="constrained")
    for col, name in enumerate(("u", "v", "w")):
        values = np.concatenate([np.ravel(r[name]) for _, r, scales in rows if scales])
        if name == "u":
            norm = dict(vmin=0.0, vmax=float(np.max(values)), cmap="viridis")
        else:
            lim = float(np.max(np.abs(values))) or 1.0
            norm = dict(vmin=-lim, vmax=lim, cmap="RdBu_r")
        for row, (title, r, _) in enumerate(rows):
            ax = axes[row, col]
            y = np.broadcast_to(r["y"], r["z"].shape)
            im = ax.pcolormesh(y, r["z"], r[name], shading="nearest", **norm)
            ax.plot(r["y"], r["s"], **plotting.SURFACE)
            ax.plot(r["y"], r["b"], **plotting.BASE)
            se = r.get(name + "_se")
            if se is not None:
                weak = np.abs(r[name]) < 2 * se
                ax.plot(y[weak], r["z"][weak], "k.", ms=1.5)
                title_extra = f"\n(median se {np.median(se):.1g}; dots: |value| < 2 se)"
            else:
                title_extra = ""
            ax.set_title(f"{title}: {LABELS[name]}{title_extra}", fontsize=8)
            if row == len(rows) - 1:
                ax.set_xlabel("y / W")
            if col == 0:
                ax.set_ylabel("z / H")
        fig.colorbar(im, ax=axes[:, col], shrink=0.8, extend="both")
    _streamlines(axes[:, 3], rows)
    if scale_note:
        fig.suptitle(scale_note, fontsize=9)
    return plotting.save(fig, path)


def _streamlines(axes, rows) -> None:
    """psi of each row's v on its own section, at the levels of the scale-setting rows."""
    psis = [plotting.streamfunction(r["z"], r["v"]) for _, r, _ in rows]
    scale = max(float(np.max(np.abs(p))) for p, (_, _, s) in zip(psis, rows) if s)
    for ax, psi, (title, r, _) in zip(axes, psis, rows):
        peak = plotting.stream_lines(ax, r["y"], r["z"], psi, scale=scale or None)
        ax.plot(r["y"], r["s"], **plotting.SURFACE)
        ax.plot(r["y"], r["b"], **plotting.BASE)
        ax.set_title(f"{title}: psi / (U H)\nmax |psi| {peak:.2g} (solid: clockwise)",
                     fontsize=8)
    axes[-1].set_xlabel("y / W")


__all__ = ["comparison"]
