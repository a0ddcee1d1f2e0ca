"""The layers of docs/architecture.md hold: every import of every module of deepqsq, at
the top or inside a function, goes to the module's own layer or a lower one; the
packages import one another in no cycle; ``import deepqsq`` loads no submodule and no
heavy library. (That deepqsq never imports envs, and that no modules import one another
in a cycle, is tests/test_repository.py's.)"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"

# Imports that break the layers on purpose (docs/architecture.md "Exceptions"), as
# (importing module, imported module). Keep the list short; each needs its reason.
EXCEPTIONS: set[tuple[str, str]] = set()

HEAVY = ("numpy", "scipy", "numba", "torch", "torchrl", "gymnasium", "spot", "qiskit", "matplotlib", "yaml")


@dataclass(frozen=True)
class Import:
    """One import statement's target, where it is written."""

    module: str  # the importing module, e.g. deepqsq.quantum.plots
    path: Path
    line: int
    target: str  # the imported module, e.g. deepqsq.training.plots

    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line} ({self.module}) imports {self.target}"


def unit(module: str) -> str:
    """The package (or top-level module) of deepqsq a module belongs to."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


def read_layers(text: str) -> dict[str, int]:
    """``{package: layer}`` from the numbered list of the doc's "Layers" section."""
    section = text.split("\n## Layers\n", 1)[1].split("\n## ", 1)[0]
    layers: dict[str, int] = {}
    for m in re.finditer(r"^(\d+)\. ((?:`[\w.]+`(?:, )?)+):", section, re.M):
        for name in re.findall(r"`([\w.]+)`", m.group(2)):
            assert name not in layers, f"docs/architecture.md puts {name} in two layers"
            layers[name] = int(m.group(1))
    return layers


def modules(package: str = "deepqsq") -> dict[str, Path]:
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports_of(module: str, path: Path, known: dict[str, Path]) -> list[Import]:
    """Every import in the module (top level, functions, classes, ``TYPE_CHECKING``
    blocks), relative ones resolved; ``from pkg import name`` counts ``pkg.name`` when
    that is a module."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([node.module] if node.module else [])])
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        out += [Import(module, path, node.lineno, t) for t in dict.fromkeys(targets)]
    return out


def library_imports() -> list[Import]:
    known = modules()
    return [i for m, p in known.items() for i in imports_of(m, p, known)]


def edges(imports: list[Import]) -> list[Import]:
    """The imports between two packages of deepqsq (the root, loaded before any of its
    modules anyway, is no edge), exceptions left out."""
    return [
        i
        for i in imports
        if i.target.split(".")[0] == "deepqsq"
        and i.target != "deepqsq"
        and unit(i.target) != unit(i.module)
        and (i.module, i.target) not in EXCEPTIONS
    ]


def layer_violations(imports: list[Import], layers: dict[str, int]) -> list[str]:
    bad = []
    for i in edges(imports):
        src, dst = unit(i.module), unit(i.target)
        if layers[dst] > layers[src]:
            bad.append(f"{i.where()}: {src} (layer {layers[src]}) may not import {dst} (layer {layers[dst]})")
    return bad


def cycles(imports: list[Import]) -> list[str]:
    """Each cycle of packages (a strongly connected set of two or more), with the
    imports inside it."""
    graph: dict[str, set[str]] = {}
    for i in edges(imports):
        graph.setdefault(unit(i.module), set()).add(unit(i.target))
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[set[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    out = []
    for c in found:
        inside = [i.where() for i in edges(imports) if unit(i.module) in c and unit(i.target) in c]
        out.append(f"cycle between {', '.join(sorted(c))}: " + "; ".join(sorted(inside)))
    return out


# ---------------------------------------------------------------- the checker itself


def _imports(pairs):
    return [Import(a, ROOT / "x.py", k + 1, b) for k, (a, b) in enumerate(pairs)]


def test_the_checker_reads_the_layers_and_finds_climbs_and_cycles():
    text = (
        "intro\n\n## Layers\n\n1. `errors`, `io`: base.\n2. `models`: MDPs\n   more.\n"
        "3. `cli`: top.\n\n## Next\n4. `x`: no."
    )
    layers = read_layers(text)
    assert layers == {"errors": 1, "io": 1, "models": 2, "cli": 3}
    imports = _imports(
        [
            ("deepqsq.models.mdp", "deepqsq.errors"),  # down: fine
            ("deepqsq.io", "deepqsq.errors"),  # same layer: fine
            ("deepqsq.models.mdp", "deepqsq.models.prism"),  # inside a package: no edge
            ("deepqsq.cli.train", "deepqsq"),  # the root: no edge
            ("deepqsq.models.prism", "deepqsq.cli.common"),  # up: a violation
        ]
    )
    (bad,) = layer_violations(imports, layers)
    assert "(deepqsq.models.prism) imports deepqsq.cli.common" in bad and "models (layer 2) may not import cli" in bad
    assert cycles(imports) == []
    loop = _imports(
        [("deepqsq.errors", "deepqsq.io.x"), ("deepqsq.io.x", "deepqsq.stats"), ("deepqsq.stats", "deepqsq.errors")]
    )
    (c,) = cycles(loop)
    assert c.startswith("cycle between errors, io, stats:") and "(deepqsq.stats) imports deepqsq.errors" in c


def test_the_checker_sees_lazy_relative_and_from_package_imports(tmp_path):
    src = (
        "import os\n"
        "from deepqsq import __version__, errors\n"
        "def f():\n"
        "    from deepqsq.training.plots import _plt\n"
        "    import deepqsq.io\n"
        "class C:\n"
        "    def g(self):\n"
        "        from ..exact import pmax\n"
        "        from . import kernels\n"
    )
    path = tmp_path / "mod.py"
    path.write_text(src)
    known = {"deepqsq": path, "deepqsq.errors": path, "deepqsq.product.kernels": path}
    got = [(i.line, i.target) for i in imports_of("deepqsq.product.mod", path, known)]
    assert got == [
        (1, "os"),
        (2, "deepqsq"),
        (2, "deepqsq.errors"),
        (4, "deepqsq.training.plots"),
        (5, "deepqsq.io"),
        (8, "deepqsq.exact"),
        (9, "deepqsq.product.kernels"),
    ]


# ------------------------------------------------------------------- the library


def test_every_package_has_a_layer():
    layers = read_layers(DOC.read_text())
    units = {unit(m) for m in modules()}
    assert sorted(units - set(layers)) == [], "place these packages in docs/architecture.md's Layers"
    assert sorted(set(layers) - units) == [], "docs/architecture.md names packages that do not exist"


def test_no_import_climbs_a_layer():
    bad = layer_violations(library_imports(), read_layers(DOC.read_text()))
    assert bad == [], "\n" + "\n".join(bad)


def test_no_import_cycle_between_packages():
    bad = cycles(library_imports())
    assert bad == [], "\n" + "\n".join(bad)


def test_every_exception_is_still_needed():
    known = modules()
    present = {(i.module, i.target) for i in library_imports()}
    for a, b in sorted(EXCEPTIONS):
        if a in known and b in known:  # (both written: otherwise the exception waits for them)
            assert (a, b) in present, f"{a} no longer imports {b}: remove the exception"


def test_import_deepqsq_loads_no_submodule_and_no_heavy_library():
    code = (
        "import sys\n"
        "import deepqsq\n"
        f"heavy = {HEAVY!r}\n"
        "print(sorted(m for m in sys.modules if m.startswith('deepqsq.') or m.split('.')[0] in heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]"
