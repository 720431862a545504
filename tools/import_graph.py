"""Print jaxtiming's module import graph; fail on a cycle or a cross-package private import.

Run from the repository root::

    python tools/import_graph.py            # prints "module -> imported modules", one line each
    python tools/import_graph.py --quiet    # only the verdict

Every ``import`` and ``from ... import`` in ``jaxtiming/`` is read with :mod:`ast` (imports inside
functions included, since a function-local import is how a cycle hides). The script fails (exit 1) on

* a cycle between modules (an edge ``a -> b`` counts when ``a`` imports ``b`` or a name from ``b``;
  ``import jaxtiming.x.y`` also makes ``a`` depend on the package ``jaxtiming.x``), and
* an import of a private name (``_x``, or a private module ``_x.py``) from a different subpackage
  than the importer's own. Private modules behind a package's ``__init__`` are fine inside it.

``tests/test_import_graph.py`` runs it, so CI enforces both rules.
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = "jaxtiming"


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def is_package(mod: str, modules: dict[str, Path]) -> bool:
    return modules[mod].name == "__init__.py"


def resolve(mod: str, node: ast.ImportFrom, modules: dict[str, Path]) -> str:
    if node.level == 0:
        return node.module or ""
    base = mod.split(".")
    if not is_package(mod, modules):
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def subpackage(mod: str, modules: dict[str, Path]) -> str:
    """The package a module belongs to (a package's ``__init__`` belongs to itself)."""
    return mod if is_package(mod, modules) else mod.rpartition(".")[0]


def collect(modules: dict[str, Path]):
    edges: dict[str, set[str]] = {m: set() for m in modules}
    private: list[str] = []
    for mod, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            targets: list[tuple[str, str | None, int]] = []
            if isinstance(node, ast.Import):
                targets = [(a.name, None, node.lineno) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                src = resolve(mod, node, modules)
                for a in node.names:
                    sub = f"{src}.{a.name}"
                    if sub in modules:                 # "from pkg import module"
                        targets.append((sub, None, node.lineno))
                    else:
                        targets.append((src, a.name, node.lineno))
            for target, name, line in targets:
                if not (target == PKG or target.startswith(PKG + ".")):
                    continue
                t = target
                while t and t not in modules:
                    t = t.rpartition(".")[0]
                if not t or t == mod:
                    continue
                edges[mod].add(t)
                last = t.rpartition(".")[2]
                priv = (name is not None and name.startswith("_") and not name.startswith("__")) or (
                    last.startswith("_") and not last.startswith("__"))
                if priv and subpackage(t, modules) != subpackage(mod, modules):
                    what = f"{t}.{name}" if name else t
                    private.append(f"{path.relative_to(ROOT)}:{line}: {mod} imports private {what}")
    return edges, private


def find_cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    modules = {module_name(p): p for p in sorted((ROOT / PKG).rglob("*.py"))}
    edges, private = collect(modules)
    if not a.quiet:
        for m in sorted(edges):
            print(f"{m} -> {', '.join(sorted(edges[m])) or '(nothing)'}")
    cycles = find_cycles(edges)
    for c in cycles:
        print("cycle: " + " <-> ".join(c))
    for p in private:
        print("private import: " + p)
    n_edges = sum(len(v) for v in edges.values())
    print(f"{len(modules)} modules, {n_edges} imports, {len(cycles)} cycles, {len(private)} private imports")
    return 1 if cycles or private else 0


if __name__ == "__main__":
    sys.exit(main())
