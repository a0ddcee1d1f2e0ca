"""The repository stands on its own: docs, references and module imports."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def tracked_text_files():
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True, text=True, check=True).stdout
    for name in out.split():
        path = ROOT / name
        if path.suffix in {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ""} and path.is_file():
            yield path


def test_nothing_sends_users_outside_the_repository():
    bad = [str(p.relative_to(ROOT)) for p in tracked_text_files() if "../shared" in p.read_text(errors="replace")]
    assert bad == []


def test_paper_map_names_every_definition_equation_and_algorithm():
    text = (ROOT / "docs" / "paper.md").read_text()
    for item in ("Def. 1", "Def. 2", "Def. 3", "Def. 4", "Alg. 1", "Alg. 2"):
        assert f"| {item}" in text, item
    equations = set()
    for m in re.finditer(r"Eq\. (\d+)(?:–(\d+))?", text):
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        equations.update(range(lo, hi + 1))
    assert {9, *range(11, 31)} <= equations
    # Every reading R1.. the code refers to is defined.
    defined = set(re.findall(r"\*\*(R\d+)\.", text))
    used = set()
    for p in tracked_text_files():
        used.update(re.findall(r"paper\.md\)? (R\d+)", p.read_text(errors="replace")))
    assert used and used <= defined, used - defined
