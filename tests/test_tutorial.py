"""docs/tutorial.md runs as written: its Python blocks in one namespace, its shell blocks as
commands (``fvsolver`` is this interpreter's ``-m fvsolver``), in order, in a scratch folder
holding a copy of the shipped cases."""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"


def blocks() -> list[tuple[str, str]]:
    """(language, text) of every fenced block of the tutorial, in order."""
    text = TUTORIAL.read_text(encoding="utf-8")
    return [(m.group(1), m.group(2)) for m in re.finditer(r"```(\w+)\n(.*?)```", text, re.S)]


def test_the_tutorial_has_every_step():
    kinds = [k for k, _ in blocks()]
    assert set(kinds) == {"bash", "python"}
    commands = " ".join(t for k, t in blocks() if k == "bash")
    for step in ("check", "run", "sweep", "infer"):
        assert f"fvsolver {step} " in commands, step
    code = " ".join(t for k, t in blocks() if k == "python")
    for call in ("open_dataset", "load_case", "compare", "savefig"):
        assert call in code, call


def test_the_tutorial_runs(tmp_path, monkeypatch, capsys):
    shutil.copytree(ROOT / "cases", tmp_path / "cases",
                    ignore=shutil.ignore_patterns("output", "inference"))
    monkeypatch.chdir(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    namespace: dict = {}
    for kind, text in blocks():
        if kind == "python":
            exec(compile(text, str(TUTORIAL), "exec"), namespace)
            continue
        for line in text.strip().splitlines():
            args = shlex.split(line)
            assert args[0] == "fvsolver", line
            done = subprocess.run([sys.executable, "-m", "fvsolver", *args[1:], "--quiet"]
                                  if args[1] != "check" else
                                  [sys.executable, "-m", "fvsolver", *args[1:]],
                                  env=env, capture_output=True, text=True, timeout=600)
            assert done.returncode == 0, (line, done.stderr[-2000:])
    out = capsys.readouterr().out
    assert re.search(r"width: full \d\.\d{4}, asymptotic \d\.\d{4}", out)
    assert re.search(r"N2 = -?\d\.\d{3} \+- \d\.\d{3}", out)
    assert (tmp_path / "runs" / "du.png").stat().st_size > 10_000
    for name in ("solution.nc", "asymptotic.nc", "difference.nc"):
        assert (tmp_path / "runs" / "compare" / name).is_file()
