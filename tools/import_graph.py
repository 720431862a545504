"""Print jaxtiming's module import graph; fail on a cycle, an upward or sideways import between
packages, or a cross-package private import.

Run from the repository root::

    python tools/import_graph.py            # prints "module -> imported modules", one line each
    python tools/import_graph.py --quiet    # only the verdict

Every ``import`` and ``from ... import`` in ``jaxtiming/`` is read with :mod:`ast` (imports inside
functions included, since a function-local import is how a cycle hides). The script fails (exit 1) on

* a cycle between modules (an edge ``a -> b`` counts when ``a`` imports ``b`` or a name from ``b``;
  ``import jaxtiming.x.y`` also makes ``a`` depend on the package ``jaxtiming.x``);
* an import that does not point down the layers: every module belongs to a layer (its top-level
  package, ``jaxtiming.fit`` for ``jaxtiming.fit.gls``; the foundations are layer ``jaxtiming``), the
  layers are ranked in :data:`RANKS`, and a module may import its own layer or a layer of lower
  rank only (layers of equal rank do not import each other); a layer missing from the table fails;
* an import of a private name (``_x``, or a private module ``_x.py``) from a different subpackage
  than the importer's own. Private modules behind a package's ``__init__`` are fine inside it;
* an import inside a function without a ``# lazy: <reason>`` comment on its line or the line above
  (a function-level import hides a dependency from the reader; the reasons accepted are measured
  import costs of optional or heavy libraries, and the comment says which).

The verdict line counts the imports inside functions (jaxtiming's own and other libraries').
``tests/test_import_graph.py`` runs it, so CI enforces these rules.
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = "jaxtiming"

#: The layers, bottom up: foundations (0), text and bytes (io), host-side TOAs, the pure timing
#: model, noise, the Pulsar, fits, the background, the exact prediction, the Monte Carlo,
#: simulated and real data sets, the reports, the command line.
RANKS = {
    "jaxtiming": 0,
    "jaxtiming.io": 1,
    "jaxtiming.toas": 2,
    "jaxtiming.model": 3,
    "jaxtiming.noise": 4,
    "jaxtiming.pulsar": 5,
    "jaxtiming.fit": 6,
    "jaxtiming.gwb": 7,
    "jaxtiming.predict": 8,
    "jaxtiming.montecarlo": 9,
    "jaxtiming.simulate": 10, "jaxtiming.release": 10,
    "jaxtiming.impact": 11, "jaxtiming.paper": 11,
    "jaxtiming.cli": 12,
}
LAZY_MARK = "# lazy:"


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


#: The foundations: the top package and these modules form layer ``jaxtiming`` (rank 0).
FOUNDATIONS = ("jaxtiming.errors", "jaxtiming.constants", "jaxtiming.caches")


def layer(mod: str) -> str:
    """The layer of a module: ``jaxtiming.X`` for anything inside the package ``jaxtiming.X``,
    ``jaxtiming`` for the top package and the foundation modules."""
    top = ".".join(mod.split(".")[:2])
    return PKG if top in FOUNDATIONS else top


def function_imports(tree: ast.AST) -> list[ast.stmt]:
    """The import statements inside function bodies."""
    out = []
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    out.append(node)
    return list({id(n): n for n in out}.values())


def lazy_imports(modules: dict[str, Path]):
    """(jaxtiming-internal count, external count, unjustified list) of the imports inside functions."""
    internal = external = 0
    unjustified = []
    for path in modules.values():
        text = path.read_text()
        lines = text.splitlines()
        for node in function_imports(ast.parse(text)):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            own = getattr(node, "level", 0) > 0 or any(n == PKG or n.startswith(PKG + ".") for n in names)
            internal += own
            external += not own
            here = lines[node.lineno - 1]
            above = lines[node.lineno - 2] if node.lineno >= 2 else ""
            if LAZY_MARK not in here and not above.strip().startswith(LAZY_MARK):
                unjustified.append(f"{path.relative_to(ROOT)}:{node.lineno}: {here.strip()}")
    return internal, external, unjustified


def upward(edges: dict[str, set[str]]) -> list[str]:
    """Imports that do not point down the layers (or name a layer missing from RANKS)."""
    out = []
    for a, targets in sorted(edges.items()):
        la = layer(a)
        for b in sorted(targets):
            lb = layer(b)
            if la == lb:
                continue
            missing = [x for x in (la, lb) if x not in RANKS]
            if missing:
                out.append(f"{a} -> {b}: layer {', '.join(missing)} has no rank in RANKS")
            elif RANKS[lb] >= RANKS[la]:
                how = "sideways" if RANKS[lb] == RANKS[la] else "upward"
                out.append(f"{a} -> {b}: {how} ({la} rank {RANKS[la]} imports {lb} rank {RANKS[lb]})")
    return out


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
    ap.add_argument("--list-lazy", action="store_true", help="list the imports inside functions without a reason")
    a = ap.parse_args(argv)
    modules = {module_name(p): p for p in sorted((ROOT / PKG).rglob("*.py"))}
    edges, private = collect(modules)
    if not a.quiet:
        for m in sorted(edges):
            print(f"{m} -> {', '.join(sorted(edges[m])) or '(nothing)'}")
    cycles = find_cycles(edges)
    up = upward(edges)
    internal, external, unjustified = lazy_imports(modules)
    for c in cycles:
        print("cycle: " + " <-> ".join(c))
    for u in up:
        print("layer violation: " + u)
    for p in private:
        print("private import: " + p)
    if a.list_lazy or not a.quiet:
        for u in unjustified:
            print(f"import inside a function without '{LAZY_MARK} <reason>': {u}")
    n_edges = sum(len(v) for v in edges.values())
    print(f"{len(modules)} modules, {n_edges} imports, {len(cycles)} cycles, {len(up)} layer violations, "
          f"{len(private)} private imports; inside functions: {internal} jaxtiming + {external} other, "
          f"{len(unjustified)} without a reason")
    return 1 if cycles or up or private or unjustified else 0


if __name__ == "__main__":
    sys.exit(main())
