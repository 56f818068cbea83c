"""Flat-bed column against an independent oracle built with py-pde (docs/numerics.md section 8).

The oracle marches du/dt = d(sigma_xz)/dz + tan(theta) on a ``pde.CartesianGrid([[0, 1]], n)``
to steady state, where sigma_xz = mu1(I) p u_z / sqrt(u_z^2 + 4 delta^2) and the pressure
follows from the normal balance as in :func:`fvsolver.solvers.column.solve_column`:
p = (1 - z)/C(I) with I = I_char sqrt(u_z^2 + 4 delta^2)/sqrt(p), a pointwise fixed point.

Independent of fvsolver: the grid, the derivative operators and their ghost-cell boundary
conditions (py-pde's ``gradient`` with ``value``, ``derivative``, ``extrapolate`` and
``virtual_point`` conditions), and the time stepping (py-pde's ``scipy`` solver with BDF,
stopped by a ``SteadyStateTracker``). Nothing from fvsolver's kernels, Newton iteration or
pressure update is used. Shared: the rheology law callables (``Rheology.mu1`` and
``Rheology.C``, NumPy) and ``exact_bagnold`` as the common reference.

Two discretisations of the same equation:

- central (a different scheme from the column's): sigma from py-pde's central gradient of u
  at the cell centres (u = 0 at z = 0, u_z = 0 at z = 1), then the central gradient of sigma
  with the traction-free condition imposed on the flux itself (sigma = 0 at z = 1) and linear
  extrapolation at the base (no condition there). Steady sigma is linear, so it is exact at the
  centres; rebuilding u from central differences leaves an odd-even mode. Measured max-norm
  errors against exact_bagnold for n = 16..128 (constant N; I-dependent N1 in brackets):
  oracle 0.59 n^-1.5 (0.61), column 0.063-0.077 n^-1.5 (0.066-0.080), oracle minus column
  0.51-0.53 n^-1.5 (0.53-0.55), and 0.09-0.11 n^-1.5 (0.10-0.12) for the means of neighbouring
  cells, which remove the odd-even mode. The tolerances below are these constants with a
  margin: agreement to within the sum of the two discretisation errors, improving at order 1.5.
- staggered (the column's scheme, implemented with py-pde's one-sided operators): backward
  gradient of u, whose Dirichlet ghost gives the base face gradient u_0/(dz/2), sigma at the
  faces z_{k-1/2}, and the forward gradient of sigma with the surface-face stress set to zero
  through a virtual point. It must reproduce the column to the steady-state tolerance.
"""

import math

import numpy as np
import pde
import pytest

from fvsolver.model.rheology import make_rheology
from fvsolver.solvers.column import exact_bagnold, solve_column

from .conftest import GLASS_BEADS

THETA = math.radians(29.0)
DELTA = 1e-6  # the case default regularisation
RHEOLOGIES = {
    "constant-N": {"mu1": GLASS_BEADS, "N1": 0.1, "N2": -0.1},
    "I-dependent-N1": {"mu1": GLASS_BEADS, "N1": {"law": "linear", "a": 0.05, "b": 0.05},
                       "N2": -0.1},
}
STEADY_ATOL = 1e-11  # max |du/dt| at which the march stops
T_MAX = 5000.0  # the slowest mode decays about like exp(-0.03 t): steady long before


class FlatBedOracle(pde.PDEBase):
    """du/dt = d(sigma_xz)/dz + tan(theta) on a py-pde grid of the unit depth."""

    def __init__(self, rheology, grid, staggered=False):
        super().__init__()
        self.rheology = rheology
        self.i_char = rheology.characteristic_inertial_number(THETA)
        self.tan_theta = math.tan(THETA)
        z = grid.cell_coords[:, 0]
        if staggered:  # sigma_k lives on the face below cell k
            self.z_sigma = z - 0.5 * grid.discretization[0]
            self.methods = ("backward", "forward")
            surface = {"virtual_point": 0.0}  # the surface face carries no shear stress
        else:
            self.z_sigma = z
            self.methods = ("central", "central")
            surface = {"value": 0.0}  # sigma_xz = 0 at z = 1
        self.bc_u = grid.get_boundary_conditions(
            {"x-": {"value": 0.0}, "x+": {"derivative": 0.0}})
        self.bc_sigma = grid.get_boundary_conditions(
            {"x-": {"extrapolate": 0.0}, "x+": surface})

    def pressure(self, g):
        """p = (1 - z)/C(I(g, p)) at the stress points, iterated to convergence."""
        weight = 1.0 - self.z_sigma
        shear = np.sqrt(g**2 + 4 * DELTA**2)  # 2 |D|_d of simple shear
        p = weight.copy()
        for _ in range(100):
            p_new = weight / self.rheology.C(self.i_char * shear / np.sqrt(p))
            change = np.max(np.abs(p_new - p))
            p = p_new
            if change <= 1e-15:
                return p
        raise AssertionError(f"pressure fixed point did not converge ({change:.2e})")

    def shear_stress(self, g):
        shear = np.sqrt(g**2 + 4 * DELTA**2)
        p = self.pressure(g)
        return self.rheology.mu1(self.i_char * shear / np.sqrt(p)) * p * g / shear

    def gradient_u(self, state):
        return state.gradient(self.bc_u, method=self.methods[0]).data[0]

    def evolution_rate(self, state, t=0):
        sigma = pde.ScalarField(state.grid, self.shear_stress(self.gradient_u(state)))
        rate = sigma.gradient(self.bc_sigma, method=self.methods[1])[0]
        return rate + self.tan_theta


def oracle(rheology, n, staggered=False):
    """Steady state on n cells: (cell centres, u as a ScalarField, max |du/dt|, equation)."""
    grid = pde.CartesianGrid([[0.0, 1.0]], n)
    z = grid.cell_coords[:, 0]
    eq = FlatBedOracle(rheology, grid, staggered)
    state = pde.ScalarField(grid, z * (2 - z))
    rhs = eq.make_pde_rhs(state, backend="numpy")
    tracker = pde.SteadyStateTracker(interrupts=50.0, atol=STEADY_ATOL, rtol=0.0,
                                     evolution_rate=rhs)
    bands = sum(np.eye(n, k=k) for k in range(-2, 3))  # the central stencil's Jacobian
    final = eq.solve(state, t_range=T_MAX, solver="scipy", backend="numpy", tracker=tracker,
                     method="BDF", rtol=1e-9, atol=1e-11, jac_sparsity=bands)
    return z, final, float(np.max(np.abs(rhs(final.data, 0.0)))), eq


def _setup(name):
    rh = make_rheology(RHEOLOGIES[name])
    st = rh.steady_inertial_number(THETA)
    i_char = rh.characteristic_inertial_number(THETA)
    return rh, i_char, st.I0 / i_char, float(rh.C(st.I0))


def _pair_means(a):
    return 0.5 * (a[1:] + a[:-1])


@pytest.mark.parametrize("name", sorted(RHEOLOGIES))
def test_central_oracle_agrees_with_column_and_converges(name):
    rh, i_char, i0_scaled, c0 = _setup(name)
    ns = (32, 64)
    e_oracle, e_column, diff, diff_means = [], [], [], []
    for n in ns:
        z, state, residual, _ = oracle(rh, n)
        u = state.data
        assert residual <= STEADY_ATOL
        col = solve_column(rh, THETA, i_char, n, delta=DELTA)
        np.testing.assert_allclose(col.z, z, rtol=0, atol=1e-15)  # the same cell centres
        exact = exact_bagnold(z, i0_scaled, c0)
        e_oracle.append(np.abs(u - exact).max())
        e_column.append(np.abs(col.u - exact).max())
        diff.append(np.abs(u - col.u).max())
        diff_means.append(np.abs(_pair_means(u) - _pair_means(col.u)).max())
    scale = np.array(ns, dtype=float) ** -1.5
    # The oracle is a convergent scheme of its own: measured 0.59 (0.61) n^-1.5.
    assert np.all(np.array(e_oracle) < 0.75 * scale), e_oracle
    assert 2.5 < e_oracle[0] / e_oracle[1] < 3.2, e_oracle  # order 1.5: 2^1.5 = 2.83
    # Agreement within the two errors' sum (measured 0.52 (0.54) and 0.11 n^-1.5) ...
    assert np.all(np.array(diff) < 0.75 * scale), diff
    assert np.all(np.array(diff_means) < 0.2 * scale), diff_means
    # ... and it improves at order 1.5 when n doubles (measured ratios 2.79 and 2.66).
    assert diff[0] / diff[1] > 2.4, diff
    assert diff_means[0] / diff_means[1] > 2.4, diff_means
    # The column is the more accurate of the two (measured 0.07 n^-1.5).
    assert np.all(np.array(e_column) < 0.25 * np.array(e_oracle)), (e_column, e_oracle)


@pytest.mark.parametrize("name", sorted(RHEOLOGIES))
def test_staggered_oracle_reproduces_column(name):
    """The column's own discretisation from py-pde operators: equal to the steady tolerance."""
    rh, i_char, _, _ = _setup(name)
    n = 40
    _, state, residual, eq = oracle(rh, n, staggered=True)
    assert residual <= STEADY_ATOL
    col = solve_column(rh, THETA, i_char, n, delta=DELTA)
    u_scale = np.abs(col.u).max()
    np.testing.assert_allclose(state.data, col.u, rtol=0, atol=1e-9 * u_scale)
    # Face pressures from the oracle's own fixed point match the column's.
    p = eq.pressure(eq.gradient_u(state))
    np.testing.assert_allclose(p, col.p_faces, rtol=0, atol=1e-11)
