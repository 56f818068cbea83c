"""The docs name what exists: every relative link of docs/, the README and the cases' READMEs
reaches a file, and every repository path they quote in backticks (fvsolver/..., scripts/...,
tests/..., cases/..., docs/...) exists. CHANGES.md is history (it may name what was since
removed) and output paths (a run's files) are not the repository's."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted([*(ROOT / "docs").rglob("*.md"), ROOT / "README.md",
                *(ROOT / "cases").rglob("README.md"), *(ROOT / "research").rglob("*.md")])
LINK = re.compile(r"\]\(([^)#\s]+)(#[^)]*)?\)")
PATH = re.compile(r"`((?:fvsolver|scripts|tests|cases|docs)/[\w./-]*[\w/])")


def _missing(page: Path) -> list[str]:
    text = page.read_text(encoding="utf-8")
    bad = [f"link {m.group(1)}" for m in LINK.finditer(text)
           if not m.group(1).startswith(("http:", "https:", "mailto:"))
           and not (page.parent / m.group(1)).exists()]
    for m in PATH.finditer(text):
        path = m.group(1)
        if "*" in path or "/output/" in path or path.endswith("/output"):
            continue  # a pattern, or a run's output
        if not (ROOT / path).exists() and not (ROOT / (path + ".py")).exists():
            bad.append(f"path {path}")
    return bad


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_every_link_and_quoted_path_exists(page):
    assert _missing(page) == []


def test_a_missing_path_is_found(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("see `fvsolver/no_such_module.py` and [x](nowhere.md)\n")
    assert _missing(page) == ["link nowhere.md", "path fvsolver/no_such_module.py"]
