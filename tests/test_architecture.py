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
    {"version", "errors", "kernels"},
    {"model"},
    {"asymptotic"},
    {"solvers"},
    {"io"},
    {"inference", "dem"},
    {"front"},
    {"api", "__main__"},
    {""},  # the package root: re-exports the API
]
LAYER = {name: k for k, names in enumerate(LAYERS) for name in names}
#: "about 400 lines" (docs/architecture.md)
MAX_LINES = 440


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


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
