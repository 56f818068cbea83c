"""The pressure-Poisson multigrid (fvsolver/solvers/full/pressure_multigrid.py): kernel =
NumPy reference, a manufactured solution at second order, a grid-independent cycle convergence
factor."""
import numpy as np
import pytest
import sympy as sp

from fvsolver.solvers.full import pressure_multigrid as mg
from fvsolver.verification.pressure_multigrid_reference import apply_reference, zebra_reference


def _parabola(n, ny, eps=0.09):
    """b = 4 y^2 with a flat surface s = 1: h = 0 at the contact lines y = -+1/2."""
    y = -0.5 + np.arange(2 * ny + 1) / (2 * ny)
    b = 4 * y**2
    S = np.ones_like(y)
    S[0], S[-1] = b[0], b[-1]
    return 1.0, eps, np.vstack([b, 8 * y]), S


# a manufactured problem on a channel whose depth stays positive at the ends (so the
# side boundaries carry a genuine, inhomogeneous no-flux condition)
YL, YR, EPS = -0.6, 0.5, 0.3
_y, _xi, _sg = sp.symbols("y xi sigma")
_B = 0.3 * _y + 0.8 * _y**2
_S = 1.2 + 0.15 * sp.sin(2 * _y)
_PHI = sp.cos(sp.pi * _sg / 2) * (1 + 0.3 * sp.cos(sp.pi * _xi) + 0.2 * _xi) * (1 + 0.4 * _sg)
_KAP = 1 + 0.3 * _sg + 0.2 * _xi


def _mms_functions():
    L = YR - YL
    at = {_y: YL + L * _xi}
    b, s = _B.subs(at), _S.subs(at)
    by, sy = sp.diff(_B, _y).subs(at), sp.diff(_S, _y).subs(at)
    h = s - b
    zy = (1 - _sg) * by + _sg * sy
    e2 = EPS**2
    px, ps = sp.diff(_PHI, _xi), sp.diff(_PHI, _sg)
    fx = _KAP * (e2 * h / L * px - e2 * zy * ps)
    fs = _KAP * (-e2 * zy * px + L * (1 + e2 * zy**2) / h * ps)
    src = sp.diff(fx, _xi) + sp.diff(fs, _sg)
    f = {name: sp.lambdify((_xi, _sg), e, "numpy")
         for name, e in (("phi", _PHI), ("fx", fx), ("fs", fs), ("src", src), ("kap", _KAP))}
    geo = {name: sp.lambdify(_y, e, "numpy") for name, e in (("b", _B), ("by", sp.diff(_B, _y)),
                                                                ("s", _S))}
    return f, geo


@pytest.fixture(scope="module")
def mms():
    return _mms_functions()


def _mms_error(mms, n, ny):
    f, geo = mms
    L = YR - YL
    xiJ = np.arange(2 * ny + 1) / (2 * ny)
    y = YL + L * xiJ
    b_by = np.vstack([geo["b"](y), geo["by"](y)])
    S = geo["s"](y)
    sgK = np.arange(2 * n + 1) / (2 * n)
    kap = f["kap"](xiJ[None, :], sgK[:, None]) * np.ones((2 * n + 1, 2 * ny + 1))
    xc, sc = (np.arange(ny) + 0.5) / ny, (np.arange(n) + 0.5) / n
    X, Sg = np.meshgrid(xc, sc)
    rhs = f["src"](X, Sg)
    # the inhomogeneous no-flux data move to the right-hand side (the operator has zero flux
    # through the base and the ends)
    rhs[:, 0] += f["fx"](0.0, sc) / (1.0 / ny)
    rhs[:, -1] -= f["fx"](1.0, sc) / (1.0 / ny)
    rhs[0, :] += f["fs"](xc, 0.0) / (1.0 / n)
    M = mg.PoissonMultigrid(n, ny, L, EPS, b_by, S, kappa=kap)
    phi, hist = M.solve(rhs, rtol=1e-12)
    assert hist[-1] <= 1e-12 * np.linalg.norm(rhs)
    return np.max(np.abs(phi - f["phi"](X, Sg)))


def test_operator_and_smoother_equal_the_numpy_reference(rng):
    for n, ny in ((4, 8), (5, 7), (2, 6)):
        L, eps, b_by, S = _parabola(n, ny, eps=0.2)
        S = S + 0.05 * np.sin(np.arange(S.size))  # a surface with slopes
        S[0], S[-1] = b_by[0, 0], b_by[0, -1]
        kap = 1 + rng.random((2 * n + 1, 2 * ny + 1))
        M = mg.PoissonMultigrid(n, ny, L, eps, b_by, S, kappa=kap)
        x = rng.standard_normal((n, ny))
        ref = apply_reference(x, L, eps, b_by, S, kap)
        assert np.max(np.abs(ref)) > 1.0
        np.testing.assert_allclose(M.apply(x), ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
        f = rng.standard_normal((n, ny))
        A = mg.stencil_matrix(M.levels[0].C)
        z = x.copy()
        mg.zebra(M.levels[0].C, z, f, 2, np.zeros((n, mg.W5)), np.zeros(n))
        np.testing.assert_allclose(z, zebra_reference(A, x, f, 2), rtol=0, atol=1e-12)


def test_manufactured_solution_converges_at_second_order(mms):
    errs = [_mms_error(mms, n, ny) for n, ny in ((8, 8), (16, 16), (32, 32), (64, 64))]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[0] < 2e-2, errs
    assert np.all(orders > 1.95), (errs, orders)  # measured 2.00, 2.00, 2.00


def test_cycle_convergence_factor_is_bounded_under_refinement(rng):
    """W(2,2) cycles on the parabola with h = 0 at the contact lines, eps = 0.09: the
    asymptotic factor per cycle (geometric mean over cycles 4..) stays below 0.15 from
    16 x 4 to 256 x 64 and saturates (measured 0.003, 0.029, 0.066, 0.095, 0.103)."""
    factors = []
    for n, ny in ((4, 16), (8, 32), (16, 64), (32, 128), (64, 256)):
        L, eps, b_by, S = _parabola(n, ny)
        M = mg.PoissonMultigrid(n, ny, L, eps, b_by, S)
        f = rng.standard_normal((n, ny))
        phi = np.zeros((n, ny))
        res = []
        for _ in range(8):
            phi = M.cycle(phi, f)
            res.append(np.linalg.norm(M.residual(phi, f)))
        factors.append((res[-1] / res[2]) ** (1 / 5))
    assert max(factors) < 0.15, factors
    assert factors[-1] < 1.3 * factors[-2], factors  # no growth on the finest pair
