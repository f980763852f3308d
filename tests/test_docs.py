"""The docs keep their promises: the README's limits, code citations of docs/design.md that
resolve to a section, and relative links that resolve to files."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CODE_DIRS = ("multigrasp", "planning", "service", "models", "hands", "client", "sim", "viewer",
             "examples", "bench", "tests")  # fmt: skip
#: Pages other changes add; their links are checked once the page is in the tree.
OTHER_PAGES = {"docs/pipeline.md", "docs/robots.md", "docs/deploy.md", "docs/dynamic.md"}


def _code_files():
    for d in CODE_DIRS:
        for p in (ROOT / d).rglob("*"):
            if p.suffix in (".py", ".yaml") and p.is_file():
                yield p


def test_readme_limits():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 350
    assert max(len(line) for line in lines) <= 400


def test_design_citations_resolve():
    sections = set(re.findall(r"^## (\d+)\. ", (ROOT / "docs/design.md").read_text(), re.M))
    cited: set[str] = set()
    for p in _code_files():
        text = p.read_text(encoding="utf-8")
        assert "DESIGN" + " §" not in text, f"{p}: cite docs/design.md (it is in the repository)"
        for m in re.finditer(r"docs/design\.md §(\d+)((?:, §\d+)*)", text):
            cited |= {m.group(1), *re.findall(r"§(\d+)", m.group(2))}
    assert cited and cited <= sections, sorted(cited - sections)


def test_relative_links_resolve():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    broken = []
    for page in pages:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+:", target):
                continue  # http:, mailto:
            path = (page.parent / target).resolve()
            rel = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else str(path)
            if not path.exists() and rel not in OTHER_PAGES:
                broken.append(f"{page.relative_to(ROOT)} → {target}")
    assert broken == []
