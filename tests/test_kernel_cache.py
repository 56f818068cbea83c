"""No stale kernels: an edit of a law (a module the stress kernel calls, not the kernel's own
file) takes effect on the next run, without ``make clean`` (fvsolver/kernels/cache.py).

numba's own ``cache=True`` keys a kernel on its own file: before the source-keyed cache, the
second run below printed the first run's value."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: sigma_xz of the stress kernel, Jop mu1 and N1 = N2 = 0 (so sigma_xz is proportional to mu1)
SCRIPT = """
import numpy as np
from fvsolver.kernels import cache
from fvsolver.kernels.stress import XZ, stress
from fvsolver.model.rheology import make_rheology
rh = make_rheology({"mu1": {"law": "jop", "mu_s": 0.38, "mu_2": 0.64, "I_0": 0.279}})
out = np.zeros(6)
stress(0.3, 1.2, 0.1, -0.2, 0.05, 0.4, 0.1, np.zeros(6), 2.0, *rh.kernel_args(), 0.5, 1e-6,
       out)
print(repr(float(out[XZ])), cache.install())
"""
OLD = "return p[0] + (p[1] - p[0]) * inertial / (p[2] + inertial)"
NEW = "return 1.25 * (p[0] + (p[1] - p[0]) * inertial / (p[2] + inertial))"


def _run(tree: Path) -> tuple[float, str]:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(tree)
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         env=env, cwd=tree)
    assert out.returncode == 0, out.stderr
    out = out.stdout.split()
    return float(out[0]), out[1]


def _law_file(tree: Path) -> Path:
    """The file that holds the Jop law's value kernel."""
    hits = [p for p in (tree / "fvsolver").rglob("*.py") if OLD in p.read_text()]
    assert len(hits) == 1, hits
    return hits[0]


def test_an_edited_law_is_compiled_afresh(tmp_path):
    tree = tmp_path / "copy"
    shutil.copytree(ROOT / "fvsolver", tree / "fvsolver",
                    ignore=shutil.ignore_patterns("__pycache__"))
    first, folder1 = _run(tree)
    again, folder_again = _run(tree)
    assert again == first and folder_again == folder1  # unchanged sources: the same cache
    assert list(Path(folder1).rglob("*.nbi"))  # ... which is written
    law = _law_file(tree)
    law.write_text(law.read_text().replace(OLD, NEW))
    edited, folder2 = _run(tree)
    assert folder2 != folder1
    assert abs(edited - 1.25 * first) <= 1e-12 * abs(first), (first, edited)
