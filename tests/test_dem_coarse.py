"""The coarse-graining of the grain-scale side held to synthetic dumps of known fields: the
kernel, a sheared flow with known stresses (N1, N2 != 0) recovered without bias, errors that
match the scatter of disjoint groups of frames, and the steadiness gate."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fvsolver.dem import coarse, fields, kernel, laws, steady, synthetic
from fvsolver.dem.scene import build_scene
from fvsolver.front.cli import main
from fvsolver.io import netcdf
from fvsolver.io.case import load_case

from .test_dem import CASE as DEM_CASE

#: the grain-scale tests' case (tests/test_dem.py), 12 d deep, grid and length to be set
CASE = (DEM_CASE.replace("ny = 24\nnsigma = 12", "ny = {ny}\nnsigma = {nsigma}")
        + "depth_grains = 12.0\nperiodic_length = {length}\n")


def _scene(tmp_path: Path, ny=24, nsigma=12, length=10.0, name="case"):
    folder = tmp_path / name
    folder.mkdir()
    (folder / "case.toml").write_text(CASE.replace("{ny}", str(ny))
                                      .replace("{nsigma}", str(nsigma))
                                      .replace("{length}", str(length)))
    case = load_case(folder)
    return folder, case, build_scene(case)


class Shear:
    """A sheared flow under a flat surface at z = 12 d, every field known: u = g z (I from
    0.25 to 0.4 in the cells used), small linear v and w, a hydrostatic contact pressure
    p_c = P (level - z) with N1_c = 0.1, N2_c = -0.1, mu_c = 0.45, velocity noise 0.3 g d
    (a kinetic pressure phi rho_p noise^2 on top)."""

    n1, n2, mu = 0.1, -0.1, 0.45

    def __init__(self, sc):
        self.sc = sc
        d = sc.d
        self.level = 12 * d
        self.phi = 0.5
        self.P = self.phi * sc.rho_p * 9.81 * math.cos(sc.theta)
        self.g = 0.3 * math.sqrt(self.P * self.level / 2 / sc.rho_p) / d
        self.noise = 0.3 * self.g * d
        ch = sc.asymptotic.channel
        yl, yr = ch.contact_lines(ch.b_bottom + self.level / sc.H)
        self.y_range = (yl * sc.W, yr * sc.W)

    def velocity(self, y, z):
        return self.g * z, 0.02 * self.g * y, 0.01 * self.g * (z - self.level / 2)

    def contact_pressure(self, z):
        return self.P * (self.level - z)

    def stress(self, y, z):
        p = self.contact_pressure(z)
        szz = -p * (1 + (self.n1 - self.n2) / 3)  # so that -tr/3 = p_c
        return szz + self.n1 * p, szz - self.n2 * p, szz, 0 * p, self.mu * p, 0 * p

    def snapshots(self, rng, n, lattice, first=0):
        sc = self.sc
        out = []
        for k in range(first, first + n):
            cols = synthetic.draw(rng, sc.length, self.y_range, self.level,
                                  lambda y: fields.bed(sc, y), sc.d, self.phi, self.velocity,
                                  self.noise, stress=self.stress, lattice=lattice)
            out.append(coarse.Snapshot(k * sc.dump_every, sc.length,
                                       {c: np.asarray(v, float) for c, v in cols.items()}))
        return out

    def truth(self, z):
        """phi, u, p, I, N1, N2, mu1 at heights z (m)."""
        sc = self.sc
        kin = self.phi * sc.rho_p * self.noise**2
        pc = np.maximum(self.contact_pressure(z), 0.0)  # (cells above the level: unused)
        p = pc + kin
        return {"phi": np.full_like(z, self.phi), "u": self.g * z / sc.U, "p": p / sc.P,
                "inertial_number": self.g * sc.d / np.sqrt(p / sc.rho_p),
                "N1": self.n1 * pc / p, "N2": self.n2 * pc / p, "mu1": self.mu * pc / p}


def test_lucy_kernel_normalised_smooth_and_its_correlation():
    """W integrates to 1 over the (y, z) plane and the periodic length, its second moment is
    2 w^2 (w the width), and its gradient is that of W (central differences); the
    correlation of smoothed white noise is 1 at 0 and 0 beyond two cut-offs, and cells far
    apart are each independent."""
    w, lx = 1e-3, 5e-3
    c = kernel.cutoff(w)
    grid = np.linspace(-1.1 * c, 1.1 * c, 241)
    yy, zz = np.meshgrid(grid, grid)
    pts = np.column_stack([yy.ravel(), zz.ravel()])
    centre = np.array([[0.2 * c, -0.1 * c]])
    row, _, wgt, gy, gz = kernel.weights(pts, centre, w, lx)
    h = grid[1] - grid[0]
    W = np.zeros(pts.shape[0])
    W[row] = wgt
    assert np.sum(W) * h * h * lx == pytest.approx(1.0, rel=2e-3)
    r2 = np.sum((pts - centre) ** 2, axis=1)
    assert np.sum(W * r2) * h * h * lx == pytest.approx(2 * w**2, rel=5e-3)
    Wg = W.reshape(yy.shape)
    dWdy = np.gradient(Wg, h, axis=1).ravel()
    G = np.zeros(pts.shape[0])
    G[row] = gy
    assert np.max(np.abs(G - dWdy)) < 1e-2 * np.max(np.abs(G))  # O(h^2), h = c / 110
    assert kernel.correlation(np.array([0.0]), w)[0] == 1.0
    assert kernel.correlation(np.array([2.01 * c]), w)[0] == 0.0
    far = np.arange(5) * 3 * c
    assert kernel.effective_cells(far, 0 * far, w) == pytest.approx(5.0)
    dense = np.linspace(0, 0.1 * c, 10)
    assert kernel.effective_cells(dense, 0 * dense, w) < 1.05


@pytest.fixture(scope="module")
def sheared(tmp_path_factory):
    _, case, sc = _scene(tmp_path_factory.mktemp("shear"))
    flow = Shear(sc)
    snaps = flow.snapshots(np.random.default_rng(1), 32, lattice=True)
    result, attrs = fields.coarse_grain(snaps, sc, case.ny, case.nsigma)
    return sc, flow, result, attrs


def test_sheared_flow_with_known_stresses_comes_back_unbiased(sheared):
    """Lucy kernel, kinetic stress about the locally linear mean field: over the cells whose
    kernel lies inside the flow, phi, u and p are unbiased within 0.5 %, I within 1 %, N1
    and N2 within 0.01 in every cell (a kinetic stress about u(r) alone would shift N1 by
    about -0.5 I^2 = -0.05 here; a Gaussian cut at 3 w gives I 5 % low), and the standard
    errors of the windows describe the scatter (RMS z-score 0.5-1.6)."""
    sc, flow, result, attrs = sheared
    f = result["fields"]
    cells = fields.valid_cells(result, sc, sc.d)
    _, z = fields.cell_positions(result, sc)
    true = flow.truth(z)
    assert cells.sum() >= 40 and attrs["n_windows"] >= 4
    i_used = true["inertial_number"][cells]
    assert i_used.min() > 0.1 and i_used.max() < 0.6
    for name, tol in (("phi", 5e-3), ("u", 5e-3), ("p", 5e-3), ("inertial_number", 1e-2)):
        est, tr, se = f[name][cells], true[name][cells], f[name + "_se"][cells]
        assert abs(np.mean(est / tr - 1)) < tol, name
        zs = (est - tr) / se
        assert 0.5 < np.sqrt(np.mean(zs**2)) < 1.6, (name, zs)
    for name in ("N1", "N2", "mu1"):
        assert np.max(np.abs(f[name][cells] - true[name][cells])) < 0.01, name
    # the kinetic and contact parts are written apart and add up to the total
    for k in ("xx", "xz", "zz"):
        total = f[f"sigma_kinetic_{k}"] + f[f"sigma_contact_{k}"]
        assert np.allclose(total, f[f"sigma_{k}"], rtol=1e-12, atol=1e-14)
    kin_true = -flow.phi * sc.rho_p * flow.noise**2 / sc.P
    assert np.mean(f["sigma_kinetic_xx"][cells]) == pytest.approx(kin_true, rel=0.05)


def test_law_errors_match_the_scatter_of_disjoint_groups_of_frames(tmp_path):
    """Sixteen disjoint groups of eight independent frames (Poisson grains), each coarse-
    grained and fitted as a run of its own: the scatter of the fitted mu1, N1, N2 over the
    groups is within 1.3x of the errors the fits report (pooled over the three, 45 degrees
    of freedom); the errors of a fit that takes the correlated cells as independent are
    more than 1.5 times too small."""
    _, case, sc = _scene(tmp_path, ny=16, nsigma=8, length=6.0)
    flow = Shear(sc)
    rng = np.random.default_rng(7)
    est, err, naive = {}, {}, {}
    window = sc.dump_every * sc.dt  # one frame a window: the frames are independent
    for g in range(16):
        snaps = flow.snapshots(rng, 8, lattice=False, first=8 * g)
        result, attrs = fields.coarse_grain(snaps, sc, case.ny, case.nsigma, window=window)
        assert attrs["n_windows"] == 8
        cells = fields.valid_cells(result, sc, sc.d)
        fits = laws.fit_laws(result["fields"], cells, fields.cell_positions(result, sc),
                             sc.d, result["replicates"])
        for name in ("mu1", "N1", "N2"):
            row = next(r for r in fits[name] if r["law"] == "constant")
            assert row["error_method"].startswith("jackknife")
            est.setdefault(name, []).append(row["params"]["value"])
            err.setdefault(name, []).append(row["errors"]["value"])
            # the error of the mean of the cells taken as independent, each with its own
            # (honest) standard error over the windows
            se = result["fields"][name + "_se"][cells]
            naive.setdefault(name, []).append(1 / np.sqrt(np.sum(1 / se**2)))
    ratios = [np.std(est[k], ddof=1) / np.sqrt(np.mean(np.square(err[k]))) for k in est]
    pooled = float(np.sqrt(np.mean(np.square(ratios))))
    assert 1 / 1.3 < pooled < 1.3, ratios
    assert all(0.5 < r < 2.0 for r in ratios), ratios
    naive_ratios = [np.std(est[k], ddof=1) / np.sqrt(np.mean(np.square(naive[k])))
                    for k in est]
    assert min(naive_ratios) > 1.5, naive_ratios  # what the test catches


def test_steadiness_gate_on_window_series():
    """A stationary series passes; a trend of three standard errors or more does not; fewer
    than three windows cannot be judged."""
    rng = np.random.default_rng(3)
    t = np.arange(12.0)
    flat = 1 + 0.01 * rng.standard_normal(12)
    assert steady.gate(t, {"kinetic_energy": flat}).steady
    falling = flat - 0.008 * t  # 0.09 over the run: about six standard errors
    verdict = steady.gate(t, {"kinetic_energy": flat, "flux": falling})
    assert not verdict.steady and "flux drifts" in verdict.reason
    assert not steady.gate(t[:2], {"flux": flat[:2]}).steady
    # the autocorrelation time of white noise is half a step; of a slow AR(1) much longer
    x = rng.standard_normal(4000)
    assert steady.autocorrelation_time(x, 1.0) == pytest.approx(0.5, abs=0.1)
    ar = np.zeros(4000)
    for k in range(1, ar.size):
        ar[k] = 0.9 * ar[k - 1] + rng.standard_normal()
    assert steady.autocorrelation_time(ar, 1.0) == pytest.approx(9.5, rel=0.3)  # (1+a)/2(1-a)
    times = np.array([0.0, 1, 2, 3, 4, 5, 6, 7, 20, 21, 22, 23, 24])
    idx, n = steady.window_index(times, 4.0)  # no empty window; a stub of 1 of 4 left out
    assert n == 3 and list(idx) == [0] * 4 + [1] * 4 + [2] * 4 + [-1]


def _dumps(tmp_path, flow, rng, n, slow_down=0.0):
    sc = flow.sc
    paths = []
    g0 = flow.g
    for k in range(n):
        flow.g = g0 * (1 - slow_down * k / n)
        cols = synthetic.draw(rng, sc.length, flow.y_range, flow.level,
                              lambda y: fields.bed(sc, y), sc.d, flow.phi, flow.velocity,
                              flow.noise, stress=flow.stress)
        paths.append(synthetic.write_dump(tmp_path / f"dump.{k * sc.dump_every}.txt",
                                          k * sc.dump_every, sc.length, flow.y_range,
                                          (-sc.d, flow.level + sc.d), cols))
    flow.g = g0
    return paths


def test_coarse_grain_refuses_laws_from_a_decelerating_run(tmp_path, capsys):
    """A flow slowing by 30 % over its dumps: dem.nc is written with steady = 0 and the
    drifts, then one line and exit 3, no law table; --unsteady-ok fits them, marked."""
    folder, case, sc = _scene(tmp_path, ny=12, nsigma=6, length=5.0)
    flow = Shear(sc)
    paths = _dumps(tmp_path, flow, np.random.default_rng(5), 16, slow_down=0.3)
    out = tmp_path / "out"
    code = main(["dem", str(folder), "--out", str(out), "--coarse-grain", *map(str, paths),
                 "--window", str(2 * sc.dump_every * sc.dt)])
    err = capsys.readouterr().err
    assert code == 3
    line = [ln for ln in err.splitlines() if "not steady" in ln]
    assert len(line) == 1 and "drifts by" in line[0] and "Traceback" not in err
    data, attrs = netcdf.read(out / "dem.nc")
    assert attrs["steady"] == 0 and attrs["n_windows"] == 8
    assert data["flux"].shape == (8,) and data["u_window"].shape == (8, 6, 12)
    assert data["flux"][-1] < data["flux"][0]
    assert not (out / "rheology-dem.toml").exists()
    # --unsteady-ok fits them; the synthetic grains' constant friction has no uniform flow
    # at theta (mu1/C never reaches tan(theta)), so no set is admissible for the full
    # solver: exit 3 again, and the fits only in the asymptotic-only table, marked
    assert main(["dem", str(folder), "--out", str(out), "--coarse-grain", *map(str, paths),
                 "--window", str(2 * sc.dump_every * sc.dt), "--unsteady-ok"]) == 3
    assert not (out / "rheology-dem.toml").exists()
    table = (out / "rheology-dem.asymptotic-only.toml").read_text()
    assert "NOT STEADY" in table and "jackknife over 8 windows" in table
    assert "NOT ADMISSIBLE" in table


def test_coarse_graining_streams_the_dumps(tmp_path):
    """Dumps read through Dumps (one file at a time) give exactly the fields of the same
    snapshots held in memory."""
    _, case, sc = _scene(tmp_path, ny=8, nsigma=4, length=4.0)
    flow = Shear(sc)
    paths = _dumps(tmp_path, flow, np.random.default_rng(2), 6)
    a, _ = fields.coarse_grain(coarse.Dumps(paths[::-1]), sc, 8, 4)
    b, _ = fields.coarse_grain(coarse.read_dumps(paths), sc, 8, 4)
    for name in ("phi", "u", "p", "N2"):
        assert np.array_equal(a["fields"][name], b["fields"][name]), name
    # --from: the dumps whose step (in the name) times dt is at least the time given
    late = coarse.Dumps(paths, t_from=3 * sc.dump_every * sc.dt, dt=sc.dt)
    assert [s.step for s in late] == [k * sc.dump_every for k in range(3, 6)]


def test_secondary_flow_bands_and_their_sense():
    """Two cells going down on the axis: w < 0 at the centre, v odd, outwards near the bed
    and inwards near the surface; the sense is read only beyond two standard errors."""
    from fvsolver.dem import secondary

    ny, ns = 24, 8
    xi = (np.arange(ny) + 0.5) / ny
    sigma = (np.arange(ns) + 0.5) / ns
    y = xi - 0.5
    v = 1e-3 * np.sin(2 * np.pi * y)[None, :] * np.cos(np.pi * sigma)[:, None]
    w = -1e-3 * np.cos(np.pi * y)[None, :] * np.sin(np.pi * sigma)[:, None]
    b = secondary.bands(v, w, xi, sigma)
    assert b["centre_w"] < 0 and b["v_odd_bed"] > 0 and b["v_odd_surface"] < 0
    series = {k: val + 1e-5 * np.random.default_rng(1).standard_normal(6)
              for k, val in b.items()}
    assert secondary.sense(secondary.summary(series)) == "downwelling"
    flipped = {k: -val for k, val in series.items()}
    assert secondary.sense(secondary.summary(flipped)) == "upwelling"
    noisy = {k: val + 1e-2 * np.random.default_rng(2).standard_normal(6)
             for k, val in b.items()}
    assert secondary.sense(secondary.summary(noisy)) == "unresolved"
