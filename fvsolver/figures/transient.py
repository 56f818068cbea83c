"""The figure of a transient run (``figures/transient.png``): the time series of
``transient.nc`` against time."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fvsolver.figures.plots import pyplot
from fvsolver.io.atomic import atomic_path

#: the series drawn, in the diagnostics of each record
SERIES = ("width", "y_left", "y_right", "max_abs_v", "kinetic_energy", "residual")


def figure_transient(path: Path, recs, title: str) -> Path:
    """Width, contact lines, max |v|, kinetic energy and the steady residual against time;
    ``recs``: [(t, diagnostics)], the diagnostics a dict holding those names."""
    plt = pyplot()
    t = np.array([r[0] for r in recs])
    d = {k: np.array([r[1][k] for r in recs]) for k in SERIES}
    fig, ax = plt.subplots(5, 1, figsize=(6.5, 10), sharex=True)
    ax[0].plot(t, d["width"])
    ax[0].set_ylabel("width")
    ax[1].plot(t, d["y_left"] - d["y_left"][0], label="y_l - y_l(0)")
    ax[1].plot(t, d["y_right"] - d["y_right"][0], label="y_r - y_r(0)")
    ax[1].set_ylabel("contact-line motion")
    ax[1].legend()
    ax[2].plot(t, d["max_abs_v"])
    ax[2].set_ylabel("max |v|")
    ax[3].plot(t, d["kinetic_energy"])
    ax[3].set_ylabel("kinetic energy")
    ax[4].semilogy(t, np.maximum(d["residual"], 1e-300))
    ax[4].set_ylabel("steady residual")
    ax[4].set_xlabel("t (units of H/U)")
    if t.size and t[0] >= 0 and t[-1] > 10 * max(t[t > 0].min() if np.any(t > 0) else 1, 1e-9):
        ax[4].set_xscale("symlog", linthresh=max(t[t > 0].min(), 1e-6))
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path
