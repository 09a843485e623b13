"""The repository explains itself: code and docs cite docs/ sections that exist, never a design
file that is not in the repository."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CITE = re.compile(r"docs/(INTERFACES|METHOD)\.md §(\d+)((?:, §\d+)*)")


def _tracked() -> list[Path]:
    out = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    return [ROOT / f for f in out if f.endswith((".py", ".md", ".yaml", ".json5"))]


def test_nothing_cites_a_design_file_outside_the_repository() -> None:
    offenders = [
        str(p.relative_to(ROOT))
        for p in _tracked()
        if p.is_file() and re.search(r"\bSPEC\b", p.read_text(errors="replace"))
    ]
    assert offenders == []


def test_every_cited_docs_section_exists() -> None:
    sections = {
        name: set(re.findall(r"^## §(\d+)", (ROOT / "docs" / f"{name}.md").read_text(), re.M))
        for name in ("INTERFACES", "METHOD")
    }
    missing = []
    for p in _tracked():
        if not p.is_file():
            continue
        for m in CITE.finditer(p.read_text(errors="replace")):
            numbers = [m.group(2), *re.findall(r"\d+", m.group(3))]
            missing += [
                f"{p.name}: {m.group(1)} §{n}" for n in numbers if n not in sections[m.group(1)]
            ]
    assert missing == []
