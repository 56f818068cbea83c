"""The studies and benchmarks of scripts/ cannot rot silently: every script imports (the
internals it reaches into still exist), and every one with a command line answers --help
(its parser builds). What each measures is committed under docs/ with its command."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import runpy
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted((ROOT / "scripts").glob("*.py"))


def _has_parser(path: Path) -> bool:
    return "argparse" in path.read_text(encoding="utf-8")


def test_there_are_scripts():
    assert len(SCRIPTS) >= 30


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_script_imports_and_answers_help(path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "scripts"))  # scripts that import their siblings
    spec = importlib.util.spec_from_file_location(f"_script_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)  # (dataclasses look it up)
    spec.loader.exec_module(module)  # top level only: its imports and definitions
    if not _has_parser(path):
        return
    monkeypatch.setattr(sys, "argv", [str(path), "--help"])
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as done:
        runpy.run_path(str(path), run_name="__main__")
    assert done.value.code in (0, None) and "usage:" in out.getvalue(), path.name
