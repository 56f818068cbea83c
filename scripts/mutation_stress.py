"""Mutation run for the verification of the full solver (docs/numerics.md section 12).

Each mutant flips the sign of one term of the stress (3.6), or of the inertia Fr^2 (u.grad)u
of (3.24)-(3.26), in BOTH the numba kernels and the NumPy references, as a real mistake
carried into both transcriptions would be. For each mutant a patched copy of the package and
of the tests is written to a temporary directory and, in a subprocess (its own numba cache):

- ``consistency``: tests/test_full.py::test_kernel_residual_equals_numpy_reference, which a
  consistent mutant keeps green (the point: agreement of the two transcriptions cannot see it);
- ``pointwise``: test_paper_stress_equals_the_package_stress_with_every_term_on;
- ``MMS``: test_manufactured_solution_converges_at_second_order; then, for the table, the
  observed orders with 300 pseudo-time tries instead of the test's 40 (so that a mutant
  whose solve fails in the test shows its errors where it has a steady state at all).

A mutant is caught when the MMS test fails. The unmutated copy runs first as the control.

    PYTHONPATH=. python scripts/mutation_stress.py [--only NAME ...] [--markdown]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KERNEL = "fvsolver/kernels/stress.py"
REFERENCE = "fvsolver/model/stress.py"
FULL_KERNEL = "fvsolver/kernels/full.py"
FULL_REFERENCE = "fvsolver/verification/reference.py"

#: name -> [(file, old, new, expected count)]: every edit must match exactly that often
MUTANTS = {
    "none (control)": [],
    "mu1 D/|D|": [
        (KERNEL, "a = mu / norm", "a = -mu / norm", 1),
        (REFERENCE, "p * (-eye + mu1 / norm *", "p * (-eye - mu1 / norm *", 1)],
    "(N1/2 + N2)(D^2 - tr/3)": [
        (KERNEL, "b = (0.5 * n1 + n2) / norm2", "b = -(0.5 * n1 + n2) / norm2", 1),
        (REFERENCE, "+ (n1 / 2 + n2) / norm2", "- (n1 / 2 + n2) / norm2", 1)],
    "(u.grad)D": [
        (KERNEL, "c * (adv[", "c * (-adv[", 6),
        (REFERENCE, "(adv + d @ w - w @ d)", "(-adv + d @ w - w @ d)", 1)],
    "D W - W D": [
        *[(KERNEL, f"+ c{c}))", f"- c{c}))", 1) for c in ("xx", "yy", "zz", "xy", "xz", "yz")],
        (REFERENCE, "(adv + d @ w - w @ d)", "(adv - d @ w + w @ d)", 1)],
    "Fr^2 (u.grad)u": [
        (FULL_KERNEL, "return fr2 * (eps * V[kk, jj]", "return -fr2 * (eps * V[kk, jj]", 1),
        (FULL_REFERENCE, "- fr2 * inertia", "+ fr2 * inertia", 4)],
}

TESTS = {"consistency": "test_kernel_residual_equals_numpy_reference",
         "pointwise": "test_paper_stress_equals_the_package_stress_with_every_term_on",
         "MMS": "test_manufactured_solution_converges_at_second_order"}

ORDERS = """
import json, fvsolver
from fvsolver.errors import SolverError
from tests.mms_full import manufactured
from tests.test_full import mms_orders
out = {"package": fvsolver.__file__}
try:
    errs, orders = mms_orders(manufactured(), max_iter=300)
    out["orders"] = orders
    out["errors"] = errs[-1]
except SolverError as exc:
    out["failed"] = str(exc)
print("ORDERS", json.dumps(out))
"""


def make_copy(edits, where: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "output")
    shutil.copytree(ROOT / "fvsolver", where / "fvsolver", ignore=ignore)
    shutil.copytree(ROOT / "tests", where / "tests", ignore=ignore)
    shutil.copy(ROOT / "pyproject.toml", where / "pyproject.toml")
    for rel, old, new, count in edits:
        path = where / rel
        text = path.read_text()
        if text.count(old) != count:
            raise SystemExit(f"{rel}: {old!r} occurs {text.count(old)} times, not {count}")
        path.write_text(text.replace(old, new))


def run_mutant(name, edits) -> dict:
    with tempfile.TemporaryDirectory(prefix="mutant-") as tmp:
        where = Path(tmp)
        make_copy(edits, where)
        env = dict(os.environ, PYTHONPATH=str(where), NUMBA_CACHE_DIR=str(where / ".numba"))
        t0 = time.time()
        cmd = [sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider",
               "tests/test_full.py", "-k", " or ".join(TESTS.values())]
        res = subprocess.run(cmd, cwd=where, env=env, capture_output=True, text=True)
        verdicts = {}
        for key, test in TESTS.items():
            lines = [ln for ln in res.stdout.splitlines() if f"::{test}" in ln
                     and ln.split()[0] in ("PASSED", "FAILED", "ERROR")]
            if not lines:
                raise SystemExit(f"{name}: no result for {test}\n{res.stdout}\n{res.stderr}")
            bad = [ln for ln in lines if not ln.startswith("PASSED")]
            verdicts[key] = f"fails ({len(bad)}/{len(lines)})" if bad else "passes"
        orders = subprocess.run([sys.executable, "-c", ORDERS], cwd=where, env=env,
                                capture_output=True, text=True)
        line = [ln for ln in orders.stdout.splitlines() if ln.startswith("ORDERS ")]
        info = json.loads(line[0][7:]) if line else {"failed": orders.stderr[-300:]}
        if "package" in info and not info["package"].startswith(str(where)):
            raise SystemExit(f"{name}: imported {info['package']}, not the mutant")
        return {"name": name, **verdicts, "info": info, "seconds": time.time() - t0}


def describe(info) -> str:
    if "failed" in info:
        return "no steady state in 300 tries (" + info["failed"].split(":")[-1].strip()[:40] + ")"
    worst = min(info["orders"], key=lambda k: min(info["orders"][k]))
    o = info["orders"][worst]
    e = info["errors"]
    return (f"lowest: {worst} {o[0]:.2f}, {o[1]:.2f}; 64x32 errors u {e['u']:.1e}, "
            f"v {e['v']:.1e}, p {e['p']:.1e}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="mutant names (default: all)")
    ap.add_argument("--markdown", action="store_true", help="print the table as markdown")
    args = ap.parse_args()
    rows = []
    for name, edits in MUTANTS.items():
        if args.only and name not in args.only and name != "none (control)":
            continue
        row = run_mutant(name, edits)
        rows.append(row)
        print(f"{name:26s} consistency {row['consistency']:12s} pointwise {row['pointwise']:12s}"
              f" MMS {row['MMS']:12s} {describe(row['info'])}  [{row['seconds']:.0f} s]",
              flush=True)
    if args.markdown:
        print("\n| mutant (both transcriptions) | kernel = reference | paper stress pointwise "
              "| MMS test | MMS orders (16x8/32x16, 32x16/64x32), 300 tries |")
        print("| --- | --- | --- | --- | --- |")
        for r in rows:
            print(f"| {r['name']} | {r['consistency']} | {r['pointwise']} | {r['MMS']} "
                  f"| {describe(r['info'])} |")
    control = rows[0]
    ok = all(control[k] == "passes" for k in TESTS) and all(
        r["MMS"].startswith("fails") for r in rows[1:])
    print("every mutant caught by the MMS test, control green" if ok else "NOT ALL CAUGHT")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
