"""The package's imports run one way: no cycle, no private name imported across subpackages
(tools/import_graph.py, which prints the graph)."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_no_import_cycles_or_cross_package_private_imports():
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "import_graph.py"), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 cycles, 0 private imports" in r.stdout


def test_the_checker_finds_a_cycle_and_a_private_import(tmp_path, monkeypatch):
    """The checker itself fails on a planted cycle and a planted private import."""
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import import_graph as ig
    finally:
        sys.path.pop(0)
    pkg = tmp_path / "jaxtiming"
    (pkg / "a").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("from jaxtiming.b import y\n")
    (pkg / "b.py").write_text("def f():\n    from jaxtiming.a.x import _hidden\n")
    (pkg / "y.py").write_text("")
    monkeypatch.setattr(ig, "ROOT", tmp_path)
    modules = {ig.module_name(p): p for p in sorted(pkg.rglob("*.py"))}
    edges, private = ig.collect(modules)
    assert ig.find_cycles(edges) == [["jaxtiming.a.x", "jaxtiming.b"]]
    assert len(private) == 1 and "_hidden" in private[0]
