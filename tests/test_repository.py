"""The repository stands on its own: docs, references and module imports."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def tracked_text_files():
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files"], capture_output=True, text=True, check=True).stdout
    for name in out.split():
        path = ROOT / name
        if path.suffix in {".py", ".md", ".yaml", ".yml", ".toml", ".txt", ""} and path.is_file():
            yield path


def test_nothing_sends_users_outside_the_repository():
    outside = "../" + "shared"  # spelled apart so that this file does not match itself
    bad = [str(p.relative_to(ROOT)) for p in tracked_text_files() if outside in p.read_text(errors="replace")]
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


def import_graph():
    """Static import edges between the modules of deepqsq and envs (any import in a
    module, at the top or inside a function, counts)."""
    import ast

    mods = {}
    for pkg in ("deepqsq", "envs"):
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = path

    def resolve(name):
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    edges = {m: set() for m in mods}
    for m, path in mods.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            else:
                continue
            for name in names:
                target = resolve(name)
                if target and target != m:
                    edges[m].add(target)
    return edges


def test_no_import_cycles_and_the_library_does_not_import_the_example_envs():
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    edges = import_graph()
    names = sorted(edges)
    index = {n: i for i, n in enumerate(names)}
    src = [index[a] for a in names for b in edges[a]]
    dst = [index[b] for a in names for b in edges[a]]
    graph = csr_matrix(([1] * len(src), (src, dst)), shape=(len(names), len(names)))
    count, labels = connected_components(graph, directed=True, connection="strong")
    cycles = [sorted(n for n in names if labels[index[n]] == k) for k in range(count)]
    assert [c for c in cycles if len(c) > 1] == []
    assert sorted(m for m in names if m.startswith("deepqsq") and any(t.startswith("envs") for t in edges[m])) == []


@pytest.mark.slow
def test_every_module_imports_on_its_own():
    """Each module imported first among the project's modules (catches order-dependent
    imports): a fresh interpreter imports the heavy third-party libraries (numpy, torch,
    gymnasium) but no module of ours, then forks once per module and imports it in the
    child. The fork saves the second of torch's import per module (about 130 modules)."""
    modules = sorted(m for m in import_graph() if not m.endswith("__main__"))
    code = (
        "import importlib, os, sys, traceback\n"
        "import numpy, torch, gymnasium\n"
        "assert not [m for m in sys.modules if m.split('.')[0] in ('deepqsq', 'envs')]\n"
        "bad = []\n"
        "for m in sys.argv[1:]:\n"
        "    sys.stdout.flush(); sys.stderr.flush()\n"
        "    pid = os.fork()\n"
        "    if pid == 0:\n"
        "        try:\n"
        "            importlib.import_module(m)\n"
        "        except BaseException:\n"
        "            traceback.print_exc()\n"
        "            os._exit(1)\n"
        "        os._exit(0)\n"
        "    if os.waitpid(pid, 0)[1]: bad.append(m)\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    r = subprocess.run([sys.executable, "-c", code, *modules], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]
