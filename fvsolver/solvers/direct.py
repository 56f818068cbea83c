"""Sparse direct solvers behind one interface: ``factorize(A, backend) -> .solve(b)``.

Back-ends:

- ``"superlu"``: scipy's SuperLU with the COLAMD column ordering (``spla.splu``), always
  available; the fallback.
- ``"pardiso"``: Intel MKL PARDISO through the optional package ``pypardiso`` (the extra
  ``fvsolver[fast]``; it pulls MKL, about 1 GB installed): nested-dissection ordering,
  weighted matching and scaling, pivot perturbation 1e-8 and up to two steps of iterative
  refinement (:data:`PARDISO_IPARM`); each solve is checked (one product with A): above the
  relative residual :data:`PARDISO_CHECK_RTOL` it is redone with more refinement steps,
  then, if still above, by SuperLU.

``"auto"`` takes SuperLU for matrices of fewer than :data:`AUTO_PARDISO_MIN_SIZE` rows (there it is
faster, and loading MKL costs 0.2 s a process) and otherwise the first available of
:data:`AUTO_ORDER` (measured in docs/linear-backends.md and docs/performance.md). A factorisation
that finds the matrix exactly singular raises :class:`SingularMatrix` (a RuntimeError, as ``splu``
raises). PARDISO perturbs tiny pivots instead of failing; on a singular matrix its solve fails the
residual check, SuperLU finds the matrix singular, and that solve and the later ones return NaN.
"""

from __future__ import annotations

import importlib
import os

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: below this many rows "auto" takes SuperLU without loading PARDISO (measured: SuperLU is
#: faster on the reference scene's matrices up to 64 x 16, PARDISO from 128 x 32, half domain)
from fvsolver.options import AUTO_PARDISO_MIN_SIZE

#: the order in which "auto" tries the back-ends (fastest first, measured)
AUTO_ORDER = ("pardiso", "superlu")
#: every back-end this module knows
BACKENDS = ("pardiso", "superlu")


class SingularMatrix(RuntimeError):
    """The factorisation found the matrix exactly singular."""


def _import_pypardiso():
    """The pypardiso module, or None (a function, so tests can make it unavailable). Its
    import builds a solver, which looks for MKL by walking the whole prefix (0.25 s) unless
    PYPARDISO_MKL_RT (its documented override) names the library: set it first when the mkl
    wheel's library lies beside the interpreter."""
    if "PYPARDISO_MKL_RT" not in os.environ:
        found = _mkl_rt_beside_python()
        if found:
            os.environ["PYPARDISO_MKL_RT"] = found
    try:
        return importlib.import_module("pypardiso")
    except ImportError:
        return None


def _pardiso_usable() -> bool:
    mod = _import_pypardiso()
    if mod is None:
        return False
    try:  # the package imports without MKL; the solver object needs the library
        _pardiso_solver(mod)
    except (ImportError, OSError):
        return False
    return True


def available_backends() -> list[str]:
    """The back-ends usable in this process, in the order of :data:`BACKENDS`."""
    return [b for b in BACKENDS if b != "pardiso" or _pardiso_usable()]


def resolve(backend: str = "auto", size: int | None = None) -> str:
    """The back-end ``backend`` names ("auto": SuperLU for a matrix of ``size`` below
    AUTO_PARDISO_MIN_SIZE rows, else the first available of AUTO_ORDER)."""
    if backend == "auto":
        if size is not None and size < AUTO_PARDISO_MIN_SIZE:
            return "superlu"
        avail = available_backends()
        return next(b for b in AUTO_ORDER if b in avail)
    if backend not in BACKENDS:
        raise ValueError(f"linear back-end {backend!r}; known: {', '.join(BACKENDS)}, auto")
    if backend == "pardiso" and not _pardiso_usable():
        raise ValueError("linear back-end 'pardiso' needs the optional package pypardiso "
                         "(pip install 'fvsolver[fast]')")
    return backend


class _SuperLU:
    def __init__(self, a: sp.csc_matrix):
        try:  # COLAMD (the default); MMD on A^T + A gave twice the fill on this Jacobian
            self._lu = spla.splu(a, permc_spec="COLAMD")
        except RuntimeError as exc:  # "Factor is exactly singular"
            raise SingularMatrix(str(exc)) from None

    def solve(self, b: np.ndarray, transpose: bool = False) -> np.ndarray:
        return self._lu.solve(b, trans="T" if transpose else "N")

    @property
    def fill(self) -> int:
        """nnz(L + U)."""
        return int(self._lu.L.nnz + self._lu.U.nnz)


#: PARDISO's iparm (0-based): user settings, METIS nested dissection, up to 2 steps of
#: iterative refinement, pivot perturbation 1e-8, scaling and weighted matching. Its defaults
#: (perturbation 1e-13) gave a relative residual of 0.8 on the half problem's matrix at
#: 128 x 32 (docs/linear-backends.md); perturbation 1e-8 gives 7e-11 (2e-13 with up to 10
#: refinement steps, but each solve then costs twice as much).
PARDISO_IPARM = {0: 1, 1: 2, 7: 2, 9: 8, 10: 1, 12: 1}
#: a PARDISO solve whose relative residual max|A x - b| / max|b| exceeds this is redone
#: with up to PARDISO_MORE_REFINEMENT refinement steps, then (still above) by SuperLU, and
#: so is every later solve with that factorisation
PARDISO_CHECK_RTOL = 1e-9
PARDISO_MORE_REFINEMENT = 20

_MKL_RT = []  # the path of mkl_rt found by the first solver (the look-up runs ldconfig)


def _mkl_rt_beside_python() -> str | None:
    """mkl_rt where the mkl wheel puts it (``<prefix>/lib``): pypardiso's own search runs
    ldconfig and then walks the whole prefix (0.5 s)."""
    import glob
    import site
    import sys

    for base in (sys.prefix, site.USER_BASE or ""):
        hits = sorted(glob.glob(f"{base}/lib/libmkl_rt.so*")
                      + glob.glob(f"{base}/lib/libmkl_rt*.dylib"), key=len)
        if hits:
            return hits[0]
    return None


def _pardiso_solver(mod):
    if not _MKL_RT:
        found = os.environ.get("PYPARDISO_MKL_RT") or _mkl_rt_beside_python()
        if found:
            _MKL_RT.append(found)
        else:
            solver = mod.PyPardisoSolver()
            _MKL_RT.append(solver.libmkl._name)
            return solver
    old = os.environ.get("PYPARDISO_MKL_RT")
    os.environ["PYPARDISO_MKL_RT"] = _MKL_RT[0]  # pypardiso's documented override
    try:
        return mod.PyPardisoSolver()
    finally:
        if old is None:
            del os.environ["PYPARDISO_MKL_RT"]
        else:
            os.environ["PYPARDISO_MKL_RT"] = old


class _Nan:
    def solve(self, b: np.ndarray, transpose: bool = False) -> np.ndarray:
        return np.full(b.shape, np.nan)


class _Pardiso:
    def __init__(self, a: sp.csc_matrix):
        mod = _import_pypardiso()
        self._solver = _pardiso_solver(mod)
        for k, v in PARDISO_IPARM.items():
            self._solver.iparm[k] = v
        # CSR of A itself (PARDISO reads a CSC matrix as the CSR of A^T and solves the
        # transposed system; with CSR there is no such switch to keep track of)
        self._a = sp.csr_matrix(a)
        self._a.sort_indices()
        self._csc = a
        self.fallback = None  # SuperLU, once a PARDISO solve failed the residual check
        self.refined = False  # whether the solves needed PARDISO_MORE_REFINEMENT
        try:
            self._solver.factorize(self._a)
        except mod.pardiso_wrapper.PyPardisoError as exc:
            self._release()
            raise SingularMatrix(str(exc)) from None
        except ValueError as exc:  # an empty row: singular
            raise SingularMatrix(str(exc)) from None

    def _checked(self, b):
        x = np.asarray(self._solver.solve(self._a, b))
        scale = float(np.max(np.abs(b))) if b.size else 0.0
        res = float(np.max(np.abs(self._a @ x - b))) if b.size else 0.0
        return x, bool(np.all(np.isfinite(x)) and res <= PARDISO_CHECK_RTOL * scale)

    def solve(self, b: np.ndarray, transpose: bool = False) -> np.ndarray:
        if transpose:  # A^T x = b: a factorisation of A^T, made once, checked as A's
            if getattr(self, "_transposed", None) is None:
                self._transposed = _Pardiso(sp.csc_matrix(self._csc.T))
            return self._transposed.solve(b)
        if self.fallback is None:
            x, ok = self._checked(b)
            if not ok and self._solver.iparm[7] < PARDISO_MORE_REFINEMENT:
                # more steps of iterative refinement on the same factors (kept from now on)
                self._solver.iparm[7] = PARDISO_MORE_REFINEMENT
                self.refined = True
                x, ok = self._checked(b)
            if ok:
                return x
            self._release()
            try:
                self.fallback = _SuperLU(self._csc)
            except SingularMatrix:  # singular after all: no step (NaN, as a failed solve)
                self.fallback = _Nan()
        return self.fallback.solve(b)

    def _release(self):
        solver = getattr(self, "_solver", None)
        if solver is not None:
            self._solver = None
            try:
                solver.free_memory(everything=True)
            except Exception:  # interpreter shutdown: nothing left to release
                pass

    def __del__(self):  # PARDISO's memory lives outside Python until released
        self._release()


class Factorization:
    """A factorised sparse matrix: ``solve(b)`` returns A^{-1} b; ``backend`` says which."""

    def __init__(self, a, backend: str = "auto"):
        a = sp.csc_matrix(a, dtype=float)
        self.backend = resolve(backend, a.shape[0])
        if a.shape[0] != a.shape[1]:
            raise ValueError(f"factorize needs a square matrix, not {a.shape}")
        self.shape = a.shape
        if self.backend == "pardiso":
            self._impl = _Pardiso(a)
        else:
            self._impl = _SuperLU(a)

    def solve(self, b: np.ndarray, transpose: bool = False) -> np.ndarray:
        """A^{-1} b, or A^{-T} b with ``transpose``."""
        b = np.asarray(b, dtype=float)
        if b.shape[0] != self.shape[0]:
            raise ValueError(f"right-hand side of length {b.shape[0]} for a {self.shape} matrix")
        return self._impl.solve(b, transpose)

    @property
    def superlu(self):
        """scipy's SuperLU object (its L, U and permutations: the sign of det A, as
        :func:`fvsolver.solvers.full.stability.lu_det_sign` reads it), or None for PARDISO."""
        return self._impl._lu if isinstance(self._impl, _SuperLU) else None


def factorize(a, backend: str = "auto") -> Factorization:
    """Factorise the square sparse matrix ``a`` with ``backend`` (see the module text)."""
    return Factorization(a, backend)
