"""The package's import layers (docs/architecture.md), read from the source with ast: every
import, at module level or inside a function, goes down the layers; no module imports
itself back through others; no private name crosses a module boundary."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fvsolver"

#: the layers, bottom up: a module may import from its own layer's sub-package and below
LAYERS = [
    {"version", "errors", "spec", "options", "laws", "kernels"},
    {"model"},
    {"asymptotic"},
    {"solvers"},
    {"verification"},  # the oracles the tests hold the solvers to (imported by no layer)
    {"io"},
    {"figures"},  # every figure, drawn from arrays and results (matplotlib on first use)
    {"inference", "dem"},
    {"front"},
    {"api", "__main__"},
    {""},  # the package root: re-exports the API
]
LAYER = {name: k for k, names in enumerate(LAYERS) for name in names}
#: "about 400 lines" (docs/architecture.md)
MAX_LINES = 400


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))
           if "__pycache__" not in p.parts}  # the kernel cache holds a written module


def unit(module: str) -> str:
    """The layer unit of a module: ``fvsolver.io.case`` -> ``io``; the root -> ``""``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def imports(path: Path) -> list[tuple[str, str, int]]:
    """(module imported, name imported or "", line) of every fvsolver import in ``path``,
    leaving out ``if TYPE_CHECKING:`` blocks (annotations only)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for n in ast.walk(node))
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] == "fvsolver":
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                out.append((sub, "", node.lineno) if sub in MODULES
                           else (node.module, a.name, node.lineno))
        elif isinstance(node, ast.Import):
            out += [(a.name, "", node.lineno) for a in node.names
                    if a.name.split(".")[0] == "fvsolver"]
    return out


def test_every_sub_package_has_a_layer():
    assert {unit(m) for m in MODULES} == set(LAYER)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_down_the_layers(module):
    here = unit(module)
    wrong = [f"line {line}: {target}" for target, _, line in imports(MODULES[module])
             if LAYER[unit(target)] > LAYER[here]]
    assert not wrong, f"{module} imports from a higher layer: {wrong}"


def test_front_is_imported_only_by_main_and_the_api():
    users = {m for m, p in MODULES.items() for target, _, _ in imports(p)
             if unit(target) == "front" and unit(m) != "front"}
    assert users <= {"fvsolver.__main__", "fvsolver.api"}


def test_no_import_circle():
    graph = {m: {t for t, _, _ in imports(p) if t in MODULES and t != m}
             for m, p in MODULES.items()}
    state: dict[str, int] = {}

    def visit(m, path):
        state[m] = 1
        for t in graph[m]:
            if state.get(t) == 1:
                pytest.fail("import circle: " + " -> ".join(path[path.index(t):] + [t]))
            if t not in state:
                visit(t, path + [t])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])


def test_no_private_name_crosses_a_module():
    crossing = [f"{m} line {line}: {target}.{name}" for m, p in MODULES.items()
                for target, name, line in imports(p) if name.startswith("_")
                and name != "__version__"]
    assert not crossing


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_is_over_about_400_lines(module):
    n = len(MODULES[module].read_text(encoding="utf-8").splitlines())
    assert n <= MAX_LINES, f"{module}: {n} lines"


def test_the_layer_checker_sees_a_violation(tmp_path):
    """The checker itself: an upward import and a private one are found."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from fvsolver.front.run import run_full\n"
                   "from fvsolver.io.case import _resolve\n")
    found = imports(bad)
    assert ("fvsolver.front.run", "run_full", 2) in found  # inside a function too
    assert LAYER[unit("fvsolver.front.run")] > LAYER[unit("fvsolver.model.channel")]
    assert ("fvsolver.io.case", "_resolve", 3) in found


def _kernel_globals(path: Path) -> list[tuple[str, str, int]]:
    """(module, name, line) of every fvsolver name a numba function of ``path`` uses: the
    names its ``@njit`` bodies read that the module imports from fvsolver (absolute or
    relative)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    imported = {}
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            base = node.module.split(".") if node.module else []
            if node.level:
                base = package[:len(package) - node.level + 1] + base
            if base and base[0] == "fvsolver":
                for a in node.names:
                    imported[a.asname or a.name] = ".".join(base)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and any(
                "njit" in ast.unparse(d) or "jit" in ast.unparse(d)
                for d in node.decorator_list):
            out += [(imported[n.id], n.id, n.lineno) for n in ast.walk(node)
                    if isinstance(n, ast.Name) and n.id in imported]
    return out


def test_kernels_use_only_hashed_sources():
    """A compiled kernel freezes the code and constants it calls: each must come from a file
    that keys the kernel cache (fvsolver/kernels/cache.py), or an edit would be served stale."""
    from fvsolver.kernels.cache import kernel_sources

    hashed = {module_name(p) for p in kernel_sources() if PACKAGE in p.parents}
    users = [m for m, p in MODULES.items() if _kernel_globals(p)]
    assert "fvsolver.kernels.stress" in users  # the checker sees the laws the stress calls
    assert set(users) <= hashed
    stale = [f"{m} line {line}: {name} from {target}" for m in users
             for target, name, line in _kernel_globals(MODULES[m])
             if target not in hashed and f"{target}.{name}" not in hashed]
    assert not stale, stale


def _runtime_imports(module: str) -> set[str]:
    return {t for t, _, _ in imports(MODULES[module])}


def test_case_reading_imports_no_solver():
    """io/case.py builds plain settings (fvsolver.options): no solver behind a case."""
    assert not {t for t in _runtime_imports("fvsolver.io.case") if unit(t) == "solvers"}


def test_checkpoints_take_arrays_not_solver_modules():
    assert not {t for t in _runtime_imports("fvsolver.io.restart") if unit(t) == "solvers"}


#: where a sparse factorisation may be called directly: the back-end interface itself, the
#: multigrid preconditioner's coarse level and block smoothers, the projection sweep's line and
#: surface solves, the Newton-multigrid's smoother blocks and coarsest grid, and the
#: rectilinear oracle
DIRECT_SPLU = {"fvsolver.solvers.direct", "fvsolver.solvers.full.column_multigrid",
               "fvsolver.solvers.full.projection", "fvsolver.solvers.full.projection_surface",
               "fvsolver.solvers.full.newton_multigrid",
               "fvsolver.verification.rectilinear.solver"}


def test_linear_solves_go_through_the_back_end_interface():
    """Newton steps, continuation and diagnostics factorise by fvsolver.solvers.direct
    (PARDISO where it pays, the checked solves), never by scipy's splu/spsolve directly."""
    calls = []
    for m, p in MODULES.items():
        if m in DIRECT_SPLU:
            continue
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            name = node.attr if isinstance(node, ast.Attribute) else (
                node.id if isinstance(node, ast.Name) else None)
            if name in ("splu", "spsolve", "spilu", "factorized"):
                calls.append(f"{m} line {node.lineno}: {name}")
    assert not calls, calls
    assert "fvsolver.solvers.direct" in _runtime_imports("fvsolver.solvers.full.arclength")


# ---- every room is used -------------------------------------------------------------------
#: where a run starts: the command line and the Python API
ENTRY_POINTS = ("fvsolver", "fvsolver.__main__", "fvsolver.api", "fvsolver.front.cli")
#: the declared verification place: the oracles (NumPy reference residual, rectilinear
#: solution) that the tests run; no command or API function reaches them
VERIFICATION = "fvsolver.verification"
#: modules outside it that no command or API function reaches, each with where it belongs
#: (the moves still to make, docs/index.md). A new module must be reached from an entry
#: point, sit in the verification place, or be declared here with its reason.
UNREACHED = {
    # script helpers (to move next to their scripts)
    "fvsolver.solvers.full.families": "scripts/fold_study.py and tests/test_arclength.py",
    "fvsolver.inference.synthetic": "scripts/make_synthetic_profiles.py and test_inverse",
    "fvsolver.dem.synthetic": "dumps of known fields for tests/test_dem.py (verification)",
}


def _all_imports(module: str) -> set[str]:
    """The fvsolver modules ``module`` imports (absolute and relative, anywhere in it) and
    the packages above each (importing a.b.c runs a and a.b)."""
    path = MODULES[module]
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    out = {t for t, _, _ in imports(path)}
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[:len(package) - node.level + 1] + (
                node.module.split(".") if node.module else [])
            out.add(".".join(base))
            out.update(".".join(base + [a.name]) for a in node.names)
    for target in list(out):
        parts = target.split(".")
        out.update(".".join(parts[:k]) for k in range(1, len(parts)))
    return {t for t in out if t in MODULES}


def reached(roots) -> set[str]:
    seen, todo = set(), list(roots)
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo += _all_imports(m)
    return seen


def in_verification(module: str) -> bool:
    return module == VERIFICATION or module.startswith(VERIFICATION + ".")


def test_every_module_is_reached_from_the_command_line_or_the_api_or_declared():
    live = reached(ENTRY_POINTS)
    assert not {m for m in live if in_verification(m)}, "a command reaches the oracles"
    unreached = {m for m in set(MODULES) - live if not in_verification(m)}
    assert unreached <= set(UNREACHED), sorted(unreached - set(UNREACHED))
    assert not set(UNREACHED) & live, "reached now; remove from UNREACHED: " + str(
        sorted(set(UNREACHED) & live))


def test_the_verification_place_is_imported_by_no_other_module():
    users = {m for m, p in MODULES.items() for target, _, _ in imports(p)
             if in_verification(target) and not in_verification(m)}
    assert not users, sorted(users)


def test_every_oracle_in_the_verification_place_is_run_by_a_test():
    tests = Path(__file__).resolve().parent
    roots = {t for path in tests.glob("*.py") for t, _, _ in imports(path) if t in MODULES}
    oracles = {m for m in MODULES if in_verification(m)}
    assert {"fvsolver.verification.reference",
            "fvsolver.verification.rectilinear.solver"} <= oracles
    assert oracles <= reached(roots), sorted(oracles - reached(roots))


def test_figures_have_one_home():
    """matplotlib is imported in fvsolver/figures/ only."""
    elsewhere = [m for m, p in MODULES.items() if unit(m) != "figures"
                 and "matplotlib" in p.read_text(encoding="utf-8")]
    assert not elsewhere, elsewhere


def test_the_reachability_walk_follows_relative_imports():
    assert "fvsolver.kernels.laws" in _all_imports("fvsolver.kernels.stress")
    assert {"fvsolver.laws.jop", "fvsolver.kernels.full"} <= reached(ENTRY_POINTS)
