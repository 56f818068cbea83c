"""A law, a channel shape and an output variable added from outside the package
(docs/extending.md): a temporary module defines them, and the full solver, ``check``, the
case files and ``solution.nc`` take them."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: the module a user would write: one law, one shape (as in docs/extending.md)
PLUGIN = '''
import math

import numpy as np
from numba import njit

from fvsolver.io.variables import Variable, register
from fvsolver.laws import LawType
from fvsolver.model.channel import Channel
from fvsolver.spec import Spec


@njit(cache=True, error_model="numpy")
def tanh_value(p, inertial):
    return p[0] + (p[1] - p[0]) * math.tanh(inertial / p[2])


@njit(cache=True, error_model="numpy")
def tanh_derivative(p, inertial):
    c = math.cosh(inertial / p[2])
    return (p[1] - p[0]) / (p[2] * c * c)


class TanhFriction(LawType):
    """mu = mu_s + (mu_2 - mu_s) tanh(I / I_0)."""

    name = "tanh-friction"
    parameters = {"mu_s": Spec("float", lo=0.0), "mu_2": Spec("float", lo=0.0),
                  "I_0": Spec("float", lo=0.0)}
    coefficients = ("mu1",)
    value_kernel = tanh_value
    derivative_kernel = tanh_derivative

    @classmethod
    def value(cls, law, i):
        q = law.params
        return q["mu_s"] + (q["mu_2"] - q["mu_s"]) * np.tanh(i / q["I_0"])

    @classmethod
    def derivative(cls, law, i):
        q = law.params
        return (q["mu_2"] - q["mu_s"]) / (q["I_0"] * np.cosh(i / q["I_0"]) ** 2)

    @classmethod
    def asymptote(cls, q):
        return q["mu_2"], 0.0

    @classmethod
    def check(cls, q):
        return None if q["mu_2"] > q["mu_s"] else "mu_2 must be > mu_s"


class Catenary(Channel):
    """b = (cosh(k y) - 1) / (cosh(k/2) - 1): b(0) = 0, b(+-1/2) = 1."""

    name = "catenary"
    symmetric = True
    parameters = ({"k": Spec("float", 3.0, lo=0.0)}, {})

    def __init__(self, k=3.0):
        self.k, self.c = k, math.cosh(k / 2) - 1

    def b(self, y):
        return (np.cosh(self.k * np.asarray(y)) - 1) / self.c

    def b_y(self, y):
        return self.k * np.sinh(self.k * np.asarray(y)) / self.c

    def b_yy(self, y):
        return self.k**2 * np.cosh(self.k * np.asarray(y)) / self.c


# an output variable: one entry in the one table
register(Variable("speed", "flow speed |(u, v, w)| / U", "sqrt(u^2 + v^2 + w^2)",
                  files="solution",
                  derive=lambda f: np.sqrt(f["u"] ** 2 + f["v"] ** 2 + f["w"] ** 2)))
'''

CASE = {
    "channel": {"shape": "catenary", "k": 2.5},
    "flow": {"theta_deg": 29.0, "epsilon": 0.09, "froude": 0.0},
    "rheology": {"mu1": {"law": "tanh-friction", "mu_s": 0.382, "mu_2": 0.643, "I_0": 0.279},
                 "N1": {"law": "constant", "value": 0.1},
                 "N2": {"law": "constant", "value": -0.1}},
    "grid": {"ny": 16, "nsigma": 4},
    "output": {"figures": False},
}

SOLVE = f'''
import json, sys
import my_extension  # first: it registers its law and shape
import numpy as np
import fvsolver
from fvsolver.kernels.laws import law_value
from fvsolver.laws import REGISTRY
case = fvsolver.load_case({CASE!r})
ds = fvsolver.solve(case, method="full")
law = case.rheology.mu1
print(json.dumps({{"I0": case.steady.I0, "u_max": float(ds["u"].max()),
                  "u_min": float(ds["u"].min()), "shape": ds.attrs.get("channel_shape"),
                  "kernel": law_value(law.code, law.packed, 0.5), "numpy": law(0.5),
                  "code": REGISTRY["tanh-friction"].code,
                  "b_quarter": float(case.channel.b(0.25)),
                  "speed": float(ds["speed"].max()),
                  "speed_error": float(abs(ds["speed"] - np.sqrt(ds.u**2 + ds.v**2
                                                                 + ds.w**2)).max()),
                  "speed_attrs": [ds["speed"].attrs.get(k) for k in ("long_name", "units",
                                                                     "comment")]}}))
'''


def _env(tmp_path: Path, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), str(ROOT)])
    env.update(extra)
    return env


def test_a_law_and_a_shape_from_a_user_module_are_solved(tmp_path):
    (tmp_path / "my_extension.py").write_text(PLUGIN)
    run = subprocess.run([sys.executable, "-c", SOLVE], capture_output=True, text=True,
                         env=_env(tmp_path), cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    got = json.loads(run.stdout.strip().splitlines()[-1])
    # (4.13) by hand: mu1(I0) = C tan(theta), C = 1 + (N1 - N2)/3, mu1 = mu_s + dmu tanh(I/I_0)
    c = 1 + (0.1 + 0.1) / 3
    i0 = 0.279 * math.atanh((c * math.tan(math.radians(29.0)) - 0.382) / (0.643 - 0.382))
    assert abs(got["I0"] - i0) <= 1e-9 * i0
    assert got["code"] == 5  # after the five built-in laws
    assert got["kernel"] == got["numpy"] == 0.382 + 0.261 * math.tanh(0.5 / 0.279)
    assert got["b_quarter"] == (math.cosh(2.5 / 4) - 1) / (math.cosh(2.5 / 2) - 1)
    assert got["shape"] == "catenary"
    assert got["u_max"] > 0 and math.isfinite(got["u_max"]) and got["u_min"] >= -1e-8
    # the output variable: derived from the solution's fields, described by its entry
    assert got["speed"] >= got["u_max"] and got["speed_error"] <= 1e-15 * got["speed"]
    assert got["speed_attrs"] == ["flow speed |(u, v, w)| / U", "1", "sqrt(u^2 + v^2 + w^2)"]


def test_check_and_case_files_see_a_plugin_named_in_the_environment(tmp_path):
    (tmp_path / "my_extension.py").write_text(PLUGIN)
    case = tmp_path / "case"
    case.mkdir()
    (case / "case.toml").write_text(
        '[channel]\nshape = "catenary"\nk = 2.5\n[flow]\ntheta_deg = 29.0\nepsilon = 0.09\n'
        '[rheology]\nmu1 = { law = "tanh-friction", mu_s = 0.382, mu_2 = 0.643, I_0 = 0.279 }\n')
    env = _env(tmp_path, FVSOLVER_PLUGINS="my_extension")
    ok = subprocess.run([sys.executable, "-m", "fvsolver", "check", str(case)],
                        capture_output=True, text=True, env=env, cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr[-3000:]
    bad = subprocess.run([sys.executable, "-m", "fvsolver", "check", str(case), "--set",
                          "channel.k=-1"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert bad.returncode == 2 and "channel.k" in bad.stderr
    without = subprocess.run([sys.executable, "-m", "fvsolver", "check", str(case)],
                             capture_output=True, text=True, env=_env(tmp_path), cwd=tmp_path)
    assert without.returncode == 2 and "catenary" in without.stderr


def test_a_plugin_that_does_not_import_is_one_line_and_exit_2(tmp_path):
    """A misspelt module, and one that raises on import: one error line naming
    FVSOLVER_PLUGINS and the module, exit 2, no traceback; from the API, an InputError."""
    (tmp_path / "broken_extension.py").write_text("raise RuntimeError('half written')\n")
    case = ROOT / "cases" / "parabola-29deg"
    for name, cause in (("my_extensoin", "No module named"), ("broken_extension",
                                                             "half written")):
        env = _env(tmp_path, FVSOLVER_PLUGINS=f"{name}")
        run = subprocess.run([sys.executable, "-m", "fvsolver", "check", str(case)],
                             capture_output=True, text=True, env=env, cwd=tmp_path)
        assert run.returncode == 2, run.stderr[-2000:]
        lines = run.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in run.stderr
        assert "FVSOLVER_PLUGINS" in lines[0] and repr(name) in lines[0] and cause in lines[0]
    api = subprocess.run([sys.executable, "-c", "import fvsolver\ntry:\n    fvsolver.load_"
                          f"case({str(case)!r})\nexcept fvsolver.errors.InputError as e:\n"
                          "    print('InputError', e.key)"], capture_output=True, text=True,
                         env=env, cwd=tmp_path)
    assert api.stdout.strip() == "InputError FVSOLVER_PLUGINS", api.stderr[-2000:]


def test_the_docs_list_every_registered_law_and_shape():
    from fvsolver.laws import REGISTRY
    from fvsolver.model.channel import Channel
    from fvsolver.model.shapes import SHAPES

    assert all(issubclass(s, Channel) for s in SHAPES.values())

    text = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")
    rows = {line.split("|")[1].strip().strip("`"): line for line in text.splitlines()
            if line.startswith("| `")}
    for name, law in REGISTRY.items():
        assert name in rows, name
        assert f"| {', '.join(law.parameters)} |" in rows[name], name
        assert f"| {', '.join(law.coefficients)} |" in rows[name], name
    for name, shape in SHAPES.items():
        assert name in rows, name
        for params in shape.parameters:
            assert f"| {', '.join(params) or '-'} |" in rows[name], name
    assert set(rows) == set(REGISTRY) | set(SHAPES)


def test_a_law_defined_after_the_kernels_were_built_is_refused():
    import fvsolver.kernels.laws  # noqa: F401  (builds the dispatch, freezes the registry)
    from fvsolver.laws import REGISTRY, LawType

    before = dict(REGISTRY)
    with pytest.raises(RuntimeError, match="after the kernels were compiled"):
        class Late(LawType):  # noqa: F841
            name = "jop"  # even a redefinition: the kernels hold the old one
            value_kernel = derivative_kernel = None
    assert REGISTRY == before
